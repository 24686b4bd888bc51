/*
 * One FMI 2.0 co-simulation FMU for an affine linear time-invariant subsystem, integrated exactly:
 *
 *     x' = A x + B u + b0                 (states x, inputs u)
 *     y  = C x + D u + d0                 (linear outputs; every state is an output too)
 *     e  = 1/2 [x;u]^T Q [x;u]            (quadratic outputs: energies)
 *
 * The matrices are C expressions of the parameters, generated from the Python declaration
 * (cosim/benchmarks/__init__.py, MODELS) into "model.h", which this file includes.
 *
 * Step (exact for polynomial inputs): over [t, t+h] each input is the polynomial
 *     u(t+tau) = u0 + u1 tau + u2 tau^2/2
 * with u1, u2 set by fmi2SetRealInputDerivatives (zero unless set; fmi2SetReal of an input
 * resets them, so a master that only sets values gets inputs held constant).
 * The augmented system z = [x; w0; w1; w2; 1] with w0' = w1, w1' = w2, w2' = 0 is linear and
 * autonomous, so z(t+h) = expm(M h) z(t) (Moler & Van Loan, "Nineteen dubious ways...", 2003,
 * method 3: scaling and squaring, here with a Taylor series of 24 terms after scaling to
 * ||M h||_1 <= 1/2; truncation < 1e-30 relative). After the step the FMU's inputs are the
 * polynomials evaluated at t+h (value and derivatives), until the master sets new ones.
 *
 * Output derivatives (fmi2GetRealOutputDerivatives, orders 1 and 2) are exact:
 *     x'  = A x + B u + b0,  x'' = A x' + B u'
 *     y'  = C x' + D u',     y'' = C x'' + D u''
 *     e'  = z^T Q z',        e'' = z'^T Q z' + z^T Q z''     (z = [x;u])
 * Directional derivatives (fmi2GetDirectionalDerivative): unknowns outputs or der(x), knowns
 * inputs or states; the Jacobian [[A B];[C D]] (for e: (Q z)^T, the exact linearisation).
 *
 * A model declared with a step limit has the parameter h_max_accepted: a doStep longer than it
 * returns fmi2Discard, logs why, and leaves the state unchanged (the master may roll back and
 * retry with a shorter step). The FMU state (fmi2GetFMUstate etc.) is the whole instance data
 * except the diagnostic output n_doStep, which counts every doStep call of the instance
 * (discarded and rolled-back ones included) so that a master's cost can be read from a run.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* The state, the input polynomials and every step's arithmetic in long double (x86-64: the
 * 64-bit-mantissa extended format; aarch64: quad): a step's round-off is then ~1e-19
 * relative, so that what a benchmark measures is the coupling, not this FMU's arithmetic
 * (two masses, three springs: Gauss-Seidel conserves the energy exactly in exact arithmetic,
 * and in double the expm's round-off alone drifted it by 8e-11 J over 1000 steps). The
 * interface (fmi2GetReal / fmi2SetReal) stays double. */
typedef long double lreal;

#define NXa (NX > 0 ? NX : 1)
#define NUa (NU > 0 ? NU : 1)
#define NYa (NY > 0 ? NY : 1)
#define NQa (NQ > 0 ? NQ : 1)
#define NZ (NX + NU)
#define NZa (NZ > 0 ? NZ : 1)
#define NM (NX + 3 * NU + 1)         /* augmented system: x, u, u', u'', 1 */

/* value references, in this order (the modelDescription is written in the same order) */
#define VR_X 0
#define VR_Y (VR_X + NX)
#define VR_Q (VR_Y + NY)
#define VR_U (VR_Q + NQ)
#define VR_DX (VR_U + NU)
#define VR_P (VR_DX + NX)
#define N_VR (VR_P + NP)
#define VR_CALLS N_VR               /* n_doStep: doStep calls of this instance */

enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR };

typedef struct {
    unsigned magic;
    double p[NP];
    lreal x[NXa];
    lreal u[NUa][3];            /* value, first and second time derivative */
    double t;
    int mode;
    /* matrices, row major, from the parameters */
    double A[NXa * NXa], B[NXa * NUa], b0[NXa];
    double C[NYa * NXa], D[NYa * NUa], d0[NYa];
    double Q[NQa * NZa * NZa];
} state_t;

typedef struct {
    state_t s;
    char name[128];
    int logging;
    double calls;                /* doStep calls, discarded ones included; not part of the FMU state */
    fmi2CallbackFunctions cb;
} comp_t;

#define MAGIC 0x4c544931u          /* "LTI1" */

static fmi2Status fail(comp_t *c, fmi2Status st, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, st,
                     st == fmi2Discard ? "logStatusDiscard" : "logStatusError", "%s", buf);
    if (st >= fmi2Error) c->s.mode = MODE_ERROR;
    return st;
}

static void reset_state(state_t *s) {
    memset(s, 0, sizeof *s);
    s->magic = MAGIC;
    for (int i = 0; i < NP; i++) s->p[i] = PARAM_START[i];
}

/* matrices from the parameters (model.h), states from their start parameters */
static void configure(state_t *s) {
    model_matrices(s->p, s->A, s->B, s->b0, s->C, s->D, s->d0, s->Q);
    for (int i = 0; i < NX; i++) s->x[i] = s->p[STATE_START[i]];
}

static fmi2Status check_configuration(comp_t *c) {
    state_t *s = &c->s;
    for (int i = 0; i < NP; i++) {
        if (!isfinite(s->p[i]) && !(PARAM_INF_OK[i] && s->p[i] > 0))
            return fail(c, fmi2Error, "parameter %s = %g: expected a finite number", PARAM_NAMES[i], s->p[i]);
        if (s->p[i] < PARAM_MIN[i] || (PARAM_POSITIVE[i] && !(s->p[i] > 0)))
            return fail(c, fmi2Error, "parameter %s = %g: expected %s %g", PARAM_NAMES[i], s->p[i],
                        PARAM_POSITIVE[i] ? ">" : ">=", PARAM_POSITIVE[i] ? 0.0 : PARAM_MIN[i]);
    }
    const double *m[] = {s->A, s->B, s->b0, s->C, s->D, s->d0, s->Q};
    const int n[] = {NXa * NXa, NXa * NUa, NXa, NYa * NXa, NYa * NUa, NYa, NQa * NZa * NZa};
    for (int k = 0; k < 7; k++)
        for (int i = 0; i < n[k]; i++)
            if (!isfinite(m[k][i]))
                return fail(c, fmi2Error, "the system matrices are not finite with these parameters");
    return fmi2OK;
}

/* ------------------------------------------------------------------ the linear algebra */

static void matmul(int n, const lreal *a, const lreal *b, lreal *out) {
    lreal tmp[NM * NM];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            lreal acc = 0.0;
            for (int k = 0; k < n; k++) acc += a[i * n + k] * b[k * n + j];
            tmp[i * n + j] = acc;
        }
    memcpy(out, tmp, sizeof(lreal) * n * n);
}

/* E = expm(M): scaling and squaring with a Taylor series (Moler & Van Loan 2003, method 3) */
static void expm(int n, const lreal *M, lreal *E) {
    lreal norm = 0.0, S[NM * NM], term[NM * NM];
    for (int j = 0; j < n; j++) {
        lreal col = 0.0;
        for (int i = 0; i < n; i++) col += fabsl(M[i * n + j]);
        if (col > norm) norm = col;
    }
    int s = 0;
    while (norm > 0.5 && s < 200) { norm *= 0.5; s++; }
    lreal scale = ldexpl(1.0L, -s);
    for (int i = 0; i < n * n; i++) { S[i] = M[i] * scale; E[i] = 0.0; term[i] = 0.0; }
    for (int i = 0; i < n; i++) { E[i * n + i] = 1.0; term[i * n + i] = 1.0; }
    for (int k = 1; k <= 24; k++) {
        matmul(n, term, S, term);
        for (int i = 0; i < n * n; i++) { term[i] /= k; E[i] += term[i]; }
    }
    for (int k = 0; k < s; k++) matmul(n, E, E, E);
}

/* x' = A x + B u + b0 and x'' = A x' + B u' at the current point */
static void state_derivatives(const state_t *s, lreal *dx, lreal *ddx) {
    for (int i = 0; i < NX; i++) {
        lreal acc = s->b0[i];
        for (int j = 0; j < NX; j++) acc += s->A[i * NXa + j] * s->x[j];
        for (int j = 0; j < NU; j++) acc += s->B[i * NUa + j] * s->u[j][0];
        dx[i] = acc;
    }
    for (int i = 0; i < NX; i++) {
        lreal acc = 0.0;
        for (int j = 0; j < NX; j++) acc += s->A[i * NXa + j] * dx[j];
        for (int j = 0; j < NU; j++) acc += s->B[i * NUa + j] * s->u[j][1];
        ddx[i] = acc;
    }
}

/* the value (order 0) or a time derivative (order 1, 2) of the Real with value reference vr */
static int real_value(const state_t *s, fmi2ValueReference vr, int order, double *out) {
    lreal dx[NXa + 1], ddx[NXa + 1];
    if (vr >= N_VR) return 0;
    if (order == 0 && vr >= VR_P) { *out = s->p[vr - VR_P]; return 1; }
    if (vr >= VR_U && vr < VR_DX) { *out = s->u[vr - VR_U][order]; return 1; }
    state_derivatives(s, dx, ddx);
    if (vr < VR_Y) {                           /* a state */
        int i = vr - VR_X;
        *out = order == 0 ? s->x[i] : order == 1 ? dx[i] : ddx[i];
        return 1;
    }
    if (vr >= VR_DX && vr < VR_P) {            /* der(state), order 0 only */
        if (order != 0) return 0;
        *out = dx[vr - VR_DX];
        return 1;
    }
    if (vr < VR_Q) {                           /* a linear output */
        int i = vr - VR_Y;
        lreal acc = order == 0 ? s->d0[i] : 0.0;
        for (int j = 0; j < NX; j++)
            acc += s->C[i * NXa + j] * (order == 0 ? s->x[j] : order == 1 ? dx[j] : ddx[j]);
        for (int j = 0; j < NU; j++) acc += s->D[i * NUa + j] * s->u[j][order];
        *out = acc;
        return 1;
    }
    if (vr < VR_U) {                           /* a quadratic output */
        const double *Q = s->Q + (vr - VR_Q) * NZa * NZa;
        lreal z[NZa], z1[NZa], z2[NZa];
        for (int j = 0; j < NX; j++) { z[j] = s->x[j]; z1[j] = dx[j]; z2[j] = ddx[j]; }
        for (int j = 0; j < NU; j++) { z[NX + j] = s->u[j][0]; z1[NX + j] = s->u[j][1]; z2[NX + j] = s->u[j][2]; }
        lreal acc = 0.0;
        for (int i = 0; i < NZ; i++)
            for (int j = 0; j < NZ; j++) {
                double q = Q[i * NZa + j];
                if (order == 0) acc += 0.5 * z[i] * q * z[j];
                else if (order == 1) acc += z[i] * q * z1[j];
                else acc += z1[i] * q * z1[j] + z[i] * q * z2[j];
            }
        *out = acc;
        return 1;
    }
    return 0;
}

/* d(unknown)/d(known): unknowns are outputs or der(x), knowns inputs or states */
static int partial(const state_t *s, fmi2ValueReference unknown, fmi2ValueReference known, double *out) {
    int kx = known < VR_Y ? (int)(known - VR_X) : -1;
    int ku = (known >= VR_U && known < VR_DX) ? (int)(known - VR_U) : -1;
    if (kx < 0 && ku < 0) return 0;
    if (unknown < VR_Y) { *out = (kx == (int)(unknown - VR_X)) ? 1.0 : 0.0; return 1; }
    if (unknown >= VR_DX && unknown < VR_P) {
        int i = unknown - VR_DX;
        *out = kx >= 0 ? s->A[i * NXa + kx] : s->B[i * NUa + ku];
        return 1;
    }
    if (unknown >= VR_Y && unknown < VR_Q) {
        int i = unknown - VR_Y;
        *out = kx >= 0 ? s->C[i * NXa + kx] : s->D[i * NUa + ku];
        return 1;
    }
    if (unknown >= VR_Q && unknown < VR_U) {
        const double *Q = s->Q + (unknown - VR_Q) * NZa * NZa;
        int k = kx >= 0 ? kx : NX + ku;
        lreal acc = 0.0;
        for (int j = 0; j < NX; j++) acc += Q[k * NZa + j] * s->x[j];
        for (int j = 0; j < NU; j++) acc += Q[k * NZa + NX + j] * s->u[j][0];
        *out = acc;
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------ FMI 2.0 */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((comp_t *)c)->logging = on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)location; (void)visible;
    if (!cb) return NULL;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb->logger)
            cb->logger(cb->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError",
                       type != fmi2CoSimulation ? "only co-simulation is supported"
                                                : "GUID %s does not match the FMU's " MODEL_GUID, guid ? guid : "(none)");
        return NULL;
    }
    comp_t *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = *cb;
    c->logging = logging ? 1 : 0;
    snprintf(c->name, sizeof c->name, "%s", name ? name : MODEL_NAME);
    reset_state(&c->s);
    configure(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    comp_t *k = c;
    if (k->s.mode != MODE_INSTANTIATED) return fail(k, fmi2Error, "fmi2SetupExperiment after initialization");
    k->s.t = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    comp_t *k = c;
    if (k->s.mode != MODE_INSTANTIATED) return fail(k, fmi2Error, "fmi2EnterInitializationMode called twice");
    k->s.mode = MODE_INIT;
    configure(&k->s);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    comp_t *k = c;
    if (k->s.mode != MODE_INIT) return fail(k, fmi2Error, "fmi2ExitInitializationMode outside initialization mode");
    configure(&k->s);
    fmi2Status st = check_configuration(k);
    if (st != fmi2OK) return st;
    k->s.mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { ((comp_t *)c)->s.mode = MODE_TERMINATED; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    comp_t *k = c;
    reset_state(&k->s);
    configure(&k->s);
    k->calls = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    comp_t *k = c;
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] == VR_CALLS) value[i] = k->calls;
        else if (!real_value(&k->s, vr[i], 0, &value[i]))
            return fail(k, fmi2Error, "fmi2GetReal: no Real variable with value reference %u", vr[i]);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    comp_t *k = c;
    int params = 0;
    for (size_t i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= VR_U && r < VR_DX) {
            lreal *u = k->s.u[r - VR_U];
            u[0] = value[i];
            u[1] = u[2] = 0.0;       /* derivatives apply to the value they came with */
        } else if (r >= VR_P && r < N_VR) {
            if (k->s.mode != MODE_INSTANTIATED && k->s.mode != MODE_INIT)
                return fail(k, fmi2Error, "parameter %s is fixed: it cannot be set after initialization",
                            PARAM_NAMES[r - VR_P]);
            k->s.p[r - VR_P] = value[i];
            params = 1;
        } else {
            return fail(k, fmi2Error, "fmi2SetReal: value reference %u is not an input or a parameter", r);
        }
    }
    if (params) configure(&k->s);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no String variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, fmi2Error, "the FMU has no String variables") : fmi2OK;
}

/* FMU state: a copy of the instance data */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    comp_t *k = c;
    state_t *s = *state ? (state_t *)*state : malloc(sizeof *s);
    if (!s) return fail(k, fmi2Error, "fmi2GetFMUstate: out of memory");
    *s = k->s;
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    comp_t *k = c;
    if (!state || ((state_t *)state)->magic != MAGIC)
        return fail(k, fmi2Error, "fmi2SetFMUstate: not a state of this FMU");
    k->s = *(state_t *)state;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state) { free(*state); *state = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(state_t);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size < sizeof(state_t)) return fail(c, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, need %zu", size, sizeof(state_t));
    memcpy(bytes, state, sizeof(state_t));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    state_t tmp;
    if (size != sizeof(state_t)) return fail(c, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size, sizeof(state_t));
    memcpy(&tmp, bytes, sizeof tmp);
    if (tmp.magic != MAGIC) return fail(c, fmi2Error, "fmi2DeSerializeFMUstate: not a state of this FMU");
    state_t *s = *state ? (state_t *)*state : malloc(sizeof *s);
    if (!s) return fail(c, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
    *s = tmp;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    comp_t *k = c;
    for (size_t i = 0; i < nUnknown; i++) {
        double acc = 0.0;
        for (size_t j = 0; j < nKnown; j++) {
            double d;
            if (!partial(&k->s, vUnknown[i], vKnown[j], &d))
                return fail(k, fmi2Error, "fmi2GetDirectionalDerivative: d(%u)/d(%u) is not defined: unknowns are "
                            "outputs or state derivatives, knowns inputs or states", vUnknown[i], vKnown[j]);
            acc += d * dvKnown[j];
        }
        dvUnknown[i] = acc;
    }
    return fmi2OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    comp_t *k = c;
    for (size_t i = 0; i < nvr; i++) {
        if (!(vr[i] >= VR_U && vr[i] < VR_DX))
            return fail(k, fmi2Error, "fmi2SetRealInputDerivatives: value reference %u is not an input", vr[i]);
        if (order[i] < 1 || order[i] > 2)
            return fail(k, fmi2Error, "fmi2SetRealInputDerivatives: order %d, expected 1 or 2", (int)order[i]);
        k->s.u[vr[i] - VR_U][order[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    comp_t *k = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_CALLS && order[i] >= 1 && order[i] <= 2) { value[i] = 0.0; continue; }
        if (!(vr[i] < VR_U))
            return fail(k, fmi2Error, "fmi2GetRealOutputDerivatives: value reference %u is not an output", vr[i]);
        if (order[i] < 1 || order[i] > 2)
            return fail(k, fmi2Error, "fmi2GetRealOutputDerivatives: order %d, expected 1 or 2", (int)order[i]);
        real_value(&k->s, vr[i], order[i], &value[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    comp_t *k = c;
    state_t *s = &k->s;
    (void)noSetPrior;
    k->calls += 1.0;
    if (s->mode != MODE_STEP) return fail(k, fmi2Error, "fmi2DoStep outside step mode");
    if (!(h > 0) || !isfinite(h)) return fail(k, fmi2Error, "fmi2DoStep: step size %g, expected a positive number", h);
    if (fabs(t - s->t) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0))
        return fail(k, fmi2Error, "fmi2DoStep at t=%.17g but the FMU is at t=%.17g", t, s->t);
#if HAS_STEP_LIMIT
    if (h > s->p[VR_H_MAX - VR_P])
        return fail(k, fmi2Discard, "step of %.17g s at t=%.17g is longer than h_max_accepted=%.17g s: "
                    "discarded, state unchanged", h, t, s->p[VR_H_MAX - VR_P]);
#endif
    lreal M[NM * NM], E[NM * NM], z[NM], z1[NM];
    memset(M, 0, sizeof M);
    const int iu = NX, iu1 = NX + NU, iu2 = NX + 2 * NU, ione = NX + 3 * NU;
    for (int i = 0; i < NX; i++) {
        for (int j = 0; j < NX; j++) M[i * NM + j] = (lreal)s->A[i * NXa + j] * h;
        for (int j = 0; j < NU; j++) M[i * NM + iu + j] = (lreal)s->B[i * NUa + j] * h;
        M[i * NM + ione] = (lreal)s->b0[i] * h;
    }
    for (int j = 0; j < NU; j++) {
        M[(iu + j) * NM + iu1 + j] = h;
        M[(iu1 + j) * NM + iu2 + j] = h;
    }
    expm(NM, M, E);
    for (int i = 0; i < NX; i++) z[i] = s->x[i];
    for (int j = 0; j < NU; j++) { z[iu + j] = s->u[j][0]; z[iu1 + j] = s->u[j][1]; z[iu2 + j] = s->u[j][2]; }
    z[ione] = 1.0;
    for (int i = 0; i < NM; i++) {
        lreal acc = 0.0;
        for (int j = 0; j < NM; j++) acc += E[i * NM + j] * z[j];
        z1[i] = acc;
    }
    for (int i = 0; i < NX; i++) {
        if (!isfinite((double)z1[i]))
            return fail(k, fmi2Discard, "state %d is not finite after the step at t=%g; state unchanged", i, t);
    }
    for (int i = 0; i < NX; i++) s->x[i] = z1[i];
    for (int j = 0; j < NU; j++) {         /* the input polynomials at t + h */
        s->u[j][0] = s->u[j][0] + h * (s->u[j][1] + 0.5L * h * s->u[j][2]);
        s->u[j][1] = s->u[j][1] + h * s->u[j][2];
    }
    s->t = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fail(c, fmi2Error, "fmi2CancelStep: the FMU steps synchronously"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)c;
    *value = fmi2OK;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    comp_t *k = c;
    if (s != fmi2LastSuccessfulTime) return fail(k, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = k->s.t;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return fail(c, fmi2Discard, "fmi2GetIntegerStatus: no integer status");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s;
    (void)c;
    *value = fmi2False;            /* fmi2Terminated: never */
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return fail(c, fmi2Discard, "fmi2GetStringStatus: no string status");
}
