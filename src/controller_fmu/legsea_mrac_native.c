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

static void gamma_times(const model_t *m, const double *x, double *out) {
    out[0] = m->gx11 * x[0] + m->gx12 * x[1]; out[1] = m->gx21 * x[0] + m->gx22 * x[1]; out[2] = m->gr * x[2];
    out[3] = m->gt11 * x[3] + m->gt12 * x[4]; out[4] = m->gt21 * x[3] + m->gt22 * x[4];
}

/* legsea_core.adaptation._projected_rate: theta'_i after the smooth or box projection of the law y */
static double projected_rate(const model_t *m, const double *theta, int i, double y) {
    if (m->smooth) {
        double c = 0.5 * (m->lo[i] + m->hi[i]), hw = 0.5 * (m->hi[i] - m->lo[i]);
        double f = ((1.0 + m->eps) * (theta[i] - c) * (theta[i] - c) - hw * hw) / (m->eps * hw * hw);
        double fp = 2.0 * (1.0 + m->eps) * (theta[i] - c) / (m->eps * hw * hw);
        return (f > 0.0 && y * fp > 0.0) ? y * (1.0 - f) : y;
    }
    if ((theta[i] >= m->hi[i] && y > 0.0) || (theta[i] <= m->lo[i] && y < 0.0)) return 0.0;
    return y;
}

/* legsea_core.controller.evaluate: y = the 12 outputs, ds = derivatives of xm1..Theta2, *x2dot_out */
static void mrac_evaluate(const model_t *m, const double *s, const double *u, double h, double *y, double *ds, double *x2dot_out) {
    const consts_t *c = &m->c;
    double r = u[U_R], rd = u[U_RD], rdd = u[U_RDD], x1 = u[U_X1], x2 = u[U_X2], z1 = u[U_Z1], z2 = u[U_Z2];
    if (s[DT] > 0.0) h = s[DT];      /* the differences span the last step (issue 19) */
    int hold = h < m->hmin;          /* a remnant step: hold the last estimate */
    if (m->track) {
        double r4 = (s[MEM_VALID] > 0.5 && h > 0.0 && !hold) ? (u[U_R3] - s[MEM_R3]) / h : 0.0;
        double a0 = m->ta0, a1 = m->ta1, b = m->tb, r3 = u[U_R3];
        double rc = (rdd + a1 * rd + a0 * r) / b, rcd = (r3 + a1 * rdd + a0 * rd) / b, rcdd = (r4 + a1 * r3 + a0 * rdd) / b;
        r = rc; rd = rcd; rdd = rcdd;
    }
    double xm1 = s[XM1], xm2 = s[XM2];
    double kx1 = s[KX1], kx2 = s[KX2], kr = s[KR], t1 = s[TH1], t2 = s[TH2];
    double PB0 = m->PB0, PB1 = m->PB1, Lam = m->Lam;
    double sx = sin(x1), cx = cos(x1);
    double mgd = c->m * c->g * c->d3;
    double x2dot = (-c->D * x2 - mgd * sx + z1) / c->J;
    if (m->mode != 0 && s[MEM_VALID] > 0.5 && h > 0.0 && hold) {
        if (s[DT] > 0.0) x2dot = s[FILT_PENDING];
    } else if (m->mode != 0 && s[MEM_VALID] > 0.5 && h > 0.0) {
        double raw = (x2 - s[MEM_X2]) / h;
        if (m->mode == 1) x2dot = raw;
        else { double f = s[FILT_X2DOT]; x2dot = f + h / (m->dtau + h) * (raw - f); }
    }
    double x2ddot = (-c->D * x2dot - mgd * cx * x2 + z2) / c->J;
    double xmd1 = m->a11 * xm1 + m->a12 * xm2 + m->b1 * r;
    double xmd2 = m->a21 * xm1 + m->a22 * xm2 + m->b2 * r;
    double e1 = x1 - xm1, e2 = x2 - xm2;
    double sig = PB0 * e1 + PB1 * e2;
    double sig_d = PB0 * (x2 - xmd1) + PB1 * (x2dot - xmd2);
    double sa = sig, sa_d = sig_d;
    if (m->robust && m->g0 > 0.0) {
        if (sig > m->g0) { sa = sig - m->g0; sa_d = sig_d; }
        else if (sig < -m->g0) { sa = sig + m->g0; sa_d = sig_d; }
        else { sa = 0.0; sa_d = 0.0; }
    }
    double d[5], dd[5];
    d[0] = -(m->gx11 * x1 + m->gx12 * x2) * sa;
    d[1] = -(m->gx21 * x1 + m->gx22 * x2) * sa;
    d[2] = -m->gr * r * sa;
    d[3] = -(m->gt11 * sx + m->gt12) * sa;
    d[4] = -(m->gt21 * sx + m->gt22) * sa;
    double q1 = x2 * sa + x1 * sa_d;
    double q2 = x2dot * sa + x2 * sa_d;
    double q4 = cx * x2 * sa + sx * sa_d;
    dd[0] = -(m->gx11 * q1 + m->gx12 * q2);
    dd[1] = -(m->gx21 * q1 + m->gx22 * q2);
    dd[2] = -m->gr * (rd * sa + r * sa_d);
    dd[3] = -(m->gt11 * q4 + m->gt12 * sa_d);
    dd[4] = -(m->gt21 * q4 + m->gt22 * sa_d);
    if (m->robust) {     /* legsea_core.adaptation.modify */
        const double theta[5] = {kx1, kx2, kr, t1, t2};
        if (m->leaks) {
            double dev[5], tmp[5], leak[5], nn = 0.0;
            for (int i = 0; i < 5; i++) { dev[i] = theta[i] - m->theta0[i]; nn += dev[i] * dev[i]; }
            nn = sqrt(nn);
            double ws = 0.0;     /* legsea_core.adaptation.switching_sigma */
            if (m->sigma_s > 0.0) ws = nn <= m->M0 ? 0.0 : nn <= 2.0 * m->M0 ? m->sigma_s * (nn / m->M0 - 1.0) : m->sigma_s;
            double w = m->sigma + m->nu * fabs(sa) + ws;
            double w_d = m->nu * sa_d * (sa > 0.0 ? 1.0 : sa < 0.0 ? -1.0 : 0.0);
            for (int i = 0; i < 5; i++) tmp[i] = w * dev[i];
            gamma_times(m, tmp, leak);
            for (int i = 0; i < 5; i++) d[i] = d[i] - leak[i];
            double th_d[5];      /* dev' = theta', the rate after the projection (adaptation._projected_rate) */
            for (int i = 0; i < 5; i++) th_d[i] = m->project ? projected_rate(m, theta, i, d[i]) : d[i];
            if (m->sigma_s > 0.0 && m->M0 < nn && nn <= 2.0 * m->M0) {
                double acc = 0.0;
                for (int i = 0; i < 5; i++) acc += dev[i] * th_d[i];
                w_d += m->sigma_s / m->M0 * acc / nn;
            }
            for (int i = 0; i < 5; i++) tmp[i] = w_d * dev[i] + w * th_d[i];
            gamma_times(m, tmp, leak);
            for (int i = 0; i < 5; i++) dd[i] = dd[i] - leak[i];
        }
        if (m->smooth)       /* legsea_core.adaptation.smooth_projection */
            for (int i = 0; i < 5; i++) {
                double c = 0.5 * (m->lo[i] + m->hi[i]), hw = 0.5 * (m->hi[i] - m->lo[i]);
                double f = ((1.0 + m->eps) * (theta[i] - c) * (theta[i] - c) - hw * hw) / (m->eps * hw * hw);
                double fp = 2.0 * (1.0 + m->eps) * (theta[i] - c) / (m->eps * hw * hw);
                if (f > 0.0 && d[i] * fp > 0.0) {
                    double y = d[i];
                    d[i] = y * (1.0 - f);
                    dd[i] = dd[i] * (1.0 - f) - y * fp * d[i];
                }
            }
        else if (m->project)
            for (int i = 0; i < 5; i++)
                if ((theta[i] >= m->hi[i] && d[i] > 0.0) || (theta[i] <= m->lo[i] && d[i] < 0.0)) { d[i] = 0.0; dd[i] = 0.0; }
    }
    if (m->ascale != 1.0)       /* 0: non-adaptive back-stepping (fixed gains) */
        for (int i = 0; i < 5; i++) { d[i] = m->ascale * d[i]; dd[i] = m->ascale * dd[i]; }
    double kx1_d = d[0], kx2_d = d[1], kr_d = d[2], t1_d = d[3], t2_d = d[4];
    double kx1_dd = dd[0], kx2_dd = dd[1], kr_dd = dd[2], t1_dd = dd[3], t2_dd = dd[4];
    double p4d = cx * x2;
    double p4dd = -sx * x2 * x2 + cx * x2dot;
    double v_x = kx1 * x1 + kx2 * x2 + kr * r + t1 * sx + t2;
    double v_x_d = (kx1_d * x1 + kx2_d * x2 + kr_d * r + t1_d * sx + t2_d
                    + kx1 * x2 + kx2 * x2dot + kr * rd + t1 * p4d);
    double v_x_dd = (kx1_dd * x1 + kx2_dd * x2 + kr_dd * r + t1_dd * sx + t2_dd
                     + 2.0 * (kx1_d * x2 + kx2_d * x2dot + kr_d * rd + t1_d * p4d)
                     + kx1 * x2dot + kx2 * x2ddot + kr * rdd + t1 * p4dd);
    double v_1 = v_x_d - 2.0 * sig * Lam - m->k1 * (z1 - v_x);
    double v_1_d = v_x_dd - 2.0 * sig_d * Lam - m->k1 * (z2 - v_x_d);
    double k[8];
    sea_kernel(c, x1, 2, k);
    double L = k[0], sd = k[3], G0 = k[5], G1 = k[6], G2 = k[7];
    double grav = (c->m / c->m_C) * c->g * c->d3 * sx * L / (c->d6 * c->d7 * sd);
    double Gd = G1 * x2;
    double Gdd = G2 * x2 * x2 + G1 * x2dot;
    double f2;
    if (m->eq30)
        f2 = (-z2 * (2.0 * Gd + c->zeta * G0) - z1 * (Gdd + c->omega2 * G0 + c->zeta * Gd) - grav) / G0;
    else
        f2 = (-2.0 * z2 * Gd - z1 * (Gdd + c->omega2 * G0) - grav) / G0;
    double U = G0 * (-f2 + v_1_d - m->k2 * (z2 - v_1) - (z1 - v_x));
    y[0] = U; y[1] = v_x; y[2] = v_1; y[3] = xm1; y[4] = xm2; y[5] = e1; y[6] = e2;
    y[7] = kx1; y[8] = kx2; y[9] = kr; y[10] = t1; y[11] = t2;
    ds[0] = xmd1; ds[1] = xmd2; ds[2] = kx1_d; ds[3] = kx2_d; ds[4] = kr_d; ds[5] = t1_d; ds[6] = t2_d;
    *x2dot_out = x2dot;
}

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
