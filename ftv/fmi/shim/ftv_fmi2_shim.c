/*
 * ftv FMI 2.0 shim: the FMU's binaries/linux64/<modelIdentifier>.so, in front of
 * pythonfmu's binary (binaries/linux64/libpythonfmu-export.so of the same FMU).
 *
 * Why: pythonfmu 0.7.0 returns fmi2Discard when the Python do_step returns False and
 * fmi2OK from every other call whatever the Python side reports; it forwards log messages
 * only when debug logging is on. The ftv slave base class never lets an exception reach
 * pythonfmu (that is fmi2Fatal and a dangling instance) but logs an error-status message
 * instead. This shim
 *   1. turns on pythonfmu's logging and returns, from every call, the worse of the status
 *      pythonfmu returned and the worst status logged during the call, so an error that
 *      the Python side logged comes back as fmi2Error;
 *   2. forwards warnings and errors to the host's logger always, other messages when the
 *      host enabled debug logging (and the category), with '%' escaped;
 *   3. makes the Python runtime available when the host is not a Python process: if the
 *      process has no Py_IsInitialized symbol, it dlopen()s libpython RTLD_GLOBAL from
 *      $FTV_FMU_LIBPYTHON, else from the candidates in resources/ftv_libpython.txt
 *      (written at build time), before loading pythonfmu's binary;
 *   4. works around five lifetime bugs of pythonfmu 0.7.0's binary (the upstream fix is
 *      ftv/fmi/shim/pythonfmu-0.7.0-lifetime.patch):
 *      a. the heap corruption at process exit ("corrupted double-linked list", exit 134).
 *         PySlaveInstance.cpp keeps its Python-runtime holder in a namespace-scope
 *         std::shared_ptr<PyState> (destroyed by the C++ runtime, an exit handler that
 *         the library's static initialiser registers when it is loaded) and ALSO resets
 *         it from an __attribute__((destructor)) function (finalizePythonInterpreter,
 *         run later, by _dl_fini). The reset of the already destroyed shared_ptr releases
 *         its stale control block a second time: an atomic decrement inside the freed
 *         128-byte block (make_shared's control block + PyState), which corrupts the
 *         malloc free-list pointer stored there when that chunk sits in a bin (or, if the
 *         stale count reads 1, deletes it twice). Whether that aborts depends on the
 *         heap's state at exit, hence the random crashes. Fix: once the binary is
 *         loaded the shim registers its own exit handler (4d says when), which runs before
 *         the library's (exit handlers run in reverse order of registration) and calls the
 *         exported
 *         finalizePythonInterpreter() while the shared_ptr is alive; the C++ runtime then
 *         destroys an empty shared_ptr and the destructor's reset finds it empty. The
 *         shim pins itself (RTLD_NODELETE) so the handler runs at exit, not when the
 *         host dlclose()s it;
 *      b. ~Fmi2Component destroys the instance's logger before the Python slave, whose
 *         destructor flushes pending log messages through that logger: the shim flushes
 *         them (an fmi2GetReal of no variables) before fmi2FreeInstance;
 *      c. after a Python exception reaches pythonfmu (fmi2Fatal) the binary has already
 *         released the instance's Python objects without forgetting them; any later call
 *         (fmi2FreeInstance included) releases them again. The shim refuses every call
 *         on such an instance and frees only its own part;
 *      d. in a host that is not a Python process, pythonfmu's binary started the
 *         interpreter and finalizes it (Py_Finalize, from its PyState thread) when its
 *         PyState holder is reset: from an exit handler (4a). Exit handlers run in the
 *         reverse order of their registration, so every library loaded AFTER that
 *         handler was registered - everything Python imported for the FMU: OpenSSL
 *         (hashlib, registers OPENSSL_cleanup), numpy's and scipy's C++ extensions
 *         (static std::unordered_map, std::string tables, pybind11 state) - had already
 *         torn itself down when Py_Finalize freed the Python objects that still use it
 *         (EVP_MD_free after OPENSSL_cleanup, ...): writes into freed memory, and a
 *         segfault in Py_Finalize's garbage collection at exit in about one C-host run
 *         in five (a Python host finalizes before any exit handler runs, so it never
 *         saw this). Fix: after every call into pythonfmu the shim checks whether a
 *         library was loaded since it last registered its exit handler (dlpi_adds of
 *         dl_iterate_phdr) and, if so, registers it again; the handler finalizes once,
 *         when the latest registration runs - before the exit handlers of every library
 *         loaded up to the host's last FMI call, as in a Python host. The interpreter is
 *         still finalized (Python's atexit functions run: the FMU's private code copy
 *         is removed), and only by the code that started it;
 *      g. (the FMI 3.0 shim's 4g) fmi2GetFMUstate given a state it returned before, to
 *         update it (FMI 2.0 sec. 2.1.8), overwrites the pointer and leaks the old
 *         state (confirmed with a run: 10 live after 10 updates): the shim frees it
 *         first (not in the patch; tests/test_fmi_infra.py counts the live states);
 *   5. refuses an fmi2Instantiate whose GUID is not this FMU's: ftv.fmi.build writes the
 *      FMU's GUID into GUID_SLOT (ftv_shim_common.c) once it has computed it (an
 *      unpatched slot, all '?', skips the check).
 * Points 3, 4a, 4d and the slot of 5 are shared with the FMI 3.0 shim (ftv_fmi3_shim.c)
 * in ftv_shim_common.c, which this file includes.
 *
 * Build (done by ftv.fmi.shim.compiled_shim()): cc -shared -fPIC -O2 -std=c99
 *   -fvisibility=hidden -Wl,-Bsymbolic -I<fmpy/c-code> ftv_fmi2_shim.c -o <id>.so
 *   -ldl -lpthread -lm
 */
#include "ftv_shim_common.c" /* loading, exit handler (4a, 4d), GUID slot, categories */

#include "fmi2Functions.h"

/* ------------------------------------------------------------------ the real API */
#define API(X)                          \
    X(fmi2Instantiate)                  \
    X(fmi2FreeInstance)                 \
    X(fmi2SetDebugLogging)              \
    X(fmi2SetupExperiment)              \
    X(fmi2EnterInitializationMode)      \
    X(fmi2ExitInitializationMode)       \
    X(fmi2Terminate)                    \
    X(fmi2Reset)                        \
    X(fmi2GetReal)                      \
    X(fmi2GetInteger)                   \
    X(fmi2GetBoolean)                   \
    X(fmi2GetString)                    \
    X(fmi2SetReal)                      \
    X(fmi2SetInteger)                   \
    X(fmi2SetBoolean)                   \
    X(fmi2SetString)                    \
    X(fmi2GetFMUstate)                  \
    X(fmi2SetFMUstate)                  \
    X(fmi2FreeFMUstate)                 \
    X(fmi2SerializedFMUstateSize)       \
    X(fmi2SerializeFMUstate)            \
    X(fmi2DeSerializeFMUstate)          \
    X(fmi2GetDirectionalDerivative)     \
    X(fmi2SetRealInputDerivatives)      \
    X(fmi2GetRealOutputDerivatives)     \
    X(fmi2DoStep)                       \
    X(fmi2CancelStep)                   \
    X(fmi2GetStatus)                    \
    X(fmi2GetRealStatus)                \
    X(fmi2GetIntegerStatus)             \
    X(fmi2GetBooleanStatus)             \
    X(fmi2GetStringStatus)

#define DECLARE(name) name##TYPE *name;
static struct { API(DECLARE) } R;
DEFINE_LOOKUP(API)

typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions host;  /* the host's callbacks (copied) */
    fmi2CallbackFunctions inner; /* what pythonfmu gets: our logger, us as environment */
    int host_logging;
    Categories cat; /* the host's categories (fmi2SetDebugLogging) */
    fmi2Status worst; /* worst status logged during the current call */
    int fatal;        /* pythonfmu returned fmi2Fatal: its instance must not be touched */
    char *name;
} Shim;

static void host_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                     const char *category, const char *msg)
{
    if (cb == NULL || cb->logger == NULL) return;
    /* the host's logger treats the message as a printf format: escape '%' */
    size_t n = 0;
    for (const char *p = msg; *p; p++) n += (*p == '%') ? 2 : 1;
    char *esc = (char *)malloc(n + 1);
    if (esc == NULL) return;
    char *q = esc;
    for (const char *p = msg; *p; p++) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    cb->logger(cb->componentEnvironment, name ? name : "", status, category, esc);
    free(esc);
}

static const char *status_category(fmi2Status s)
{
    switch (s) {
        case fmi2Warning: return "logStatusWarning";
        case fmi2Discard: return "logStatusDiscard";
        case fmi2Error: return "logStatusError";
        case fmi2Fatal: return "logStatusFatal";
        default: return "logAll";
    }
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName,
                        fmi2Status status, fmi2String category, fmi2String message, ...)
{
    Shim *s = (Shim *)env;
    if (s == NULL || message == NULL) return;
    if (status > s->worst) s->worst = status;
    const char *cat = (category && *category) ? category : status_category(status);
    if (!categories_pass(&s->cat, s->host_logging, status < fmi2Warning, cat)) return;
    host_log(&s->host, instanceName ? instanceName : s->name, status, cat, message);
}

/* ------------------------------------------------------------------ FMI functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    char resources[4096], err[4096], slot[64];
    const char *expected = slot_guid(slot, sizeof slot);
    if (expected != NULL && (guid == NULL || strcmp(guid, expected) != 0)) {
        snprintf(err, sizeof err,
                 "fmi2Instantiate: the GUID passed (%s) is not this FMU's (%s): the host read "
                 "another modelDescription.xml than this binary's; refusing to instantiate",
                 guid ? guid : "NULL", expected);
        host_log(functions, instanceName, fmi2Error, "logStatusError", err);
        return NULL;
    }
    resources_path(resourceLocation, 1, resources, sizeof resources);
    if (!load_real(resources, lookup_api, err, sizeof err)) {
        host_log(functions, instanceName, fmi2Error, "logStatusError", err);
        return NULL;
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    if (functions) s->host = *functions;
    s->inner = s->host;
    s->inner.logger = shim_logger;
    s->inner.componentEnvironment = s;
    s->host_logging = loggingOn ? 1 : 0;
    s->name = strdup(instanceName ? instanceName : "");
    s->worst = fmi2OK;
    s->real = R.fmi2Instantiate(instanceName, fmuType, guid, resourceLocation, &s->inner,
                                visible, fmi2True);
    finalize_after_loaded_libraries(); /* 4d: the instance imported the FMU's code */
    if (s->real == NULL) {
        free(s->name);
        free(s);
        return NULL;
    }
    return (fmi2Component)s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    if (s->real && !s->fatal) {
        fmi2Real none[1];
        R.fmi2GetReal(s->real, NULL, 0, none); /* 4b: flush pending log messages */
        R.fmi2FreeInstance(s->real);
        finalize_after_loaded_libraries(); /* 4d */
    } /* 4c: else leak pythonfmu's part rather than release its objects twice */
    categories_free(&s->cat);
    free(s->name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Shim *s = (Shim *)c;
    if (s == NULL) return fmi2Error;
    s->host_logging = loggingOn ? 1 : 0;
    return categories_set(&s->cat, nCategories, categories) ? fmi2OK : fmi2Error;
}

static fmi2Status refuse_after_fatal(Shim *s, const char *fn)
{
    char msg[256];
    snprintf(msg, sizeof msg,
             "%s refused: an earlier call on this instance returned fmi2Fatal (a Python "
             "exception reached pythonfmu); free the instance and instantiate again", fn);
    host_log(&s->host, s->name, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

static fmi2Status finish(Shim *s, fmi2Status st)
{
    finalize_after_loaded_libraries(); /* 4d: the call may have imported more */
    if (st == fmi2Fatal) s->fatal = 1;
    return st > s->worst ? st : s->worst;
}

#define FORWARD(fn, ...)                                              \
    Shim *s = (Shim *)c;                                              \
    if (s == NULL || s->real == NULL) return fmi2Error;               \
    if (s->fatal) return refuse_after_fatal(s, #fn);                  \
    s->worst = fmi2OK;                                                \
    return finish(s, R.fn(s->real, __VA_ARGS__));

#define FORWARD0(fn)                                                  \
    Shim *s = (Shim *)c;                                              \
    if (s == NULL || s->real == NULL) return fmi2Error;               \
    if (s->fatal) return refuse_after_fatal(s, #fn);                  \
    s->worst = fmi2OK;                                                \
    return finish(s, R.fn(s->real));

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FORWARD(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined,
            stopTime)
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD0(fmi2EnterInitializationMode) }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD0(fmi2ExitInitializationMode) }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(fmi2Terminate) }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(fmi2Reset) }

/* the eight value accessors differ only in name and element type (FMI 2.0 sec. 2.1.7) */
#define FORWARD_VALUES(fn, T)                                                         \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[]) \
    {                                                                                 \
        FORWARD(fn, vr, nvr, value)                                                   \
    }
FORWARD_VALUES(fmi2GetReal, fmi2Real)
FORWARD_VALUES(fmi2GetInteger, fmi2Integer)
FORWARD_VALUES(fmi2GetBoolean, fmi2Boolean)
FORWARD_VALUES(fmi2GetString, fmi2String)
FORWARD_VALUES(fmi2SetReal, const fmi2Real)
FORWARD_VALUES(fmi2SetInteger, const fmi2Integer)
FORWARD_VALUES(fmi2SetBoolean, const fmi2Boolean)
FORWARD_VALUES(fmi2SetString, const fmi2String)

static fmi2Status get_state(fmi2Component c, fmi2FMUstate *state)
{
    FORWARD(fmi2GetFMUstate, state)
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    /* 4g: a host may pass a state it got before, to be updated (FMI 2.0 sec. 2.1.8);
     * pythonfmu 0.7.0 overwrites the pointer and leaks the old state: free it first */
    if (state != NULL && *state != NULL) {
        fmi2Status st = fmi2FreeFMUstate(c, state);
        if (st > fmi2Warning) return st;
        *state = NULL;
    }
    return get_state(c, state);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    FORWARD(fmi2SetFMUstate, state)
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    FORWARD(fmi2FreeFMUstate, state)
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    FORWARD(fmi2SerializedFMUstateSize, state, size)
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    FORWARD(fmi2SerializeFMUstate, state, bytes, size)
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    FORWARD(fmi2DeSerializeFMUstate, bytes, size, state)
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    FORWARD(fmi2GetDirectionalDerivative, vUnknown, nUnknown, vKnown, nKnown, dvKnown,
            dvUnknown)
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    FORWARD(fmi2SetRealInputDerivatives, vr, nvr, order, value)
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    FORWARD(fmi2GetRealOutputDerivatives, vr, nvr, order, value)
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FORWARD(fmi2DoStep, currentCommunicationPoint, communicationStepSize,
            noSetFMUStatePriorToCurrentPoint)
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep) }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *value)
{
    FORWARD(fmi2GetStatus, k, value)
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *value)
{
    FORWARD(fmi2GetRealStatus, k, value)
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *value)
{
    FORWARD(fmi2GetIntegerStatus, k, value)
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *value)
{
    FORWARD(fmi2GetBooleanStatus, k, value)
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *value)
{
    FORWARD(fmi2GetStringStatus, k, value)
}
