/* A first-order linear system as an FMI 2.0 Model Exchange FMU, for the ME group's tests
 * (tests/test_modelexchange.py, docs/modelexchange.md):
 *
 *     x' = -a x + u,      y = x + c u          (a direct feedthrough when c != 0)
 *
 * with x(t0) = x0. Value references: 0 x, 1 der(x), 2 u, 3 y, 4 a, 5 c, 6 x0, 7 xmax.
 * A step event: when xmax > 0 and an accepted integrator step ends with x > xmax,
 * fmi2CompletedIntegratorStep asks for Event Mode and fmi2NewDiscreteStates resets x to 0
 * (valuesOfContinuousStatesChanged); S3.xml declares it (completedIntegratorStep needed). The two
 * modelDescriptions built from this file (S1.xml: y depends on x only, c fixed at 0 by the
 * test; S2.xml: y depends on x and u) declare the output dependencies the group orders
 * connections by. FMI 2.0.4 §3 (Model Exchange) for the calling sequence; FMU states
 * (fmi2GetFMUstate ...) are supported for the rollback test. Functions this FMU does not
 * offer (serialization, directional derivatives, Integer/Boolean/String variables) return
 * fmi2Error and say so through the logger. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2Real time, x, u, a, c, x0, xmax;
    int mode;              /* 0 instantiated, 1 initialization, 2 event, 3 continuous */
    fmi2CallbackFunctions cb;
    char name[64];
} Model;

#define M ((Model *)c)

static fmi2Status unsupported(fmi2Component c, const char *f) {
    if (M->cb.logger) M->cb.logger(M->cb.componentEnvironment, M->name, fmi2Error, "error",
                                   "%s is not supported by this FMU", f);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)guid; (void)res; (void)vis; (void)log;
    if (type != fmi2ModelExchange) return NULL;
    Model *m = calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->a = 1.0; m->c = 0.0; m->x0 = 0.0;
    m->cb = *cb;
    strncpy(m->name, name ? name : "", sizeof(m->name) - 1);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1) {
    (void)tolDef; (void)tol; (void)stopDef; (void)t1; M->time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { M->mode = 1; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { M->x = M->x0; M->mode = 2; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { M->mode = 0; M->x = M->x0; return fmi2OK; }

static fmi2Real value(Model *m, fmi2ValueReference vr, int *ok) {
    *ok = 1;
    /* during initialization x is x0 (x is calculated from it) */
    fmi2Real x = m->mode == 1 ? m->x0 : m->x;
    switch (vr) {
    case 0: return x;
    case 1: return -m->a * x + m->u;
    case 2: return m->u;
    case 3: return x + m->c * m->u;
    case 4: return m->a;
    case 5: return m->c;
    case 6: return m->x0;
    case 7: return m->xmax;
    }
    *ok = 0;
    return 0.0;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        int ok;
        v[i] = value(M, vr[i], &ok);
        if (!ok) return unsupported(c, "fmi2GetReal of this value reference");
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 2: M->u = v[i]; break;
        case 4: M->a = v[i]; break;
        case 5: M->c = v[i]; break;
        case 6: M->x0 = v[i]; break;
        case 7: M->xmax = v[i]; break;
        default: return unsupported(c, "fmi2SetReal of this value reference");
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2GetInteger") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2GetBoolean") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2GetString") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2SetInteger") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2SetBoolean") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; return n ? unsupported(c, "fmi2SetString") : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Model *copy = *s ? (Model *)*s : malloc(sizeof(Model));
    if (!copy) return fmi2Error;
    *copy = *M;
    *s = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { *M = *(Model *)s; return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; free(*s); *s = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* Model Exchange */
fmi2Status fmi2EnterEventMode(fmi2Component c) { M->mode = 2; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    int reset = M->xmax > 0 && M->x > M->xmax;
    if (reset) M->x = 0.0;
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = reset ? fmi2True : fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { M->mode = 3; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enter,
                                       fmi2Boolean *term) {
    (void)noSet;
    *enter = (M->xmax > 0 && M->x > M->xmax) ? fmi2True : fmi2False;
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { M->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    if (n != 1) return unsupported(c, "fmi2SetContinuousStates with nx != 1");
    M->x = x[0];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    if (n != 1) return unsupported(c, "fmi2GetDerivatives with nx != 1");
    dx[0] = -M->a * M->x + M->u;
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    (void)z; return n ? unsupported(c, "fmi2GetEventIndicators with nz != 0") : fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    if (n != 1) return unsupported(c, "fmi2GetContinuousStates with nx != 1");
    x[0] = M->x;
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    if (n != 1) return unsupported(c, "fmi2GetNominalsOfContinuousStates with nx != 1");
    x[0] = 1.0;
    return fmi2OK;
}

/* Co-Simulation functions (not offered: this is an ME-only FMU; exported so that any
 * host that resolves every FMI 2 symbol loads it) */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v; return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nsp) {
    (void)t; (void)h; (void)nsp; return unsupported(c, "fmi2DoStep");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)s; (void)v; return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    (void)s; (void)v; return unsupported(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)s; (void)v; return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)s; (void)v; return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)s; (void)v; return unsupported(c, "fmi2GetStringStatus");
}
