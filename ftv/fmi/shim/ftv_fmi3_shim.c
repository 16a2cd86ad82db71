/*
 * ftv FMI 3.0 shim: the FMU's binaries/x86_64-linux/<modelIdentifier>.so, in front of
 * pythonfmu3's binary (binaries/x86_64-linux/libpythonfmu-export.so of the same FMU).
 *
 * pythonfmu3 0.3.4 (a fork of pythonfmu) was read and run; this shim does for it what
 * ftv_fmi2_shim.c does for pythonfmu 0.7.0 (its header explains points 1-5 in full):
 *   1. turns on pythonfmu3's logging and returns, from every call, the worse of the
 *      status pythonfmu3 returned and the worst status logged during the call, so an
 *      error the Python side logged comes back as fmi3Error (pythonfmu3 returns fmi3OK
 *      from every call that raised nothing, whatever was logged);
 *   2. forwards warnings and errors to the host's logMessage always, other messages when
 *      the host enabled debug logging (and the category). FMI 3.0's logMessage takes the
 *      message as text, not a printf format: nothing to escape;
 *   3. loads libpython for a host that is not a Python process (ftv_shim_common.c):
 *      $FTV_FMU_LIBPYTHON, else the candidates in resources/ftv_libpython.txt;
 *   4. works around the bugs pythonfmu3 0.3.4 still has (tests/test_fmi3_hosts.py runs a
 *      test FMU built with pythonfmu3's own builder with and without this shim: each
 *      test marked "control" below expects the bug without the shim):
 *      a. the heap corruption at exit: PySlaveInstance.cpp is unchanged there (the
 *         namespace-scope std::shared_ptr<PyState> destroyed by the C++ runtime and
 *         reset again from __attribute__((destructor)) onLibraryUnload). The plain C
 *         host without the shim aborts at exit in 20 runs of 20 ("free(): corrupted
 *         unsorted chunks", exit 134), under delete_guard every time (control); the
 *         same fix as FMI 2.0 (ftv_shim_common.c);
 *      b. NOT needed (by reading): the logger outlives the slave. pythonfmu3's Component
 *         declares its Logger before the slave, so the slave (whose destructor flushes
 *         pending log messages) is destroyed first; and every PySlaveInstance call
 *         flushes its own messages before it returns;
 *      c. a Python exception that reaches pythonfmu3 (fmi3Fatal) still releases the
 *         instance's Python objects (handle_py_exception -> cleanPyObject) without
 *         forgetting them, and ~PySlaveInstance releases them again: the slave class
 *         loses one reference more per failed instance than a normal one (control), and
 *         is freed under its module after enough of them. The shim refuses every later
 *         call on that instance and frees only its own part;
 *      d. the interpreter is finalized from pythonfmu3's PyState holder, the same code as
 *         pythonfmu's (PyState.hpp), so the same too-late Py_Finalize in a C host (not
 *         provoked separately here: 4a's crash comes first without the shim). The same
 *         exit-handler re-registration (ftv_shim_common.c) runs it before the exit
 *         handlers of the libraries the FMU's Python loaded (tests/fmi_fixtures/
 *         exit_order.c checks the order);
 *      e. new in pythonfmu3: 30 of its 75 functions (the Float32, Int8, UInt8, Int16,
 *         UInt16, UInt32, Binary and Clock accessors, variable dependencies, adjoint
 *         derivatives, the interval and shift functions, fmi3EvaluateDiscreteStates,
 *         fmi3ActivateModelPartition, fmi3InstantiateScheduledExecution) throw a C++
 *         exception through the C interface: std::terminate, the host aborts (control,
 *         fmi3GetFloat32 from fmpy: SIGABRT). The shim answers them itself with
 *         fmi3Error and a log message, as it does the Model Exchange functions (these
 *         FMUs are co-simulation only);
 *      f. new (by reading): fmi3DoStep leaves *eventHandlingNeeded and *earlyReturn
 *         unset (and *terminateSimulation unless Python returned one) and dereferences
 *         the pointers unchecked, as fmi3UpdateDiscreteStates does its six: the shim
 *         passes its own, initialised to fmi3False, and copies them;
 *      g. new (by reading): fmi3GetFMUState given a state the host got before (to be
 *         updated, FMI 3.0 sec. 2.2.11) overwrites the pointer: the old state leaks (a
 *         master that takes a state every step leaks one per step). The shim frees it
 *         first;
 *      h. new (by reading): fmi3SerializeFMUState copies the host's size from the
 *         serialized state unchecked (a cut state or a read past its end): the shim asks
 *         the size itself, refuses a smaller buffer and passes the exact size;
 *      i. new (by reading): the resourcePath is read as a URI, "%20" becoming a space, so
 *         a native path containing "%20" loads the code of another folder: refused, named;
 *      j. NOT needed (by reading): fmi3SetFMUState keeps the reference Python's
 *         _set_fmu_state returns; the ftv adapter's returns None, so nothing is kept alive
 *         (tests/test_fmi3_hosts.py counts the live states after 100 restores);
 *   5. refuses an fmi3InstantiateCoSimulation whose instantiationToken is not this FMU's
 *      (the slot of ftv_shim_common.c, written by ftv.fmi.shim.with_guid);
 *   6. refuses a first fmi3DoStep (after fmi3EnterInitializationMode) whose
 *      currentCommunicationPoint is not the start time given there (FMI 3.0 sec. 4.2.1),
 *      beyond 1e-9 relative: fmi3Error and a message naming both times. Only the first:
 *      pythonfmu3 does not pass the start time to Python, so only the shim knows it;
 *      every later step is checked by the ftv Python adapter
 *      (ftv.core.fmi.adapter._ftv_check_step_time), which also knows what the shim
 *      cannot: the time of a restored FMU state, and whether the FMU is declared
 *      stateless (a master may leave such an FMU's steps out: ftv.master.stepping).
 *      A state set (fmi3SetFMUState) before the first step sets its own time: no check.
 *
 * Build (done by ftv.fmi.shim.compiled_shim("3.0")): cc -shared -fPIC -O2 -std=c99
 *   -fvisibility=hidden -Wl,-Bsymbolic -I<fmpy/c-code> ftv_fmi3_shim.c -o <id>.so
 *   -ldl -lpthread -lm
 */
#include "ftv_shim_common.c" /* loading, exit handler (4a, 4d), GUID slot, categories */

#include <math.h>

#include "fmi3Functions.h"

/* ------------------------------------------------------------------ the real API */
#define API(X)                          \
    X(fmi3InstantiateCoSimulation)      \
    X(fmi3FreeInstance)                 \
    X(fmi3EnterInitializationMode)      \
    X(fmi3ExitInitializationMode)       \
    X(fmi3EnterEventMode)               \
    X(fmi3Terminate)                    \
    X(fmi3Reset)                        \
    X(fmi3GetFloat64)                   \
    X(fmi3GetInt32)                     \
    X(fmi3GetInt64)                     \
    X(fmi3GetUInt64)                    \
    X(fmi3GetBoolean)                   \
    X(fmi3GetString)                    \
    X(fmi3SetFloat64)                   \
    X(fmi3SetInt32)                     \
    X(fmi3SetInt64)                     \
    X(fmi3SetUInt64)                    \
    X(fmi3SetBoolean)                   \
    X(fmi3SetString)                    \
    X(fmi3GetFMUState)                  \
    X(fmi3SetFMUState)                  \
    X(fmi3FreeFMUState)                 \
    X(fmi3SerializedFMUStateSize)       \
    X(fmi3SerializeFMUState)            \
    X(fmi3DeserializeFMUState)          \
    X(fmi3GetDirectionalDerivative)     \
    X(fmi3EnterConfigurationMode)       \
    X(fmi3ExitConfigurationMode)        \
    X(fmi3UpdateDiscreteStates)         \
    X(fmi3EnterStepMode)                \
    X(fmi3GetOutputDerivatives)         \
    X(fmi3DoStep)

#define DECLARE(name) name##TYPE *name;
static struct { API(DECLARE) } R;
DEFINE_LOOKUP(API)

typedef struct {
    fmi3Instance real;
    fmi3InstanceEnvironment host_env;
    fmi3LogMessageCallback host_log;
    int host_logging;
    Categories cat;    /* the host's categories (fmi3SetDebugLogging) */
    fmi3Status worst;  /* worst status logged during the current call */
    int fatal;         /* pythonfmu3 returned fmi3Fatal: its instance must not be touched */
    double start_s;    /* fmi3EnterInitializationMode's startTime (6) */
    int first_step;    /* the next fmi3DoStep is the first since then (6) */
} Shim;

static void log_to(fmi3InstanceEnvironment env, fmi3LogMessageCallback cb, fmi3Status status,
                   const char *category, const char *msg)
{
    if (cb != NULL) cb(env, status, category, msg);
}

static const char *status_category(fmi3Status s)
{
    switch (s) {
        case fmi3Warning: return "logStatusWarning";
        case fmi3Discard: return "logStatusDiscard";
        case fmi3Error: return "logStatusError";
        case fmi3Fatal: return "logStatusFatal";
        default: return "logAll";
    }
}

static void shim_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message)
{
    Shim *s = (Shim *)env;
    if (s == NULL || message == NULL) return;
    if (status > s->worst) s->worst = status;
    const char *cat = (category && *category) ? category : status_category(status);
    if (!categories_pass(&s->cat, s->host_logging, status < fmi3Warning, cat)) return;
    log_to(s->host_env, s->host_log, status, cat, message);
}

static fmi3Status shim_error(Shim *s, const char *msg)
{
    log_to(s->host_env, s->host_log, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

static fmi3Status refuse_after_fatal(Shim *s, const char *fn)
{
    char msg[256];
    snprintf(msg, sizeof msg,
             "%s refused: an earlier call on this instance returned fmi3Fatal (a Python "
             "exception reached pythonfmu3); free the instance and instantiate again", fn);
    return shim_error(s, msg);
}

static fmi3Status finish(Shim *s, fmi3Status st)
{
    finalize_after_loaded_libraries(); /* 4d: the call may have imported more */
    if (st == fmi3Fatal) s->fatal = 1;
    return st > s->worst ? st : s->worst;
}

/* ------------------------------------------------------------------ instances */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    char resources[4096], err[4096], slot[64];
    (void)intermediateUpdate; /* pythonfmu3 makes no intermediate updates */
    const char *expected = slot_guid(slot, sizeof slot);
    if (expected != NULL &&
        (instantiationToken == NULL || strcmp(instantiationToken, expected) != 0)) {
        snprintf(err, sizeof err,
                 "fmi3InstantiateCoSimulation: the instantiationToken passed (%s) is not this "
                 "FMU's (%s): the host read another modelDescription.xml than this "
                 "binary's; refusing to instantiate",
                 instantiationToken ? instantiationToken : "NULL", expected);
        log_to(instanceEnvironment, logMessage, fmi3Error, "logStatusError", err);
        return NULL;
    }
    if (resourcePath != NULL && strstr(resourcePath, "%20") != NULL) {
        /* 4i: pythonfmu3 reads resourcePath as a URI and turns each "%20" into a space,
         * so it would load the FMU's code from another folder than this (a native path,
         * FMI 3.0 sec. 2.3.1): no escape exists, refuse */
        snprintf(err, sizeof err,
                 "fmi3InstantiateCoSimulation: the resourcePath (%s) contains \"%%20\", "
                 "which pythonfmu3 0.3.4 reads as a space; extract the FMU into a folder "
                 "whose path has no \"%%20\"", resourcePath);
        log_to(instanceEnvironment, logMessage, fmi3Error, "logStatusError", err);
        return NULL;
    }
    resources_path(resourcePath, 0, resources, sizeof resources);
    if (!load_real(resources, lookup_api, err, sizeof err)) {
        log_to(instanceEnvironment, logMessage, fmi3Error, "logStatusError", err);
        return NULL;
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    s->host_env = instanceEnvironment;
    s->host_log = logMessage;
    s->host_logging = loggingOn ? 1 : 0;
    s->worst = fmi3OK;
    s->real = R.fmi3InstantiateCoSimulation(
        instanceName, instantiationToken, resourcePath, visible, fmi3True, eventModeUsed,
        earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
        s, shim_logger, NULL);
    finalize_after_loaded_libraries(); /* 4d: the instance imported the FMU's code */
    if (s->real == NULL) {
        free(s);
        return NULL;
    }
    return (fmi3Instance)s;
}

void fmi3FreeInstance(fmi3Instance c)
{
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    if (s->real && !s->fatal) {
        R.fmi3FreeInstance(s->real); /* 4b: its pending messages still reach us */
        finalize_after_loaded_libraries(); /* 4d */
    } /* 4c: else leak pythonfmu3's part rather than release its objects twice */
    categories_free(&s->cat);
    free(s);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Shim *s = (Shim *)c;
    if (s == NULL) return fmi3Error;
    s->host_logging = loggingOn ? 1 : 0;
    return categories_set(&s->cat, nCategories, categories) ? fmi3OK : fmi3Error;
}

/* ------------------------------------------------------------------ forwarded */
#define FORWARD_BODY(fn, call)                                        \
    Shim *s = (Shim *)c;                                              \
    if (s == NULL || s->real == NULL) return fmi3Error;               \
    if (s->fatal) return refuse_after_fatal(s, #fn);                  \
    s->worst = fmi3OK;                                                \
    return finish(s, call);
#define FORWARD(fn, ...) FORWARD_BODY(fn, R.fn(s->real, __VA_ARGS__))
#define FORWARD0(fn) FORWARD_BODY(fn, R.fn(s->real))

static fmi3Status enter_initialization(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    FORWARD(fmi3EnterInitializationMode, toleranceDefined, tolerance, startTime,
            stopTimeDefined, stopTime)
}
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmi3Status st = enter_initialization(c, toleranceDefined, tolerance, startTime,
                                         stopTimeDefined, stopTime);
    if (c != NULL && st <= fmi3Warning) {
        ((Shim *)c)->start_s = startTime; /* 6: the time the first step starts from */
        ((Shim *)c)->first_step = 1;
    }
    return st;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { FORWARD0(fmi3ExitInitializationMode) }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { FORWARD0(fmi3EnterEventMode) }
fmi3Status fmi3Terminate(fmi3Instance c) { FORWARD0(fmi3Terminate) }
static fmi3Status reset(fmi3Instance c) { FORWARD0(fmi3Reset) }
fmi3Status fmi3Reset(fmi3Instance c)
{
    if (c != NULL) ((Shim *)c)->first_step = 0; /* 6: until the next initialization */
    return reset(c);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { FORWARD0(fmi3EnterConfigurationMode) }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { FORWARD0(fmi3ExitConfigurationMode) }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { FORWARD0(fmi3EnterStepMode) }

/* the accessors pythonfmu3 implements differ only in name and element type (sec. 2.2.6) */
#define FORWARD_VALUES(fn, T)                                                           \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], \
                  size_t nValues)                                                        \
    {                                                                                   \
        FORWARD(fn, vr, nvr, values, nValues)                                           \
    }
FORWARD_VALUES(fmi3GetFloat64, fmi3Float64)
FORWARD_VALUES(fmi3GetInt32, fmi3Int32)
FORWARD_VALUES(fmi3GetInt64, fmi3Int64)
FORWARD_VALUES(fmi3GetUInt64, fmi3UInt64)
FORWARD_VALUES(fmi3GetBoolean, fmi3Boolean)
FORWARD_VALUES(fmi3GetString, fmi3String)
FORWARD_VALUES(fmi3SetFloat64, const fmi3Float64)
FORWARD_VALUES(fmi3SetInt32, const fmi3Int32)
FORWARD_VALUES(fmi3SetInt64, const fmi3Int64)
FORWARD_VALUES(fmi3SetUInt64, const fmi3UInt64)
FORWARD_VALUES(fmi3SetBoolean, const fmi3Boolean)
FORWARD_VALUES(fmi3SetString, const fmi3String)

static fmi3Status get_state(fmi3Instance c, fmi3FMUState *state)
{
    FORWARD(fmi3GetFMUState, state)
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    /* 4g: a host may pass a state it got before, to be updated (FMI 3.0 sec. 2.2.11);
     * pythonfmu3 overwrites the pointer and leaks the old state: free it first */
    if (state != NULL && *state != NULL) {
        fmi3Status st = fmi3FreeFMUState(c, state);
        if (st > fmi3Warning) return st;
        *state = NULL;
    }
    return get_state(c, state);
}
static fmi3Status set_state(fmi3Instance c, fmi3FMUState state)
{
    FORWARD(fmi3SetFMUState, state)
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    if (c != NULL) ((Shim *)c)->first_step = 0; /* 6: the state has its own time */
    return set_state(c, state);
}
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    FORWARD(fmi3FreeFMUState, state)
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    FORWARD(fmi3SerializedFMUStateSize, state, size)
}
static fmi3Status serialize(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size)
{
    FORWARD(fmi3SerializeFMUState, state, bytes, size)
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[],
                                 size_t size)
{
    /* 4h: pythonfmu3 copies the host's `size` bytes from the state's serialized form
     * without checking its length: a smaller buffer gets a cut state, a larger one a read
     * past the end of the bytes object. Copy exactly the serialized size; refuse a buffer
     * smaller than it (FMI 3.0 sec. 2.2.11: the size fmi3SerializedFMUStateSize gives) */
    size_t needed = 0;
    fmi3Status st = fmi3SerializedFMUStateSize(c, state, &needed);
    if (st > fmi3Warning) return st;
    if (size < needed) {
        char msg[256];
        snprintf(msg, sizeof msg,
                 "fmi3SerializeFMUState: the buffer given holds %zu bytes, the state needs "
                 "%zu (fmi3SerializedFMUStateSize); nothing was written", size, needed);
        return shim_error((Shim *)c, msg);
    }
    return serialize(c, state, bytes, needed);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state)
{
    FORWARD(fmi3DeserializeFMUState, bytes, size, state)
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    FORWARD(fmi3GetDirectionalDerivative, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
            sensitivity, nSensitivity)
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    FORWARD(fmi3GetOutputDerivatives, vr, nvr, orders, values, nValues)
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    fmi3Boolean b[5] = {fmi3False, fmi3False, fmi3False, fmi3False, fmi3False};
    fmi3Float64 next = 0.0; /* 4f: our own outputs, initialised, copied back */
    Shim *s = (Shim *)c;
    fmi3Status st = fmi3Error;
    if (s != NULL && s->real != NULL && !s->fatal) {
        s->worst = fmi3OK;
        st = finish(s, R.fmi3UpdateDiscreteStates(s->real, &b[0], &b[1], &b[2], &b[3], &b[4],
                                                  &next));
    } else if (s != NULL && s->fatal) {
        return refuse_after_fatal(s, "fmi3UpdateDiscreteStates");
    }
    fmi3Boolean *out[5] = {discreteStatesNeedUpdate, terminateSimulation,
                           nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged,
                           nextEventTimeDefined};
    for (int i = 0; i < 5; i++)
        if (out[i]) *out[i] = b[i];
    if (nextEventTime) *nextEventTime = next;
    return st;
}

/* 6: does the first step start at the start time? (else an error message in msg) */
static int step_starts_at_fmu_time(Shim *s, double t, char *msg, size_t size)
{
    if (!s->first_step) return 1;
    if (fabs(t - s->start_s) <= 1e-9 * fmax(1.0, fabs(s->start_s))) return 1;
    snprintf(msg, size,
             "fmi3DoStep refused: the first step's currentCommunicationPoint = %.17g s is not "
             "the FMU's time %.17g s (the startTime of fmi3EnterInitializationMode; FMI 3.0 "
             "sec. 4.2.1): the host %s. Start from the start time, or restore an FMU state "
             "(fmi3SetFMUState) first",
             t, s->start_s, t > s->start_s ? "skipped ahead" : "went back");
    return 0;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Shim *s = (Shim *)c;
    char msg[512];
    if (s == NULL || s->real == NULL) return fmi3Error;
    if (s->fatal) return refuse_after_fatal(s, "fmi3DoStep");
    if (!step_starts_at_fmu_time(s, currentCommunicationPoint, msg, sizeof msg))
        return shim_error(s, msg);
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False; /* 4f */
    fmi3Float64 last = currentCommunicationPoint;
    s->worst = fmi3OK;
    fmi3Status st = finish(s, R.fmi3DoStep(s->real, currentCommunicationPoint,
                                           communicationStepSize,
                                           noSetFMUStatePriorToCurrentPoint, &event,
                                           &terminate, &early, &last));
    if (eventHandlingNeeded) *eventHandlingNeeded = event;
    if (terminateSimulation) *terminateSimulation = terminate;
    if (earlyReturn) *earlyReturn = early;
    if (lastSuccessfulTime) *lastSuccessfulTime = last;
    s->first_step = 0; /* 6: later steps are the Python adapter's to check */
    return st;
}

/* ------------------------------------------------------------------ answered here (4e) */
static fmi3Status unsupported(fmi3Instance c, const char *fn, const char *why)
{
    char msg[512];
    snprintf(msg, sizeof msg, "%s is not supported by this FMU: %s", fn, why);
    if (c == NULL) return fmi3Error;
    return shim_error((Shim *)c, msg);
}

#define NO_TYPE "it declares no variable of this type (pythonfmu3 0.3.4 has no such accessor)"
#define NO_CLOCKS "it has no clocks (pythonfmu3 0.3.4 has no clocked variables)"
#define CS_ONLY "it is a co-simulation FMU (no ModelExchange interface)"
#define UNSUPPORTED_VALUES(fn, T)                                                          \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[],    \
                  size_t nValues)                                                           \
    {                                                                                      \
        (void)vr, (void)nvr, (void)values, (void)nValues;                                  \
        return unsupported(c, #fn, NO_TYPE);                                               \
    }
UNSUPPORTED_VALUES(fmi3GetFloat32, fmi3Float32)
UNSUPPORTED_VALUES(fmi3GetInt8, fmi3Int8)
UNSUPPORTED_VALUES(fmi3GetUInt8, fmi3UInt8)
UNSUPPORTED_VALUES(fmi3GetInt16, fmi3Int16)
UNSUPPORTED_VALUES(fmi3GetUInt16, fmi3UInt16)
UNSUPPORTED_VALUES(fmi3GetUInt32, fmi3UInt32)
UNSUPPORTED_VALUES(fmi3SetFloat32, const fmi3Float32)
UNSUPPORTED_VALUES(fmi3SetInt8, const fmi3Int8)
UNSUPPORTED_VALUES(fmi3SetUInt8, const fmi3UInt8)
UNSUPPORTED_VALUES(fmi3SetInt16, const fmi3Int16)
UNSUPPORTED_VALUES(fmi3SetUInt16, const fmi3UInt16)
UNSUPPORTED_VALUES(fmi3SetUInt32, const fmi3UInt32)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return unsupported(c, "fmi3GetBinary", NO_TYPE);
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return unsupported(c, "fmi3SetBinary", NO_TYPE);
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    return unsupported(c, "fmi3GetClock", NO_CLOCKS);
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    return unsupported(c, "fmi3SetClock", NO_CLOCKS);
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *n)
{
    (void)vr, (void)n;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies",
                       "the dependencies are in modelDescription.xml (ModelStructure)");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies",
                       "the dependencies are in modelDescription.xml (ModelStructure)");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

#define UNSUPPORTED_CLOCK_FN(fn, ...)                                                     \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__) \
    {                                                                                     \
        (void)vr, (void)nvr;                                                              \
        return unsupported(c, #fn, NO_CLOCKS);                                            \
    }
UNSUPPORTED_CLOCK_FN(fmi3GetIntervalDecimal, fmi3Float64 intervals[],
                     fmi3IntervalQualifier qualifiers[])
UNSUPPORTED_CLOCK_FN(fmi3GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                     fmi3IntervalQualifier qualifiers[])
UNSUPPORTED_CLOCK_FN(fmi3GetShiftDecimal, fmi3Float64 shifts[])
UNSUPPORTED_CLOCK_FN(fmi3GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
UNSUPPORTED_CLOCK_FN(fmi3SetIntervalDecimal, const fmi3Float64 intervals[])
UNSUPPORTED_CLOCK_FN(fmi3SetIntervalFraction, const fmi3UInt64 counters[],
                     const fmi3UInt64 resolutions[])
UNSUPPORTED_CLOCK_FN(fmi3SetShiftDecimal, const fmi3Float64 shifts[])
UNSUPPORTED_CLOCK_FN(fmi3SetShiftFraction, const fmi3UInt64 counters[],
                     const fmi3UInt64 resolutions[])

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return unsupported(c, "fmi3EvaluateDiscreteStates", NO_CLOCKS);
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition", NO_CLOCKS);
}

static void refuse_instantiation(const char *fn, fmi3InstanceEnvironment env,
                                 fmi3LogMessageCallback logMessage, const char *why)
{
    char msg[512];
    snprintf(msg, sizeof msg, "%s refused: %s; use fmi3InstantiateCoSimulation", fn, why);
    log_to(env, logMessage, fmi3Error, "logStatusError", msg);
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn;
    refuse_instantiation("fmi3InstantiateModelExchange", instanceEnvironment, logMessage,
                         CS_ONLY);
    return NULL;
}
fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse_instantiation("fmi3InstantiateScheduledExecution", instanceEnvironment, logMessage,
                         "it is a co-simulation FMU (no ScheduledExecution interface)");
    return NULL;
}

/* Model Exchange functions: no instance of this FMU is a Model Exchange one */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterContinuousTimeMode", CS_ONLY);
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return unsupported(c, "fmi3CompletedIntegratorStep", CS_ONLY);
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return unsupported(c, "fmi3SetTime", CS_ONLY);
}
#define UNSUPPORTED_ME_ARRAY(fn, T)                                                       \
    fmi3Status fn(fmi3Instance c, T x[], size_t n)                                        \
    {                                                                                     \
        (void)x, (void)n;                                                                 \
        return unsupported(c, #fn, CS_ONLY);                                              \
    }
UNSUPPORTED_ME_ARRAY(fmi3SetContinuousStates, const fmi3Float64)
UNSUPPORTED_ME_ARRAY(fmi3GetContinuousStateDerivatives, fmi3Float64)
UNSUPPORTED_ME_ARRAY(fmi3GetEventIndicators, fmi3Float64)
UNSUPPORTED_ME_ARRAY(fmi3GetContinuousStates, fmi3Float64)
UNSUPPORTED_ME_ARRAY(fmi3GetNominalsOfContinuousStates, fmi3Float64)
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{
    (void)n;
    return unsupported(c, "fmi3GetNumberOfEventIndicators", CS_ONLY);
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{
    (void)n;
    return unsupported(c, "fmi3GetNumberOfContinuousStates", CS_ONLY);
}
