/*
 * LegSeaPlantNative as an FMI 3.0 co-simulation FMU, from the SAME model source.
 *
 * This file #includes legsea_plant_native.c (the model, its state handling and its FMI 2.0
 * layer) with fmi2FullName redefined, so the FMI 2.0 functions become legsea2_fmi2...
 * symbols that no FMI 2.0 host looks for, and implements the FMI 3.0 API on top of them: one instance
 * wraps one FMI 2.0 component; value reference 0 is `time`, the independent variable, and
 * FMI 3.0 value reference r > 0 is the FMI 2.0 one r - 1 (the numbering of the pythonfmu3
 * FMU fmi3/LegSeaPlant.fmu);
 * the FMU state functions are the FMI 2.0 ones. Every other FMI 3.0 function logs why and
 * returns fmi3Error (fmi3OK for an empty request). The FMI 2.0 FMU is built from
 * legsea_plant_native.c alone and does not change.
 */
#include "fmi2Functions.h"
/* fmpy's fmi2Functions.h adds no prefix: every fmi2X used below expands to fmi2FullName(fmi2X) */
#undef fmi2FullName
#define fmi2FullName(name) legsea2_##name
#include "legsea_plant_native.c"

#include "fmi3Functions.h"

#define VR_TIME 0u

typedef struct {
    fmi2Component inner;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[128];
    fmi2CallbackFunctions cb;
} inst3_t;

static void log3(inst3_t *w, fmi3Status st, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (w->log) w->log(w->env, st, "logStatusError", buf);
}

/* the FMI 2.0 layer logs through this: forwarded to the FMI 3.0 logger */
static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat,
                    fmi2String fmt, ...) {
    (void)name; (void)cat;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst3_t *w = env;
    if (w && w->log) w->log(w->env, (fmi3Status)st, "logStatusError", buf);
}

static void *calloc2(size_t n, size_t s) { return calloc(n, s); }

static fmi3Status st3(fmi2Status s) { return s == fmi2Pending ? fmi3Error : (fmi3Status)s; }

static fmi3Status unsupported(fmi3Instance instance, const char *what) {
    if (instance) log3(instance, fmi3Error, "%s: %s is not supported by this FMU", ((inst3_t *)instance)->name, what);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)instance; (void)on; (void)n; (void)cat; return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean vis,
                                         fmi3Boolean logging, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediate) {
    (void)res; (void)vis; (void)logging; (void)earlyReturnAllowed; (void)required; (void)intermediate;
    inst3_t tmp = {0};
    tmp.env = env; tmp.log = logMessage;
    snprintf(tmp.name, sizeof tmp.name, "%s", name ? name : "");
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        log3(&tmp, fmi3Error, "instantiation token %s does not match this binary (%s)", token ? token : "(null)", MODEL_GUID);
        return NULL;
    }
    if (eventModeUsed) { log3(&tmp, fmi3Error, "%s: event mode is not supported", tmp.name); return NULL; }
    if (nRequired) { log3(&tmp, fmi3Error, "%s: intermediate variables are not supported", tmp.name); return NULL; }
    inst3_t *w = calloc(1, sizeof *w);
    if (!w) return NULL;
    *w = tmp;
    w->cb.logger = logger2;
    w->cb.allocateMemory = calloc2;
    w->cb.freeMemory = free;
    w->cb.componentEnvironment = w;
    w->inner = fmi2Instantiate(w->name, fmi2CoSimulation, MODEL_GUID, NULL, &w->cb, fmi2False, fmi2False);
    if (!w->inner) { free(w); return NULL; }
    return w;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean vis,
                                          fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage) {
    (void)token; (void)res; (void)vis; (void)logging;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "model exchange is not supported (co-simulation only)");
    (void)name;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean vis,
                                               fmi3Boolean logging, fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)res; (void)vis; (void)logging; (void)clockUpdate; (void)lock; (void)unlock;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "scheduled execution is not supported (co-simulation only)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    inst3_t *w = instance;
    if (!w) return;
    fmi2FreeInstance(w->inner);
    free(w);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    inst3_t *w = instance;
    fmi2Status s = fmi2SetupExperiment(w->inner, tolDef, tol, start, stopDef, stop);
    if (s != fmi2OK) return st3(s);
    return st3(fmi2EnterInitializationMode(w->inner));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return st3(fmi2ExitInitializationMode(((inst3_t *)instance)->inner));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "event mode"); }
fmi3Status fmi3Terminate(fmi3Instance instance) { return st3(fmi2Terminate(((inst3_t *)instance)->inner)); }
fmi3Status fmi3Reset(fmi3Instance instance) { return st3(fmi2Reset(((inst3_t *)instance)->inner)); }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    inst3_t *w = instance;
    if (nValues != nvr) { log3(w, fmi3Error, "%s: %zu values for %zu scalar variables", w->name, nValues, nvr); return fmi3Error; }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) { values[i] = ((comp_t *)w->inner)->s.t; continue; }
        fmi2ValueReference r = vr[i] - 1;
        fmi2Status s = fmi2GetReal(w->inner, &r, 1, &values[i]);
        if (s != fmi2OK) return st3(s);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    inst3_t *w = instance;
    if (nValues != nvr) { log3(w, fmi3Error, "%s: %zu values for %zu scalar variables", w->name, nValues, nvr); return fmi3Error; }
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == VR_TIME) { log3(w, fmi3Error, "%s: `time` cannot be set", w->name); return fmi3Error; }
    for (size_t i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i] - 1;
        fmi2Status s = fmi2SetReal(w->inner, &r, 1, &values[i]);
        if (s != fmi2OK) return st3(s);
    }
    return fmi3OK;
}

/* the plant has Float64 variables only */
#define NO_SUCH_TYPE(T, N)                                                                                          \
    fmi3Status fmi3Get##N(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nv) {  \
        (void)vr; (void)values; (void)nv;                                                                           \
        return nvr ? unsupported(instance, "fmi3Get" #N " (this FMU has Float64 variables only)") : fmi3OK;          \
    }                                                                                                               \
    fmi3Status fmi3Set##N(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t nv) { \
        (void)vr; (void)values; (void)nv;                                                                           \
        return nvr ? unsupported(instance, "fmi3Set" #N " (this FMU has Float64 variables only)") : fmi3OK;          \
    }
NO_SUCH_TYPE(fmi3Float32, Float32)
NO_SUCH_TYPE(fmi3Int8, Int8)
NO_SUCH_TYPE(fmi3UInt8, UInt8)
NO_SUCH_TYPE(fmi3Int16, Int16)
NO_SUCH_TYPE(fmi3UInt16, UInt16)
NO_SUCH_TYPE(fmi3Int32, Int32)
NO_SUCH_TYPE(fmi3UInt32, UInt32)
NO_SUCH_TYPE(fmi3Int64, Int64)
NO_SUCH_TYPE(fmi3UInt64, UInt64)
NO_SUCH_TYPE(fmi3Boolean, Boolean)
NO_SUCH_TYPE(fmi3String, String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t nv) {
    (void)vr; (void)sizes; (void)values; (void)nv;
    return nvr ? unsupported(instance, "fmi3GetBinary (this FMU has Float64 variables only)") : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t nv) {
    (void)vr; (void)sizes; (void)values; (void)nv;
    return nvr ? unsupported(instance, "fmi3SetBinary (this FMU has Float64 variables only)") : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values; return nvr ? unsupported(instance, "fmi3GetClock (no clocks)") : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values; return nvr ? unsupported(instance, "fmi3SetClock (no clocks)") : fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n; return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t eid[],
                                       fmi3ValueReference independents[], size_t eii[], fmi3DependencyKind kinds[],
                                       size_t n) {
    (void)dependent; (void)eid; (void)independents; (void)eii; (void)kinds; (void)n;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

/* the FMU state is the FMI 2.0 layer's: the whole state_t, copied and serialized byte for byte */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return st3(fmi2GetFMUstate(((inst3_t *)instance)->inner, (fmi2FMUstate *)state));
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    return st3(fmi2SetFMUstate(((inst3_t *)instance)->inner, (fmi2FMUstate)state));
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return st3(fmi2FreeFMUstate(((inst3_t *)instance)->inner, (fmi2FMUstate *)state));
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    return st3(fmi2SerializedFMUstateSize(((inst3_t *)instance)->inner, (fmi2FMUstate)state, size));
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    return st3(fmi2SerializeFMUstate(((inst3_t *)instance)->inner, (fmi2FMUstate)state, (fmi2Byte *)bytes, size));
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    return st3(fmi2DeSerializeFMUstate(((inst3_t *)instance)->inner, (const fmi2Byte *)bytes, size,
                                               (fmi2FMUstate *)state));
}

/* the FMI 2.0 layer's directional derivatives (outputs with respect to inputs: exactly zero, the
 * plant has no feedthrough), value references shifted by one (0 is `time` here) */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                        fmi3Float64 sens[], size_t nsens) {
    inst3_t *w = instance;
    if (ns != nk || nsens != nu) {
        log3(w, fmi3Error, "%s: fmi3GetDirectionalDerivative: %zu seeds for %zu knowns, %zu sensitivities for %zu unknowns",
             w->name, ns, nk, nsens, nu);
        return fmi3Error;
    }
    fmi2ValueReference uu[N_VARS + 1], kk[N_VARS + 1];
    if (nu > N_VARS || nk > N_VARS) { log3(w, fmi3Error, "%s: fmi3GetDirectionalDerivative: too many variables", w->name); return fmi3Error; }
    for (size_t i = 0; i < nu; i++) uu[i] = u[i] == VR_TIME ? (fmi2ValueReference)N_VARS : u[i] - 1;
    for (size_t i = 0; i < nk; i++) kk[i] = k[i] == VR_TIME ? (fmi2ValueReference)N_VARS : k[i] - 1;
    return st3(fmi2GetDirectionalDerivative(w->inner, uu, nu, kk, nk, seed, sens));
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return unsupported(instance, "configuration mode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return unsupported(instance, "configuration mode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[],
                                  fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)iv; (void)q; return unsupported(instance, "fmi3GetIntervalDecimal (no clocks)");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                                   fmi3UInt64 r[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)c; (void)r; (void)q; return unsupported(instance, "fmi3GetIntervalFraction (no clocks)");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s; return unsupported(instance, "fmi3GetShiftDecimal (no clocks)");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                                fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; return unsupported(instance, "fmi3GetShiftFraction (no clocks)");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 iv[]) {
    (void)vr; (void)n; (void)iv; return unsupported(instance, "fmi3SetIntervalDecimal (no clocks)");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                   const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; return unsupported(instance, "fmi3SetIntervalFraction (no clocks)");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s; return unsupported(instance, "fmi3SetShiftDecimal (no clocks)");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; return unsupported(instance, "fmi3SetShiftFraction (no clocks)");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return unsupported(instance, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *c,
                                    fmi3Boolean *d, fmi3Boolean *e, fmi3Float64 *f) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; return unsupported(instance, "fmi3UpdateDiscreteStates");
}

/* model exchange: not supported */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return unsupported(instance, "model exchange"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean no, fmi3Boolean *ev, fmi3Boolean *term) {
    (void)no; (void)ev; (void)term; return unsupported(instance, "model exchange");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 t) { (void)t; return unsupported(instance, "model exchange"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) {
    (void)d; (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 e[], size_t n) {
    (void)e; (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n; return unsupported(instance, "model exchange");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n; return unsupported(instance, "model exchange");
}

/* co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3OK; }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nv) {
    (void)vr; (void)orders; (void)values; (void)nv;
    return nvr ? unsupported(instance, "fmi3GetOutputDerivatives") : fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    inst3_t *w = instance;
    fmi2Status s = fmi2DoStep(w->inner, t, h, noPrior);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = s == fmi2OK ? t + h : t;
    return st3(s);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clock, fmi3Float64 t) {
    (void)clock; (void)t; return unsupported(instance, "scheduled execution");
}
