/*
 * legsea_pyshim: the binary of a self-loading Python FMU (docs/interop.md, "Self-loading FMUs").
 *
 * pythonfmu's binary calls the Python C API but does not link libpython: it
 * expects the host process to provide it. This shim becomes the FMU's
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's library is bundled beside
 * it as <modelIdentifier>_pythonfmu.so. On the first FMI call the shim
 *
 *   1. looks for the Python C API already in the process (a Python host: fmpy,
 *      libcosimpy, our master): if Py_IsInitialized resolves globally, nothing
 *      is loaded and nothing is initialized twice;
 *   2. otherwise loads libpython with global symbols: the file named by the
 *      environment variable LEGSEA_LIBPYTHON if set, else the one recorded at
 *      build time in resources/legsea_pyshim.txt (line "libpython=PATH"), else
 *      that file's soname on the loader's search path; if PYTHONHOME is unset it
 *      sets it to the recorded interpreter prefix ("home=PATH"; with
 *      LEGSEA_LIBPYTHON, the prefix that library lives in: PREFIX/lib/libpython*);
 *   3. loads pythonfmu's library (local symbols, deep binding) and forwards
 *      every FMI 2.0 function it exports.
 *
 * When no libpython can be loaded, fmi2Instantiate logs why through the
 * logger callback (status fmi2Error, category "logStatusError") and returns
 * NULL. The environment variable LEGSEA_PYSHIM_VERBOSE=1 logs the mode chosen.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static pthread_once_t once = PTHREAD_ONCE_INIT;
static void *original = NULL;
static char problem[2 * PATH_MAX + 512] = "";
static char mode[PATH_MAX + 64] = "";

#define FMI2_LIST(X) \
    X(fmi2GetTypesPlatform) X(fmi2GetVersion) X(fmi2SetDebugLogging) X(fmi2Instantiate) \
    X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) \
    X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) \
    X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) \
    X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

#define DECLARE(name) static name##TYPE *p_##name = NULL;
FMI2_LIST(DECLARE)

static void dirname_of(char *path) {
    char *s = strrchr(path, '/');
    if (s) *s = 0; else strcpy(path, ".");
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
    /* the recorded interpreter: <fmu>/binaries/linux64/x.so -> <fmu>/resources/legsea_pyshim.txt */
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
            if (py) {  /* PREFIX/lib/libpythonX.Y.so -> PREFIX */
                snprintf(home, sizeof home, "%s", lib);
                dirname_of(home); dirname_of(home);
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
#define RESOLVE(name) p_##name = (name##TYPE *)dlsym(original, #name);
    FMI2_LIST(RESOLVE)
}

static int ready(void) {
    pthread_once(&once, load);
    return original != NULL;
}

/* ------------------------------------------------------------------ the FMI 2.0 API, forwarded */

const char *fmi2GetTypesPlatform(void) {
    return ready() && p_fmi2GetTypesPlatform ? p_fmi2GetTypesPlatform() : fmi2TypesPlatform;
}

const char *fmi2GetVersion(void) {
    return ready() && p_fmi2GetVersion ? p_fmi2GetVersion() : fmi2Version;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    int ok = ready() && p_fmi2Instantiate;
    const char *verbose = getenv("LEGSEA_PYSHIM_VERBOSE");
    if (functions && functions->logger) {
        if (!ok)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", *problem ? problem : "legsea_pyshim: pythonfmu's library lacks fmi2Instantiate");
        else if (verbose && *verbose == '1')
            functions->logger(functions->componentEnvironment, instanceName, fmi2OK, "logAll",
                              "legsea_pyshim: %s", mode);
    } else if (!ok) {
        fprintf(stderr, "%s\n", problem);
    }
    if (!ok) return NULL;
    return p_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                             loggingOn);
}

void fmi2FreeInstance(fmi2Component c) {
    if (ready() && p_fmi2FreeInstance) p_fmi2FreeInstance(c);
}

#define FORWARD(name, params, args) \
    fmi2Status name params { \
        if (!ready() || !p_##name) return fmi2Error; \
        return p_##name args; \
    }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                              fmi2Boolean stopDefined, fmi2Real stop),
        (c, tolDefined, tol, start, stopDefined, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s),
        (c, b, n, s))
FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                       const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                       fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer order[], const fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior), (c, t, h, noSetPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
