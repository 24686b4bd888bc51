/*
 * LegSeaPlantNative: the leg + SEA plant as a Python-free FMI 2.0 co-simulation FMU.
 *
 * The same model, variables, units, parameters and state handling as the pythonfmu
 * FMU LegSeaPlant; the equations are documented once, in docs/model.md ("Plant"), and
 * mirror legsea_core/plant.py and geometry.py line by line:
 *   phi''   = (-D phi' - m g d3 sin phi + tau_D + tau_SEA) / (m d3^2)        Eq. (28)
 *   Delta'' = U_eq - F_R/m_C - zeta Delta' - (k/m_C) Delta                   Eq. (22)
 *   tau_SEA = -k Delta d6 d7 sin(delta) / L_SEA                               Eqs. (4), (23)
 *   F_R/m_C = (m/m_C) g d3 sin(phi) L_SEA / (d6 d7 sin delta)                 Eq. (9)
 *   L_SEA^2 = d4^2 + d5^2 + d6^2 + 2 d6 (d4 sin b - d5 cos b), b = alpha+phi  Eq. (10)
 * with every geometric term from one function, sea_kernel (the mirror of legsea_core.geometry.kernel,
 * in src/native_common/legsea_sea_kernel.h, shared with the C controller),
 * integrated by classical RK4 with inputs held, in the fewest equal substeps not larger
 * than max_internal_step. Value references and start values come from
 * legsea_plant_native_vars.h, generated from the Python FMU by `cosim build`.
 *
 * Besides the FMI functions it exports legsea_plant_rhs(), legsea_plant_outputs() and
 * legsea_plant_kernel() for the tests that compare it with the Python core.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "legsea_plant_native_vars.h"

#include "legsea_sea_kernel.h"

/* the plant's parameters 0..14 are PlantParams' fields in the order plant_constants() reads them */
typedef char plant_parameter_order_check[(VR_m == 0 && (int)VR_sigma == (int)PP_sigma) ? 1 : -1];

typedef struct {
    double v[N_VARS];     /* every variable by value reference */
    double x[4];          /* phi, phi_dot, delta, delta_dot */
    double t;
    consts_t c;
    int initialized, params_changed, failed;
} state_t;

typedef struct {
    state_t s;
    char name[128];
    fmi2CallbackFunctions cb;
} comp_t;

static void logf_(comp_t *c, fmi2Status st, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", "%s", buf);
}

/* resolve the constants (legsea_sea_kernel.h) and check the RK4 substep; NULL or an error message */
static const char *configure(const double *v, consts_t *c, char *err, size_t n) {
    if (plant_constants(v + VR_m, "", c, err, n)) return err;
    if (!(v[VR_max_internal_step] > 0)) {
        snprintf(err, n, "`max_internal_step` must be positive, got %.17g", v[VR_max_internal_step]);
        return err;
    }
    return NULL;
}

/* Eqs. (28), (22), (9), (23): same operations, same order as legsea_core.plant.rhs */
static void rhs(const consts_t *c, const double *x, const double *u, double *d) {
    double phi = x[0], w = x[1], dl = x[2], dld = x[3], k[2];
    sea_kernel(c, phi, 0, k);
    double L = k[0];
    double arm = c->d6 * c->d7 * k[1] / L;
    double tau = -c->k * dl * arm;
    double sphi = sin(phi);
    double phi_dd = (-c->D * w - c->m * c->g * c->d3 * sphi + u[1] + tau) / c->J;
    double fr_over_mc = (c->m / c->m_C) * c->g * c->d3 * sphi / arm;
    double dl_dd = u[0] - fr_over_mc - c->zeta * dld - c->omega2 * dl;
    d[0] = w; d[1] = phi_dd; d[2] = dld; d[3] = dl_dd;
}

static void rk4(const consts_t *c, double *x, const double *u, double h) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    double h2 = 0.5 * h;
    rhs(c, x, u, k1);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h2 * k1[i];
    rhs(c, y, u, k2);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h2 * k2[i];
    rhs(c, y, u, k3);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h * k3[i];
    rhs(c, y, u, k4);
    double h6 = h / 6.0;
    for (int i = 0; i < 4; i++) x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* Eqs. (7), (10), (24), (25): same as legsea_core.plant.outputs */
static void outputs(const consts_t *c, const double *x, double *y) {
    double phi = x[0], w = x[1], dl = x[2], dld = x[3], k[8];
    sea_kernel(c, phi, 2, k);
    double L = k[0], g0 = k[5], g1 = k[6];
    double tau = dl / g0;
    y[0] = phi; y[1] = w; y[2] = tau; y[3] = (dld - tau * g1 * w) / g0; y[4] = dl; y[5] = L; y[6] = -c->k * dl;
}

/* the paper's initial values (x1, x2, z1, z2) as a state, Eqs. (24)-(25) */
static void initial_state(const consts_t *c, const double *v, double *x) {
    double phi0 = v[VR_phi0], w0 = v[VR_phi_dot0], t0 = v[VR_tau0], td0 = v[VR_tau_dot0], k[8];
    sea_kernel(c, phi0, 2, k);
    double g0 = k[5], g1 = k[6];
    x[0] = phi0; x[1] = w0; x[2] = t0 * g0; x[3] = td0 * g0 + t0 * g1 * w0;
}

static void publish(state_t *s) {
    double y[7];
    outputs(&s->c, s->x, y);
    s->v[VR_phi] = y[0]; s->v[VR_phi_dot] = y[1]; s->v[VR_tau_sea] = y[2]; s->v[VR_tau_sea_dot] = y[3];
    s->v[VR_delta] = y[4]; s->v[VR_L_sea] = y[5]; s->v[VR_F_sea] = y[6];
}

static fmi2Status refresh(comp_t *c) {
    state_t *s = &c->s;
    if (s->params_changed) {
        char err[256];
        if (configure(s->v, &s->c, err, sizeof err)) {
            logf_(c, fmi2Error, "%s: %s", c->name, err);
            s->failed = 1;
            for (int i = 0; i < N_OUTPUTS; i++) s->v[OUTPUT_VRS[i]] = NAN;
            return fmi2Error;
        }
        s->failed = 0;
        s->params_changed = 0;
        if (!s->initialized) initial_state(&s->c, s->v, s->x);
    }
    if (!s->failed) publish(s);
    return s->failed ? fmi2Error : fmi2OK;
}

/* ------------------------------------------------------------------ test hooks */

int legsea_plant_rhs(const double *vars, const double *x, const double *u, double *dx) {
    consts_t c;
    char err[256];
    if (configure(vars, &c, err, sizeof err)) return 1;
    rhs(&c, x, u, dx);
    return 0;
}

int legsea_plant_kernel(const double *vars, double phi, double *k) {
    consts_t c;
    char err[256];
    if (configure(vars, &c, err, sizeof err)) return 1;
    sea_kernel(&c, phi, 2, k);
    return 0;
}

int legsea_plant_outputs(const double *vars, const double *x, double *y) {
    consts_t c;
    char err[256];
    if (configure(vars, &c, err, sizeof err)) return 1;
    outputs(&c, x, y);
    return 0;
}

/* ------------------------------------------------------------------ FMI 2.0 */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)res; (void)vis; (void)log;
    if (type != fmi2CoSimulation) return NULL;
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "GUID %s does not match this binary (%s)", guid ? guid : "(null)", MODEL_GUID);
        return NULL;
    }
    comp_t *c = calloc(1, sizeof(comp_t));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    if (cb) c->cb = *cb;
    memcpy(c->s.v, START_VALUES, sizeof c->s.v);
    c->s.params_changed = 1;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_def, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_def, fmi2Real stop) {
    (void)tol_def; (void)tol; (void)stop_def; (void)stop;
    ((comp_t *)c)->s.t = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    comp_t *cc = c;
    fmi2Status st = refresh(cc);
    cc->s.initialized = 1;
    return st;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    comp_t *cc = c;
    memset(&cc->s, 0, sizeof cc->s);
    memcpy(cc->s.v, START_VALUES, sizeof cc->s.v);
    cc->s.params_changed = 1;
    return fmi2OK;
}

static int is_parameter(unsigned int vr) { return vr <= LAST_PARAMETER_VR; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    comp_t *cc = c;
    if (cc->s.params_changed && !cc->s.failed) refresh(cc);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS) { logf_(cc, fmi2Error, "%s: no variable with value reference %u", cc->name, vr[i]); return fmi2Error; }
        value[i] = cc->s.v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    comp_t *cc = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || IS_OUTPUT[vr[i]]) {
            logf_(cc, fmi2Error, "%s: value reference %u cannot be set", cc->name, vr[i]);
            return fmi2Error;
        }
        if (is_parameter(vr[i]) && cc->s.initialized && IS_FIXED[vr[i]]) {
            logf_(cc, fmi2Error, "%s: fixed parameter with value reference %u cannot change after initialization", cc->name, vr[i]);
            return fmi2Error;
        }
        cc->s.v[vr[i]] = value[i];
        if (is_parameter(vr[i])) { cc->s.params_changed = 1; cc->s.failed = 0; }
    }
    return fmi2OK;
}

static fmi2Status no_such_type(fmi2Component c, size_t n) {
    if (n == 0) return fmi2OK;
    logf_(c, fmi2Error, "%s: this FMU has only Real variables", ((comp_t *)c)->name);
    return fmi2Error;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { (void)vr; (void)v; return no_such_type(c, n); }

/* the complete internal state is the state_t struct: copy it, serialize it byte for byte */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    state_t *s = *state ? (state_t *)*state : malloc(sizeof(state_t));
    if (!s) return fmi2Error;
    *s = ((comp_t *)c)->s;
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (!state) return fmi2Error;
    ((comp_t *)c)->s = *(state_t *)state;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { (void)c; free(*state); *state = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state; *size = sizeof(state_t); return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)c;
    if (size < sizeof(state_t)) return fmi2Error;
    memcpy(bytes, state, sizeof(state_t));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)c;
    if (size != sizeof(state_t)) return fmi2Error;
    state_t *s = malloc(sizeof(state_t));
    if (!s) return fmi2Error;
    memcpy(s, bytes, sizeof(state_t));
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    logf_(c, fmi2Error, "%s: directional derivatives are not provided", ((comp_t *)c)->name);
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)order; (void)v; return no_such_type(c, n);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)order; (void)v; return no_such_type(c, n);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    (void)no_prior;
    comp_t *cc = c;
    state_t *s = &cc->s;
    if (s->params_changed && refresh(cc) != fmi2OK) return fmi2Error;
    if (s->failed) { logf_(cc, fmi2Error, "%s: cannot step at t=%.12g", cc->name, t); return fmi2Error; }
    if (!(h > 0)) { logf_(cc, fmi2Error, "%s: step size must be positive, got %.17g", cc->name, h); return fmi2Error; }
    int n = (int)ceil(h / s->v[VR_max_internal_step] - 1e-9);
    if (n < 1) n = 1;
    double sub = h / n, u[2] = {s->v[VR_U_eq], s->v[VR_tau_D]}, x[4];
    memcpy(x, s->x, sizeof x);
    for (int i = 0; i < n; i++) rk4(&s->c, x, u, sub);
    double lever = sin(x[0] + s->c.alpha + 0.5 * M_PI - s->c.sigma);
    if (isfinite(lever) && lever <= 1e-3) {
        double lo = s->c.sigma - s->c.alpha - 0.5 * M_PI;
        logf_(cc, fmi2Error, "%s: after the step to t=%.12g the link angle phi=%.6g rad left the SEA's "
              "working range (%.4f, %.4f) rad, where its lever arm d6 d7 sin(delta)/L is positive",
              cc->name, t + h, x[0], lo, lo + M_PI);
        s->failed = 1;
        return fmi2Discard;
    }
    memcpy(s->x, x, sizeof x);
    s->t = t + h;
    publish(s);
    for (int i = 0; i < N_OUTPUTS; i++)
        if (!isfinite(s->v[OUTPUT_VRS[i]])) {
            logf_(cc, fmi2Error, "%s: non-finite output after the step at t=%.12g (h=%.17g)", cc->name, t, h);
            s->failed = 1;
            return fmi2Discard;
        }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)c; (void)k; *v = fmi2OK; return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k;
    *v = ((comp_t *)c)->s.t;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)c; (void)k; *v = 0; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)c; (void)k; *v = fmi2False; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)c; (void)k; *v = ""; return fmi2Discard; }
