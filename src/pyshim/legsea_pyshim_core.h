/*
 * legsea_pyshim_core.h: what the FMI 2.0 shim (legsea_pyshim.c) and the FMI 3.0 shim
 * (legsea_pyshim3.c) share: finding and loading libpython, then the original library
 * (docs/interop.md, "Self-loading FMUs").
 *
 * A front end includes its FMI headers, defines LEGSEA_PYSHIM_LIST(X) (X(name) for every
 * FMI function it forwards; name##TYPE is the header's function type) and then includes
 * this file. It gets, for every listed function, the pointer p_<name> into the original
 * library (NULL if that library lacks it), and
 *
 *   ready()   1 once the original library is loaded (the first call does the loading);
 *   problem   why not, when ready() is 0 (a sentence for the host's log);
 *   mode      what was done, when ready() is 1 (for LEGSEA_PYSHIM_VERBOSE=1).
 *
 * The loading, on the first FMI call:
 *
 *   1. if the Python C API is already in the process (a Python host: fmpy, libcosimpy,
 *      our master; Py_IsInitialized resolves globally), nothing is loaded and nothing is
 *      initialized twice;
 *   2. otherwise libpython is loaded with global symbols: the file named by the
 *      environment variable LEGSEA_LIBPYTHON if set, else the one recorded at build time
 *      in resources/legsea_pyshim.txt (line "libpython=PATH"), else that file's soname on
 *      the loader's search path; if PYTHONHOME is unset it is set to the recorded
 *      interpreter prefix ("home=PATH"; with LEGSEA_LIBPYTHON, the prefix that library
 *      lives in: PREFIX/lib/libpython*, or PREFIX/lib/<multiarch>/libpython* as Debian's);
 *   3. the original library, <dir>/<name>_pythonfmu.so beside the shim <dir>/<name>.so,
 *      is loaded (local symbols, deep binding) and every listed function looked up.
 *
 * The FMU's root is three levels above the shim (<fmu>/binaries/<platform>/<name>.so),
 * the same for FMI 2.0 (linux64) and FMI 3.0 (x86_64-linux).
 */
#ifndef LEGSEA_PYSHIM_CORE_H
#define LEGSEA_PYSHIM_CORE_H

#ifndef LEGSEA_PYSHIM_LIST
#error "define LEGSEA_PYSHIM_LIST(X) before including legsea_pyshim_core.h"
#endif

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static pthread_once_t once = PTHREAD_ONCE_INIT;
static void *original = NULL;
static char problem[2 * PATH_MAX + 512] = "";
static char mode[PATH_MAX + 64] = "";

#define LEGSEA_PYSHIM_DECLARE(name) static name##TYPE *p_##name = NULL;
LEGSEA_PYSHIM_LIST(LEGSEA_PYSHIM_DECLARE)

static void dirname_of(char *path) {
    char *s = strrchr(path, '/');
    if (s) *s = 0; else strcpy(path, ".");
}

/* 1 if the last component of path is lib or lib64 (where a prefix keeps its libraries) */
static int is_lib_dir(const char *path) {
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    return strcmp(b, "lib") == 0 || strcmp(b, "lib64") == 0;
}

/* "key=value" from resources/legsea_pyshim.txt; 1 if found */
static int recorded(const char *config, const char *key, char *out, size_t size) {
    FILE *f = fopen(config, "r");
    char line[PATH_MAX + 64];
    size_t n = strlen(key);
    int found = 0;
    if (!f) return 0;
    while (!found && fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        if (strncmp(line, key, n) == 0 && line[n] == '=') {
            snprintf(out, size, "%s", line + n + 1);
            found = 1;
        }
    }
    fclose(f);
    return found;
}

static void load(void) {
    Dl_info info;
    char self[PATH_MAX], config[PATH_MAX + 64], lib[PATH_MAX] = "", home[PATH_MAX] = "";
    char target[PATH_MAX + 64];
    if (!dladdr((void *)&load, &info) || !info.dli_fname) {
        snprintf(problem, sizeof problem, "legsea_pyshim: cannot find its own file (dladdr failed)");
        return;
    }
    snprintf(self, sizeof self, "%s", info.dli_fname);
    /* the original: <dir>/<name>.so -> <dir>/<name>_pythonfmu.so */
    snprintf(target, sizeof target, "%s", self);
    char *dot = strrchr(target, '.');
    if (dot && strcmp(dot, ".so") == 0) *dot = 0;
    strncat(target, "_pythonfmu.so", sizeof target - strlen(target) - 1);
    /* the recorded interpreter: <fmu>/binaries/<platform>/x.so -> <fmu>/resources/legsea_pyshim.txt */
    char root[PATH_MAX];
    snprintf(root, sizeof root, "%s", self);
    dirname_of(root); dirname_of(root); dirname_of(root);
    snprintf(config, sizeof config, "%s/resources/legsea_pyshim.txt", root);

    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) {
        snprintf(mode, sizeof mode, "the host process already has the Python C API; nothing loaded");
    } else {
        const char *env = getenv("LEGSEA_LIBPYTHON");
        void *py = NULL;
        char tried[2 * PATH_MAX + 64] = "";
        if (env && *env) {
            snprintf(lib, sizeof lib, "%s", env);
            py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
            snprintf(tried, sizeof tried, "LEGSEA_LIBPYTHON=%s (%s)", lib, py ? "ok" : dlerror());
            if (py) {  /* PREFIX/lib/libpythonX.Y.so, PREFIX/lib/<multiarch>/libpythonX.Y.so -> PREFIX */
                snprintf(home, sizeof home, "%s", lib);
                dirname_of(home);
                if (!is_lib_dir(home)) {
                    char up[PATH_MAX];
                    snprintf(up, sizeof up, "%s", home);
                    dirname_of(up);
                    if (is_lib_dir(up)) snprintf(home, sizeof home, "%s", up);
                }
                dirname_of(home);
            }
        } else if (recorded(config, "libpython", lib, sizeof lib)) {
            py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
            snprintf(tried, sizeof tried, "%s (%s)", lib, py ? "ok" : dlerror());
            if (!py) {  /* the same soname on the loader's search path */
                const char *base = strrchr(lib, '/');
                base = base ? base + 1 : lib;
                py = dlopen(base, RTLD_NOW | RTLD_GLOBAL);
                size_t k = strlen(tried);
                snprintf(tried + k, sizeof tried - k, ", %s (%s)", base, py ? "ok" : dlerror());
                if (py) snprintf(lib, sizeof lib, "%s", base);
            } else {
                recorded(config, "home", home, sizeof home);
            }
        } else {
            snprintf(tried, sizeof tried, "no LEGSEA_LIBPYTHON and no libpython= line in %s", config);
        }
        if (!py) {
            snprintf(problem, sizeof problem,
                     "legsea_pyshim: no libpython could be loaded: %s. Set LEGSEA_LIBPYTHON to a shared "
                     "libpython (libpython3.X.so.1.0, from a Python built with --enable-shared) and, if "
                     "needed, PYTHONHOME to its prefix", tried);
            return;
        }
        const char *ph = getenv("PYTHONHOME");
        if ((!ph || !*ph) && *home) setenv("PYTHONHOME", home, 0);
        snprintf(mode, sizeof mode, "loaded %s globally; PYTHONHOME=%s", lib,
                 getenv("PYTHONHOME") ? getenv("PYTHONHOME") : "(unset)");
    }
    original = dlopen(target, RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND);
    if (!original) {
        snprintf(problem, sizeof problem, "legsea_pyshim: cannot load pythonfmu's library %s: %s",
                 target, dlerror());
        return;
    }
#define LEGSEA_PYSHIM_RESOLVE(name) p_##name = (name##TYPE *)dlsym(original, #name);
    LEGSEA_PYSHIM_LIST(LEGSEA_PYSHIM_RESOLVE)
}

static int ready(void) {
    pthread_once(&once, load);
    return original != NULL;
}

/* LEGSEA_PYSHIM_VERBOSE=1: log the mode chosen at instantiation */
static int verbose(void) {
    const char *v = getenv("LEGSEA_PYSHIM_VERBOSE");
    return v && *v == '1';
}

#endif
