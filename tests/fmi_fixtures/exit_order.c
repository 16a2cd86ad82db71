/*
 * LD_PRELOAD library: reports the order in which the process's exit handlers run.
 *
 * Every __cxa_atexit registration (atexit() in a shared library, C++ static destructors)
 * is wrapped; when a wrapped handler runs, "EXIT <n> <library file name>" goes to stderr
 * (n: the registration's number, 0 first). C++ std::string destructors (thousands, from
 * scipy's tables) are not reported. Used by tests/test_hosts_soak.py to check that the
 * FMU's shim finalizes the interpreter before the exit handlers of the libraries Python
 * loaded (OpenSSL's OPENSSL_cleanup, numpy's and scipy's C++ static destructors).
 *
 * Build: cc -shared -fPIC -O1 exit_order.c -o exit_order.so -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#define MAX_RECORDS 65536

typedef int cxa_atexit_fn(void (*)(void *), void *, void *);

struct record {
    void (*fn)(void *);
    void *arg;
    int n;
};

static struct record records[MAX_RECORDS];
static int nrecords;

static void handler(void *p)
{
    struct record *r = (struct record *)p;
    Dl_info info;
    if (dladdr((void *)r->fn, &info) && info.dli_fname &&
        !(info.dli_sname && strstr(info.dli_sname, "basic_string"))) {
        const char *base = strrchr(info.dli_fname, '/');
        char line[512];
        int len = snprintf(line, sizeof line, "EXIT %d %s\n", r->n, base ? base + 1 : info.dli_fname);
        if (len > 0) (void)!write(2, line, (size_t)len < sizeof line ? (size_t)len : sizeof line - 1);
    }
    r->fn(r->arg);
}

int __cxa_atexit(void (*fn)(void *), void *arg, void *dso)
{
    static cxa_atexit_fn *real;
    if (real == NULL) real = (cxa_atexit_fn *)dlsym(RTLD_NEXT, "__cxa_atexit");
    if (nrecords >= MAX_RECORDS) return real(fn, arg, dso);
    struct record *r = &records[nrecords];
    r->fn = fn;
    r->arg = arg;
    r->n = nrecords++;
    return real(handler, r, dso);
}
