/*
 * legsea_pyshim: the binary of a self-loading Python FMU, FMI 2.0 (docs/interop.md,
 * "Self-loading FMUs"; its FMI 3.0 twin is legsea_pyshim3.c).
 *
 * pythonfmu's binary calls the Python C API but does not link libpython: it
 * expects the host process to provide it. This shim becomes the FMU's
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's library is bundled beside
 * it as <modelIdentifier>_pythonfmu.so. On the first FMI call the shim finds and
 * loads libpython unless the host already has it, then pythonfmu's library
 * (legsea_pyshim_core.h, shared with the FMI 3.0 shim), and forwards every FMI 2.0
 * function it exports.
 *
 * When no libpython can be loaded, fmi2Instantiate logs why through the
 * logger callback (status fmi2Error, category "logStatusError") and returns
 * NULL. The environment variable LEGSEA_PYSHIM_VERBOSE=1 logs the mode chosen.
 *
 * One function is not only forwarded: fmi2GetDirectionalDerivative, which pythonfmu 0.7
 * answers with fmi2Error, calls the Python slave's legsea_directional_derivative (the slave
 * claimed at fmi2Instantiate and fmi2Reset, released at fmi2FreeInstance:
 * legsea_pyshim_slaves.h); an instance without such a slave is forwarded as before.
 */
#define _GNU_SOURCE
#include "fmi2Functions.h"

#define LEGSEA_PYSHIM_LIST(X) \
    X(fmi2GetTypesPlatform) X(fmi2GetVersion) X(fmi2SetDebugLogging) X(fmi2Instantiate) \
    X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) \
    X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) \
    X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) \
    X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

#include "legsea_pyshim_core.h"
#include "legsea_pyshim_slaves.h"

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
    if (functions && functions->logger) {
        if (!ok)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", *problem ? problem : "legsea_pyshim: pythonfmu's library lacks fmi2Instantiate");
        else if (verbose())
            functions->logger(functions->componentEnvironment, instanceName, fmi2OK, "logAll",
                              "legsea_pyshim: %s", mode);
    } else if (!ok) {
        fprintf(stderr, "%s\n", problem);
    }
    if (!ok) return NULL;
    slaves_forget_unclaimed();
    fmi2Component c = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                                        loggingOn);
    slaves_claim(c, instanceName, functions ? functions->componentEnvironment : NULL,
                 functions ? (void (*)(void))functions->logger : NULL);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    slaves_drop(c);
    if (ready() && p_fmi2FreeInstance) p_fmi2FreeInstance(c);
}

/* pythonfmu's Reset constructs a new Python slave: claim it */
fmi2Status fmi2Reset(fmi2Component c) {
    if (!ready() || !p_fmi2Reset) return fmi2Error;
    slaves_forget_unclaimed();
    fmi2Status st = p_fmi2Reset(c);
    slaves_reclaim(c);
    return st;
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

/* the Python slave's derivatives, dz = (d unknowns u / d knowns z) . dv (legsea_pyshim_slaves.h);
 * pythonfmu's own answer (fmi2Error) for an instance without a slave of ours */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    if (!ready()) return fmi2Error;
    slave_entry e;
    char msg[1024];
    int rc = slaves_directional(c, u, nu, z, nz, dv, dz, &e, msg, sizeof msg);
    if (rc < 0)
        return p_fmi2GetDirectionalDerivative ? p_fmi2GetDirectionalDerivative(c, u, nu, z, nz, dv, dz) : fmi2Error;
    if (rc > 0 && e.logger)
        ((fmi2CallbackLogger)e.logger)(e.env, e.name, fmi2Error, "logStatusError", "%s", msg);
    return rc ? fmi2Error : fmi2OK;
}
