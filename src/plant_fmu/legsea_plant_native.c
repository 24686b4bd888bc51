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
 *   U_v* = 5.68 (zeta L_SEA' phi' - U_eq), clipped to +-U_v_max (0 = none)  Eqs. (19)-(22)
 *     (legsea_core/supply.py: with a limit the SEA sees zeta x_C' -+ U_v_max/5.68)
 * with every geometric term from one function, sea_kernel (the mirror of legsea_core.geometry.kernel,
 * in src/native_common/legsea_sea_kernel.h, shared with the C controller),
 * integrated by classical RK4 with inputs held, in the fewest equal substeps not larger
 * than max_internal_step. Value references and start values come from
 * legsea_plant_native_vars.h, generated from the Python FMU by `cosim build`.
 *
 * The FMI 2.0 layer is the one of the other C FMUs (src/native_common/legsea_native_fmi.h,
 * the C counterpart of legsea_fmi.ComponentSlave): this file defines the model functions it
 * calls (model_configure, model_initial_state, model_outputs, model_step, model_latch,
 * model_sample_interval). Besides the FMI functions it exports legsea_plant_rhs(),
 * legsea_plant_outputs() and legsea_plant_kernel() for the tests that compare it with the
 * Python core.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "legsea_plant_native_vars.h"

#include "legsea_sea_kernel.h"

#define STRLEN 8        /* the plant has no String variable: the FMI layer's string table stays empty */

/* the plant's parameters 0..14 are PlantParams' fields in the order plant_constants() reads them */
typedef char plant_parameter_order_check[(VR_m == 0 && (int)VR_sigma == (int)PP_sigma) ? 1 : -1];
/* the outputs, in the order outputs() writes them */
typedef char plant_output_order_check[(N_OUTPUTS == 8 && (int)VR_phi == N_VARS - 8 && VR_phi_dot == VR_phi + 1 &&
                                       VR_tau_sea == VR_phi + 2 && VR_tau_sea_dot == VR_phi + 3 && VR_delta == VR_phi + 4 &&
                                       VR_L_sea == VR_phi + 5 && VR_F_sea == VR_phi + 6 && VR_U_v == VR_phi + 7) ? 1 : -1];

typedef struct {
    double vmax, scale;   /* the motor supply limit (U_v_max, 0 = none) and U_v_scale */
} supply_t;

typedef struct {
    consts_t c;           /* the resolved constants */
    supply_t s;           /* the motor supply limit */
    double x[4];          /* phi, phi_dot, delta, delta_dot */
    double u_held;        /* the U_eq held over the last step (the output U_v reads it; 0 before the first) */
} model_t;

/* resolve the constants (legsea_sea_kernel.h), check the RK4 substep and the supply limit
 * (legsea_core.supply.MotorSupply); NULL or an error message */
static const char *configure(const double *v, consts_t *c, supply_t *s, char *err, size_t n) {
    if (plant_constants(v + VR_m, "", c, err, n)) return err;
    if (!(v[VR_max_internal_step] > 0)) {
        snprintf(err, n, "`max_internal_step` must be positive, got %.17g", v[VR_max_internal_step]);
        return err;
    }
    if (!isfinite(v[VR_U_v_max]) || v[VR_U_v_max] < 0) {
        snprintf(err, n, "`U_v_max` must be %s, got %.17g", isfinite(v[VR_U_v_max]) ? "non-negative" : "finite",
                 v[VR_U_v_max]);
        return err;
    }
    if (!isfinite(v[VR_U_v_scale]) || !(v[VR_U_v_scale] > 0)) {
        snprintf(err, n, "`U_v_scale` must be %s, got %.17g", isfinite(v[VR_U_v_scale]) ? "positive" : "finite",
                 v[VR_U_v_scale]);
        return err;
    }
    s->vmax = v[VR_U_v_max]; s->scale = v[VR_U_v_scale];
    return NULL;
}

/* x_C' = L_SEA'(phi) phi' and the motor voltage U_v* = scale (zeta x_C' - U_eq), Eqs. (19)-(22):
 * legsea_core.supply.xc_rate and motor_voltage */
static double motor_voltage(const consts_t *c, double phi, double w, double u_eq, double scale, double *zx) {
    double k[8];
    sea_kernel(c, phi, 2, k);
    *zx = c->zeta * (k[1] * w);
    return scale * (*zx - u_eq);
}

/* the U_eq the SEA sees under the voltage limit: legsea_core.supply.supplied_input */
static double supplied_input(const consts_t *c, const supply_t *s, double phi, double w, double u_eq) {
    if (!(s->vmax > 0)) return u_eq;
    double zx, v = motor_voltage(c, phi, w, u_eq, s->scale, &zx);
    if (v > s->vmax) return zx - s->vmax / s->scale;
    if (v < -s->vmax) return zx + s->vmax / s->scale;
    return u_eq;
}

/* the voltage the motor gets (the output U_v): legsea_core.supply.applied_voltage */
static double applied_voltage(const consts_t *c, const supply_t *s, double phi, double w, double u_eq) {
    double zx, v = motor_voltage(c, phi, w, u_eq, s->scale, &zx);
    if (!(s->vmax > 0)) return v;
    return v > s->vmax ? s->vmax : (v < -s->vmax ? -s->vmax : v);
}

/* Eqs. (28), (22), (9), (23): same operations, same order as legsea_core.plant.rhs */
static void rhs(const consts_t *c, const supply_t *s, const double *x, const double *u, double *d) {
    double phi = x[0], w = x[1], dl = x[2], dld = x[3], k[2];
    double u_eq = supplied_input(c, s, phi, w, u[0]);
    sea_kernel(c, phi, 0, k);
    double L = k[0];
    double arm = c->d6 * c->d7 * k[1] / L;
    double tau = -c->k * dl * arm;
    double sphi = sin(phi);
    double phi_dd = (-c->D * w - c->m * c->g * c->d3 * sphi + u[1] + tau) / c->J;
    double fr_over_mc = (c->m / c->m_C) * c->g * c->d3 * sphi / arm;
    double dl_dd = u_eq - fr_over_mc - c->zeta * dld - c->omega2 * dl;
    d[0] = w; d[1] = phi_dd; d[2] = dld; d[3] = dl_dd;
}

static void rk4(const consts_t *c, const supply_t *s, double *x, const double *u, double h) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    double h2 = 0.5 * h;
    rhs(c, s, x, u, k1);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h2 * k1[i];
    rhs(c, s, y, u, k2);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h2 * k2[i];
    rhs(c, s, y, u, k3);
    for (int i = 0; i < 4; i++) y[i] = x[i] + h * k3[i];
    rhs(c, s, y, u, k4);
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

/* ------------------------------------------------------------------ the model, for legsea_native_fmi.h */

static const char *model_configure(const double *v, char str[][STRLEN], model_t *m, char *err, size_t n) {
    (void)str;
    return configure(v, &m->c, &m->s, err, n);
}

static void model_initial_state(model_t *m, const double *v, double t0) {
    (void)t0;
    initial_state(&m->c, v, m->x);
    m->u_held = 0.0;
}

static void model_outputs(const model_t *m, const double *v, double h, double *y) {
    (void)v; (void)h;
    outputs(&m->c, m->x, y);
    y[7] = applied_voltage(&m->c, &m->s, m->x[0], m->x[1], m->u_held);
}

/* RK4 with the inputs held, in the fewest equal substeps not larger than max_internal_step
 * (legsea_core.plant.substeps: the count rounded up); the state is kept only when the link
 * stays in the SEA's working range */
static const char *model_step(model_t *m, const double *v, double t, double h, char *err, size_t n) {
    int k = (int)ceil(h / v[VR_max_internal_step] - 1e-9);
    if (k < 1) k = 1;
    double sub = h / k, u[2] = {v[VR_U_eq], v[VR_tau_D]}, x[4];
    memcpy(x, m->x, sizeof x);
    for (int i = 0; i < k; i++) rk4(&m->c, &m->s, x, u, sub);
    double lever = sin(x[0] + m->c.alpha + 0.5 * M_PI - m->c.sigma);
    if (isfinite(lever) && lever <= 1e-3) {
        double lo = m->c.sigma - m->c.alpha - 0.5 * M_PI;
        snprintf(err, n, "after the step to t=%.12g the link angle phi=%.6g rad left the SEA's "
                 "working range (%.4f, %.4f) rad, where its lever arm d6 d7 sin(delta)/L is positive",
                 t + h, x[0], lo, lo + M_PI);
        return err;
    }
    memcpy(m->x, x, sizeof x);
    m->u_held = u[0];
    return NULL;
}

static void model_latch(model_t *m, const double *v) { (void)m; (void)v; }   /* no previous inputs kept */

static double model_sample_interval(const model_t *m) { (void)m; return 0.0; }   /* outputs need none */

/* the outputs are functions of the state alone (Eqs. (7), (10), (24), (25)): their derivatives with
 * respect to the inputs U_eq and tau_D are exactly zero, before and after initialization */
#define MODEL_DIRECTIONAL 1
static void model_directional(const model_t *m, const double *v, const double *seed, double *dy) {
    (void)m; (void)v; (void)seed;
    for (int i = 0; i < N_OUTPUTS; i++) dy[i] = 0.0;
}

#include "legsea_native_fmi.h"

/* ------------------------------------------------------------------ test hooks */

int legsea_plant_rhs(const double *vars, const double *x, const double *u, double *dx) {
    consts_t c;
    supply_t s;
    char err[256];
    if (configure(vars, &c, &s, err, sizeof err)) return 1;
    rhs(&c, &s, x, u, dx);
    return 0;
}

/* the output U_v at state x and input u_eq (legsea_core.supply.applied_voltage) */
int legsea_plant_voltage(const double *vars, const double *x, double u_eq, double *v) {
    consts_t c;
    supply_t s;
    char err[256];
    if (configure(vars, &c, &s, err, sizeof err)) return 1;
    *v = applied_voltage(&c, &s, x[0], x[1], u_eq);
    return 0;
}

int legsea_plant_kernel(const double *vars, double phi, double *k) {
    consts_t c;
    supply_t s;
    char err[256];
    if (configure(vars, &c, &s, err, sizeof err)) return 1;
    sea_kernel(&c, phi, 2, k);
    return 0;
}

int legsea_plant_outputs(const double *vars, const double *x, double *y) {
    consts_t c;
    supply_t s;
    char err[256];
    if (configure(vars, &c, &s, err, sizeof err)) return 1;
    outputs(&c, x, y);
    return 0;
}

