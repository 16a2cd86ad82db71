/*
 * What the ftv FMI 2.0 and FMI 3.0 shims share (#included by ftv_fmi2_shim.c and
 * ftv_fmi3_shim.c, not compiled on its own): loading libpython for a non-Python host,
 * loading pythonfmu's binary from the shim's own directory, the exit handler that works
 * around the two exit-time lifetime bugs both pythonfmu 0.7.0 and pythonfmu3 0.3.4 have
 * (points 4a and 4d of ftv_fmi2_shim.c's header), the GUID / instantiationToken slot and
 * the host's log categories. Everything here is static: each shim is one translation unit.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <link.h>
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(__x86_64__) && defined(__GLIBC__)
/* bind to the oldest glibc versions so the FMU loads on older distributions too */
__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");
__asm__(".symver pthread_mutex_lock,pthread_mutex_lock@GLIBC_2.2.5");
__asm__(".symver pthread_mutex_unlock,pthread_mutex_unlock@GLIBC_2.2.5");
#endif

#define REAL_LIB "libpythonfmu-export.so"

/* "ftv-guid-slot:" then 49 bytes that the build overwrites with the GUID (FMI 2.0) or the
 * instantiationToken (FMI 3.0) and NULs; volatile so that the compiler cannot fold the
 * placeholder into the comparison */
#define GUID_TAG "ftv-guid-slot:"
static volatile const char GUID_SLOT[64] =
    GUID_TAG "?????????????????????????????????????????????????";

/* the identifier the build wrote into the slot, or NULL for an unpatched slot (no check) */
static const char *slot_guid(char *buf, size_t size)
{
    size_t k = 0;
    for (; k + 1 < size && GUID_SLOT[sizeof GUID_TAG - 1 + k]; k++)
        buf[k] = GUID_SLOT[sizeof GUID_TAG - 1 + k];
    buf[k] = '\0';
    return buf[0] == '?' ? NULL : buf;
}

/* ------------------------------------------------------------------ log categories */
typedef struct {
    size_t n;
    char **cat;
} Categories;

static void categories_free(Categories *c)
{
    for (size_t i = 0; i < c->n; i++) free(c->cat[i]);
    free(c->cat);
    c->cat = NULL;
    c->n = 0;
}

static int categories_set(Categories *c, size_t n, const char *const names[])
{
    categories_free(c);
    if (n == 0 || names == NULL) return 1;
    c->cat = (char **)calloc(n, sizeof(char *));
    if (c->cat == NULL) return 0;
    for (size_t i = 0; i < n; i++) c->cat[c->n++] = strdup(names[i] ? names[i] : "");
    return 1;
}

/* a message below warning goes to the host only if it enabled debug logging and, when
 * it named categories, this one (or logAll); warnings and errors always go */
static int categories_pass(const Categories *c, int host_logging, int below_warning,
                           const char *cat)
{
    if (!below_warning) return 1;
    if (!host_logging) return 0;
    if (c->n == 0) return 1;
    for (size_t i = 0; i < c->n; i++)
        if (strcmp(c->cat[i], cat) == 0 || strcmp(c->cat[i], "logAll") == 0) return 1;
    return 0;
}

/* ------------------------------------------------------------------ loading */
static void *R_handle = NULL;
static pthread_mutex_t R_lock = PTHREAD_MUTEX_INITIALIZER;
static void (*R_finalize)(void) = NULL; /* pythonfmu's finalizePythonInterpreter */
static unsigned long long R_adds = 0;   /* dlpi_adds when the exit handler was registered */

static void own_dir(char *buf, size_t size)
{
    Dl_info info;
    buf[0] = '\0';
    if (dladdr((void *)&own_dir, &info) && info.dli_fname) {
        snprintf(buf, size, "%s", info.dli_fname);
        char *slash = strrchr(buf, '/');
        if (slash) *slash = '\0';
        else snprintf(buf, size, ".");
    }
}

/* the resources directory as a file system path: from a file URI (FMI 2.0, %XX decoded)
 * or a path (FMI 3.0 resourcePath, taken as is); trailing '/' removed */
static void resources_path(const char *where, int is_uri, char *buf, size_t size)
{
    const char *p = where ? where : "";
    if (is_uri && strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (is_uri && strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    size_t j = 0;
    for (size_t i = 0; p[i] && j + 1 < size; i++) {
        if (is_uri && p[i] == '%' && p[i + 1] && p[i + 2]) {
            char hex[3] = {p[i + 1], p[i + 2], 0};
            buf[j++] = (char)strtol(hex, NULL, 16);
            i += 2;
        } else {
            buf[j++] = p[i];
        }
    }
    buf[j] = '\0';
    while (j > 1 && buf[j - 1] == '/') buf[--j] = '\0';
}

static int python_present(void) { return dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL; }

static int load_python(const char *resources, char *err, size_t errsize)
{
    if (python_present()) return 1;
    const char *env = getenv("FTV_FMU_LIBPYTHON");
    if (env && *env) {
        if (dlopen(env, RTLD_NOW | RTLD_GLOBAL) && python_present()) return 1;
        snprintf(err, errsize, "FTV_FMU_LIBPYTHON=%s cannot be loaded: %s", env, dlerror());
        return 0;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/ftv_libpython.txt", resources);
    FILE *f = fopen(path, "r");
    char tried[2048] = "";
    if (f) {
        char line[4096];
        while (fgets(line, sizeof line, f)) {
            line[strcspn(line, "\r\n")] = '\0';
            if (!*line || line[0] == '#') continue;
            if (dlopen(line, RTLD_NOW | RTLD_GLOBAL) && python_present()) {
                fclose(f);
                return 1;
            }
            size_t len = strlen(tried);
            snprintf(tried + len, sizeof tried - len, "%s%s", len ? ", " : "", line);
        }
        fclose(f);
    }
    snprintf(err, errsize,
             "no Python runtime in this process and none could be loaded (tried: %s). "
             "Set FTV_FMU_LIBPYTHON=/path/to/libpython3.X.so (or LD_PRELOAD it), and "
             "PYTHONPATH to a site-packages with numpy and scipy; see docs/FMU_HOSTS.md",
             tried[0] ? tried : "nothing");
    return 0;
}

/* 4a: reset pythonfmu's PyState holder while it is alive (before the C++ runtime
 * destroys it; see the header); 4d: once, from the latest registration */
static void finalize_real_at_exit(void)
{
    pthread_mutex_lock(&R_lock);
    void (*finalize)(void) = R_finalize;
    R_finalize = NULL; /* the earlier registrations find nothing left to do */
    pthread_mutex_unlock(&R_lock);
    if (finalize != NULL) finalize();
}

static int count_loads(struct dl_phdr_info *info, size_t size, void *data)
{
    if (size >= offsetof(struct dl_phdr_info, dlpi_adds) + sizeof info->dlpi_adds)
        *(unsigned long long *)data = info->dlpi_adds;
    return 1; /* the count is the same in every entry: the first is enough */
}

/* 4d: keep the exit handler behind (= run before) every library loaded so far */
static void finalize_after_loaded_libraries(void)
{
    unsigned long long adds = 0;
    dl_iterate_phdr(count_loads, &adds);
    pthread_mutex_lock(&R_lock);
    if (R_finalize != NULL && adds != R_adds) {
        R_adds = adds;
        atexit(finalize_real_at_exit);
    }
    pthread_mutex_unlock(&R_lock);
}

static void pin_self(void)
{
    Dl_info info;
    if (dladdr((void *)&pin_self, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}

/* the standard's function table: lookup(handle, path, err, errsize) fills it */
typedef int (*LookupFn)(void *h, const char *path, char *err, size_t errsize);

/* load libpython (if needed) and pythonfmu's binary once per process */
static int load_real(const char *resources, LookupFn lookup, char *err, size_t errsize)
{
    int ok = 1;
    pthread_mutex_lock(&R_lock);
    if (R_handle == NULL) {
        if (!load_python(resources, err, errsize)) {
            ok = 0;
        } else {
            char dir[4096], path[4200];
            own_dir(dir, sizeof dir);
            snprintf(path, sizeof path, "%s/%s", dir, REAL_LIB);
            void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
            if (h == NULL) {
                snprintf(err, errsize, "cannot load %s: %s", path, dlerror());
                ok = 0;
            } else if ((ok = lookup(h, path, err, errsize))) {
                R_handle = h; /* never unloaded: Python may hold its code */
                /* registered after the binary's static initialisers ran, so it runs
                 * before their exit handlers */
                R_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
                if (R_finalize != NULL) pin_self(); /* handler: see 4d */
            }
        }
    }
    pthread_mutex_unlock(&R_lock);
    return ok;
}

/* the function lookup of one standard: X-macro API(X) of the names, R their table */
#define LOOKUP_ONE(name)                                                      \
    if (ok && (R.name = (name##TYPE *)dlsym(h, #name)) == NULL) {            \
        snprintf(err, errsize, "%s has no function %s", path, #name);         \
        ok = 0;                                                              \
    }
#define DEFINE_LOOKUP(API)                                                    \
    static int lookup_api(void *h, const char *path, char *err, size_t errsize) \
    {                                                                         \
        int ok = 1;                                                           \
        API(LOOKUP_ONE)                                                       \
        return ok;                                                            \
    }
