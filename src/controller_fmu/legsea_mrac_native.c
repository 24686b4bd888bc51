/*
 * MracBacksteppingControllerNative: the MRAC back-stepping controller (Section 3, Eqs. (33)-(58))
 * as a Python-free FMI 2.0 co-simulation FMU.
 *
 * The same variables (names, units, value references, start values, String parameters), the same
 * sampled-data behaviour (evaluation, latch, forward Euler step) and the same options as the
 * pythonfmu FMU MracBacksteppingController: the paper's laws of Eq. (45), the robust modifications
 * (dead zone, sigma-/e-modification, box projection: legsea_core/adaptation.py), the tracking-mode
 * prefilter (legsea_core/prefilter.py), f2 of Eq. (30) or (55), phi'' by model/difference/filtered.
 * Every function mirrors legsea_core/controller.py line by line (same operations, same order) and
 * takes its geometry from the one C kernel, src/native_common/legsea_sea_kernel.h. Equations are
 * documented once, in docs/model.md. Value references and start values come from
 * legsea_mrac_native_vars.h, generated from the controller's declaration by `cosim build`.
 *
 * Besides the FMI functions it exports legsea_mrac_evaluate() and legsea_mrac_step() for the tests
 * that compare it with the Python core.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "legsea_mrac_native_vars.h"
#include "legsea_sea_kernel.h"

#define STRLEN 64

/* state indices, as legsea_core.controller */
enum { XM1, XM2, KX1, KX2, KR, TH1, TH2, MEM_X2, MEM_VALID, FILT_X2DOT, FILT_PENDING, DT, MEM_R3, N_STATE };
/* input indices */
enum { U_R, U_RD, U_RDD, U_X1, U_X2, U_Z1, U_Z2, U_R3, N_IN };

typedef struct {
    consts_t c;                                  /* the nominal plant */
    double gx11, gx12, gx21, gx22, gr, gt11, gt12, gt21, gt22, k1, k2;
    double a11, a12, a21, a22, b1, b2, PB0, PB1, Lam, dtau, hmin, ascale;
    int eq30, mode;                              /* mode: 0 model, 1 difference, 2 filtered */
    int robust, leaks, project, smooth, track;
    double sigma, nu, g0, lo[5], hi[5], theta0[5], sigma_s, M0, eps;
    double ta0, ta1, tb;                         /* tracking: a0, a1, b */
    double s[N_STATE];
} model_t;

typedef char mrac_input_order_check[(VR_r_dot == VR_r + 1 && VR_r_dddot == VR_r + 7) ? 1 : -1];
typedef char mrac_nominal_order_check[((int)VR_nominal_sigma - (int)VR_nominal_m == (int)PP_sigma) ? 1 : -1];

static const char *spd(const char *name, double m00, double m01, double m10, double m11, char *err, size_t n) {
    if (fabs(m01 - m10) > 1e-12 * fmax(1.0, fabs(m01))) {
        snprintf(err, n, "`%s` must be symmetric, got ((%.17g, %.17g), (%.17g, %.17g))", name, m00, m01, m10, m11);
        return err;
    }
    if (!(m00 > 0.0 && m00 * m11 - m01 * m10 > 0.0)) {
        snprintf(err, n, "`%s` must be positive definite, got ((%.17g, %.17g), (%.17g, %.17g))", name, m00, m01, m10, m11);
        return err;
    }
    return NULL;
}

/* legsea_core.lyapunov.solve_lyapunov: Am^T P + P Am = -Q, 2x2, Gaussian elimination with partial pivoting */
static int solve_lyapunov(double a, double b, double c, double d, const double Q[2][2], double *p) {
    double M[3][3] = {{2 * a, 2 * c, 0.0}, {b, a + d, c}, {0.0, 2 * b, 2 * d}};
    double y[3] = {-Q[0][0], -0.5 * (Q[0][1] + Q[1][0]), -Q[1][1]};
    for (int col = 0; col < 3; col++) {
        int piv = col;
        for (int r = col + 1; r < 3; r++) if (fabs(M[r][col]) > fabs(M[piv][col])) piv = r;
        if (fabs(M[piv][col]) < 1e-14) return 1;
        for (int k = 0; k < 3; k++) { double tmp = M[col][k]; M[col][k] = M[piv][k]; M[piv][k] = tmp; }
        double ty = y[col]; y[col] = y[piv]; y[piv] = ty;
        for (int r = col + 1; r < 3; r++) {
            double f = M[r][col] / M[col][col];
            for (int k = col; k < 3; k++) M[r][k] -= f * M[col][k];
            y[r] -= f * y[col];
        }
    }
    for (int r = 2; r >= 0; r--) {
        double acc = 0.0;
        for (int k = r + 1; k < 3; k++) acc += M[r][k] * p[k];
        p[r] = (y[r] - acc) / M[r][r];
    }
    return 0;
}

static const char *model_configure(const double *v, char str[][STRLEN], model_t *m, char *err, size_t n) {
    /* every Real parameter finite, except the derived ones (NaN) */
    static const char *names[] = VAR_NAMES;
    for (int i = 0; i <= LAST_PARAMETER_VR; i++) {
        if (IS_STRING[i] || isnan(START_VALUES[i])) continue;
        if (!isfinite(v[i])) { snprintf(err, n, "`%s` must be finite, got %.17g", names[i], v[i]); return err; }
    }
    if (spd("gamma_x", v[VR_gamma_x11], v[VR_gamma_x12], v[VR_gamma_x21], v[VR_gamma_x22], err, n)) return err;
    if (spd("gamma_theta", v[VR_gamma_theta11], v[VR_gamma_theta12], v[VR_gamma_theta21], v[VR_gamma_theta22], err, n)) return err;
    if (spd("Q", v[VR_Q11], v[VR_Q12], v[VR_Q21], v[VR_Q22], err, n)) return err;
    static const int pos[] = {VR_gamma_r, VR_k1, VR_k2, VR_derivative_tau};
    for (int i = 0; i < 4; i++)
        if (!(v[pos[i]] > 0)) { snprintf(err, n, "`%s` must be positive, got %.17g", names[pos[i]], v[pos[i]]); return err; }
    if (plant_constants(v + VR_nominal_m, "nominal.", &m->c, err, n)) return err;
    m->c.J = m->c.m * (m->c.d3 * m->c.d3);          /* PlantParams.derived: m * d3 ** 2 */
    {
        const consts_t *c = &m->c;
        double L0sq = c->d4 * c->d4 + c->d5 * c->d5 + c->d6 * c->d6 + 2.0 * c->d6 * (c->d4 * sin(c->alpha) - c->d5 * cos(c->alpha));
        double L0 = L0sq > 0.0 ? sqrt(L0sq) : 0.0;
        if (!(L0 > 0.0) || fabs(sin(c->alpha + 0.5 * M_PI - c->sigma)) < 1e-9) {
            snprintf(err, n, "nominal geometry (d1..d7, alpha, sigma) gives a degenerate SEA at phi=0 (L_SEA=%.17g); check the lengths", L0);
            return err;
        }
    }
    const char *f2 = str[VR_f2_mode], *dm = str[VR_derivative_mode], *pj = str[VR_projection], *tr = str[VR_tracking];
    if (strcmp(f2, "eq30") && strcmp(f2, "eq55")) { snprintf(err, n, "`f2_mode` must be one of ('eq30', 'eq55'), got '%s'", f2); return err; }
    m->eq30 = !strcmp(f2, "eq30");
    if (!strcmp(dm, "model")) m->mode = 0;
    else if (!strcmp(dm, "difference")) m->mode = 1;
    else if (!strcmp(dm, "filtered")) m->mode = 2;
    else { snprintf(err, n, "`derivative_mode` must be one of ('model', 'difference', 'filtered'), got '%s'", dm); return err; }
    m->a11 = v[VR_Am11]; m->a12 = v[VR_Am12]; m->a21 = v[VR_Am21]; m->a22 = v[VR_Am22];
    m->b1 = v[VR_Bm_1]; m->b2 = v[VR_Bm_2];
    if (!(m->a11 + m->a22 < 0.0 && m->a11 * m->a22 - m->a12 * m->a21 > 0.0)) {
        snprintf(err, n, "`Am` must be Hurwitz (trace < 0, det > 0), got ((%.17g, %.17g), (%.17g, %.17g))", m->a11, m->a12, m->a21, m->a22);
        return err;
    }
    int nn = isnan(v[VR_P11]) + isnan(v[VR_P12]) + isnan(v[VR_P22]);
    if (nn == 3) {
        const double Q[2][2] = {{v[VR_Q11], v[VR_Q12]}, {v[VR_Q21], v[VR_Q22]}};
        double p[3];
        if (solve_lyapunov(m->a11, m->a12, m->a21, m->a22, Q, p)) { snprintf(err, n, "Lyapunov equation is singular for this Am"); return err; }
        m->PB0 = p[1]; m->PB1 = p[2];
    } else if (nn) {
        snprintf(err, n, "`P`: set all of its elements, or none (NaN = derived); got (%.17g, %.17g, %.17g)", v[VR_P11], v[VR_P12], v[VR_P22]);
        return err;
    } else {
        if (!isfinite(v[VR_P11]) || !isfinite(v[VR_P12]) || !isfinite(v[VR_P22])) { snprintf(err, n, "`P` must be finite"); return err; }
        if (spd("P", v[VR_P11], v[VR_P12], v[VR_P12], v[VR_P22], err, n)) return err;
        m->PB0 = v[VR_P12]; m->PB1 = v[VR_P22];
    }
    m->Lam = 1.0 / m->c.J;
    m->gx11 = v[VR_gamma_x11]; m->gx12 = v[VR_gamma_x12]; m->gx21 = v[VR_gamma_x21]; m->gx22 = v[VR_gamma_x22];
    m->gt11 = v[VR_gamma_theta11]; m->gt12 = v[VR_gamma_theta12]; m->gt21 = v[VR_gamma_theta21]; m->gt22 = v[VR_gamma_theta22];
    m->gr = v[VR_gamma_r]; m->k1 = v[VR_k1]; m->k2 = v[VR_k2]; m->dtau = v[VR_derivative_tau];
    m->hmin = v[VR_derivative_min_step];
    m->ascale = v[VR_adaptation_scale];
    /* robust adaptation (legsea_core.adaptation.from_params) */
    static const int mods[] = {VR_sigma_mod, VR_e_mod, VR_dead_zone, VR_derivative_min_step, VR_adaptation_scale,
                               VR_sigma_switch};
    for (int i = 0; i < 6; i++)
        if (v[mods[i]] < 0) { snprintf(err, n, "`%s` must be non-negative, got %.17g", names[mods[i]], v[mods[i]]); return err; }
    if (strcmp(pj, "off") && strcmp(pj, "box") && strcmp(pj, "smooth")) { snprintf(err, n, "`projection` must be one of ('off', 'box', 'smooth'), got '%s'", pj); return err; }
    static const int pos2[] = {VR_sigma_switch_M0, VR_proj_epsilon};
    for (int i = 0; i < 2; i++)
        if (!(v[pos2[i]] > 0)) { snprintf(err, n, "`%s` must be positive, got %.17g", names[pos2[i]], v[pos2[i]]); return err; }
    static const int priors[] = {VR_prior_Kx1, VR_prior_Kx2, VR_prior_Kr, VR_prior_Theta1, VR_prior_Theta2};
    static const int los[] = {VR_proj_Kx1_min, VR_proj_Kx2_min, VR_proj_Kr_min, VR_proj_Theta1_min, VR_proj_Theta2_min};
    static const int his[] = {VR_proj_Kx1_max, VR_proj_Kx2_max, VR_proj_Kr_max, VR_proj_Theta1_max, VR_proj_Theta2_max};
    static const char *gains[] = {"Kx1", "Kx2", "Kr", "Theta1", "Theta2"};
    const double th0[5] = {v[VR_Kx0_1], v[VR_Kx0_2], v[VR_Kr0], v[VR_Theta0_1], v[VR_Theta0_2]};
    for (int i = 0; i < 5; i++) {
        m->lo[i] = v[los[i]]; m->hi[i] = v[his[i]]; m->theta0[i] = isnan(v[priors[i]]) ? th0[i] : v[priors[i]];
        if (!(m->lo[i] < m->hi[i])) {
            snprintf(err, n, "`proj_%s_min` must be less than `proj_%s_max`, got %.17g >= %.17g", gains[i], gains[i], m->lo[i], m->hi[i]);
            return err;
        }
    }
    m->project = strcmp(pj, "off") != 0;
    m->smooth = !strcmp(pj, "smooth");
    if (m->project) {
        if (m->gx12 != 0.0 || m->gx21 != 0.0 || m->gt12 != 0.0 || m->gt21 != 0.0) {
            snprintf(err, n, "projection='%s' needs a diagonal `gamma_x` and `gamma_theta` (the box is the Gamma-metric projection only then)", pj);
            return err;
        }
        for (int i = 0; i < 5; i++)
            if (!(m->lo[i] <= th0[i] && th0[i] <= m->hi[i])) {
                snprintf(err, n, "projection='%s': the initial %s = %.17g must lie in [proj_%s_min, proj_%s_max]", pj, gains[i], th0[i], gains[i], gains[i]);
                return err;
            }
    }
    m->sigma_s = v[VR_sigma_switch]; m->M0 = v[VR_sigma_switch_M0]; m->eps = v[VR_proj_epsilon];
    m->sigma = v[VR_sigma_mod]; m->nu = v[VR_e_mod]; m->g0 = v[VR_dead_zone];
    m->leaks = m->sigma > 0.0 || m->nu > 0.0 || m->sigma_s > 0.0;
    m->robust = m->leaks || m->g0 > 0.0 || m->project;
    /* tracking mode (legsea_core.prefilter.coefficients) */
    if (strcmp(tr, "off") && strcmp(tr, "prefilter")) { snprintf(err, n, "`tracking` must be one of ('off', 'prefilter'), got '%s'", tr); return err; }
    m->track = !strcmp(tr, "prefilter");
    if (m->track) {
        if (m->a11 != 0.0 || m->a12 != 1.0 || m->b1 != 0.0 || m->b2 == 0.0) {
            snprintf(err, n, "`tracking`='prefilter': tracking mode needs A_m = [[0, 1], [-a0, -a1]] and B_m = [0, b] with b != 0");
            return err;
        }
        m->ta0 = -m->a21; m->ta1 = -m->a22; m->tb = m->b2;
    }
    return NULL;
}

static void model_initial_state(model_t *m, const double *v, double t0) {
    (void)t0;
    memset(m->s, 0, sizeof m->s);
    m->s[XM1] = v[VR_xm0_1]; m->s[XM2] = v[VR_xm0_2]; m->s[KX1] = v[VR_Kx0_1]; m->s[KX2] = v[VR_Kx0_2];
    m->s[KR] = v[VR_Kr0]; m->s[TH1] = v[VR_Theta0_1]; m->s[TH2] = v[VR_Theta0_2];
}

/* the evaluation, once in double (the outputs) and once in double complex (its exact derivatives) */
#define MRAC_NUM double
#define MRAC_NAME(x) x
#define MRAC_RE(x) (x)
#define MRAC_ABS fabs
#define MRAC_SIN sin
#define MRAC_COS cos
#define MRAC_KERNEL sea_kernel
#include "legsea_mrac_eval.h"
#undef MRAC_NUM
#undef MRAC_NAME
#undef MRAC_RE
#undef MRAC_ABS
#undef MRAC_SIN
#undef MRAC_COS
#undef MRAC_KERNEL

LEGSEA_SEA_KERNEL(sea_kernel_cs, double complex, csin, ccos, csqrt)
static double complex cs_abs(double complex x) { return creal(x) < 0.0 ? -x : x; }
#define MRAC_NUM double complex
#define MRAC_NAME(x) x##_cs
#define MRAC_RE(x) creal(x)
#define MRAC_ABS cs_abs
#define MRAC_SIN csin
#define MRAC_COS ccos
#define MRAC_KERNEL sea_kernel_cs
#include "legsea_mrac_eval.h"

/* legsea_core.controller.step_with */
static void mrac_step(const model_t *m, double *s, const double *u, double h) {
    double y[12], ds[7], x2dot;
    mrac_evaluate(m, s, u, h, y, ds, &x2dot);
    for (int i = 0; i < 7; i++) s[i] = s[i] + h * ds[i];
    if (m->robust && m->project)
        for (int i = 0; i < 5; i++) {
            double t = s[KX1 + i] > m->lo[i] ? s[KX1 + i] : m->lo[i];
            s[KX1 + i] = t < m->hi[i] ? t : m->hi[i];
        }
    s[FILT_PENDING] = x2dot;
    s[DT] = h;
}

static void model_outputs(const model_t *m, const double *v, double h, double *y) {
    double ds[7], x2dot;
    mrac_evaluate(m, m->s, v + VR_r, h, y, ds, &x2dot);
}

static const char *model_step(model_t *m, const double *v, double t, double h, char *err, size_t n) {
    (void)t; (void)err; (void)n;
    mrac_step(m, m->s, v + VR_r, h);
    return NULL;
}

/* legsea_core.controller.latch: the inputs before the new sample's */
static void model_latch(model_t *m, const double *v) {
    m->s[MEM_X2] = v[VR_x2];
    m->s[MEM_R3] = v[VR_r_dddot];
    m->s[FILT_X2DOT] = m->s[FILT_PENDING];
    m->s[MEM_VALID] = 1.0;
}

static double model_sample_interval(const model_t *m) { return m->s[DT]; }

/* the outputs' derivatives along the inputs' direction seed[VR] (zero where not an input), exact by
 * complex step through mrac_evaluate_cs: the same state, inputs and sample interval as the outputs */
#define MODEL_DIRECTIONAL 1
static void model_directional(const model_t *m, const double *v, const double *seed, double *dy) {
    const double eps = 1e-100;
    double complex u[N_IN], y[12], ds[7], x2dot;
    for (int i = 0; i < N_IN; i++) u[i] = v[VR_r + i] + I * (eps * seed[VR_r + i]);
    mrac_evaluate_cs(m, m->s, u, m->s[DT], y, ds, &x2dot);
    for (int i = 0; i < N_OUTPUTS; i++) dy[i] = cimag(y[i]) / eps;
}

#include "legsea_native_fmi.h"

/* ------------------------------------------------------------------ test hooks */

/* configure from the FMU's Real variables ``vars`` (N_VARS, by value reference) and its String
 * parameters ``modes`` = f2_mode, derivative_mode, projection, tracking; then evaluate (out[0..11]
 * the outputs, out[12..18] the state derivatives, out[19] the phi'' estimate) or step the 13-element
 * state ``s`` in place. 0 ok, 1 bad parameters (message in err). */
static int test_model(const double *vars, const char **modes, model_t *m, char *err, size_t n) {
    static char str[N_VARS][STRLEN];
    const int svr[4] = {VR_f2_mode, VR_derivative_mode, VR_projection, VR_tracking};
    for (int i = 0; i < 4; i++) snprintf(str[svr[i]], STRLEN, "%s", modes[i]);
    return model_configure(vars, str, m, err, n) != NULL;
}

int legsea_mrac_evaluate(const double *vars, const char **modes, const double *s, const double *u, double h,
                         double *out, char *err, size_t n) {
    model_t m;
    if (test_model(vars, modes, &m, err, n)) return 1;
    mrac_evaluate(&m, s, u, h, out, out + 12, out + 19);
    return 0;
}

int legsea_mrac_step(const double *vars, const char **modes, double *s, const double *u, double h, char *err, size_t n) {
    model_t m;
    if (test_model(vars, modes, &m, err, n)) return 1;
    mrac_step(&m, s, u, h);
    return 0;
}
