/*
 * The one C geometry kernel of the project, shared by the C plant (LegSeaPlantNative) and the
 * C MRAC controller's nominal model (MracBacksteppingControllerNative): the mirror of
 * legsea_core.geometry.kernel and of PlantParams.derived() (same operations, same order;
 * tests/test_swappable.py and tests/test_native_system.py check them against the Python core).
 */
#ifndef LEGSEA_SEA_KERNEL_H
#define LEGSEA_SEA_KERNEL_H
#include <math.h>
#include <stdio.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct {
    double m, D, k, d3, d4, d5, d6, d7, alpha, sigma, m_C, zeta, g, J, omega2;
} consts_t;

/* PlantParams' 15 fields in declaration order: m D k d1 d2 d3 d4 d5 zeta g m_C d6 d7 alpha sigma */
enum { PP_m, PP_D, PP_k, PP_d1, PP_d2, PP_d3, PP_d4, PP_d5, PP_zeta, PP_g, PP_m_C, PP_d6, PP_d7,
       PP_alpha, PP_sigma, PP_N };

/* resolve the constants (NaN means derived, as in the Python FMU); NULL or an error message.
 * ``prefix`` is put before each parameter name in messages ("" for the plant, "nominal." for
 * the controller's nominal model). */
static const char *plant_constants(const double *p, const char *prefix, consts_t *c, char *err, size_t n) {
    static const int positive[] = {PP_m, PP_k, PP_d1, PP_d2, PP_d3, PP_d4, PP_d5};
    static const char *pnames[] = {"m", "k", "d1", "d2", "d3", "d4", "d5"};
    for (int i = 0; i < 7; i++) {
        double x = p[positive[i]];
        if (!isfinite(x)) { snprintf(err, n, "`%s%s` must be finite, got %.17g", prefix, pnames[i], x); return err; }
        if (!(x > 0)) { snprintf(err, n, "`%s%s` must be positive, got %.17g", prefix, pnames[i], x); return err; }
    }
    static const int nonneg[] = {PP_D, PP_g, PP_zeta};
    static const char *nnames[] = {"D", "g", "zeta"};
    for (int i = 0; i < 3; i++) {
        double x = p[nonneg[i]];
        if (!isfinite(x)) { snprintf(err, n, "`%s%s` must be finite, got %.17g", prefix, nnames[i], x); return err; }
        if (x < 0) { snprintf(err, n, "`%s%s` must be non-negative, got %.17g", prefix, nnames[i], x); return err; }
    }
    c->m = p[PP_m]; c->D = p[PP_D]; c->k = p[PP_k]; c->d3 = p[PP_d3]; c->d4 = p[PP_d4]; c->d5 = p[PP_d5];
    c->zeta = p[PP_zeta]; c->g = p[PP_g];
    c->d6 = !isnan(p[PP_d6]) ? p[PP_d6] : hypot(p[PP_d1], p[PP_d2] + p[PP_d3]);
    c->d7 = !isnan(p[PP_d7]) ? p[PP_d7] : hypot(p[PP_d4], p[PP_d5]);
    c->alpha = !isnan(p[PP_alpha]) ? p[PP_alpha] : atan2(p[PP_d1], p[PP_d2] + p[PP_d3]);
    c->sigma = !isnan(p[PP_sigma]) ? p[PP_sigma] : atan2(p[PP_d5], p[PP_d4]);
    c->m_C = !isnan(p[PP_m_C]) ? p[PP_m_C] : c->m;
    static const char *dnames[] = {"m_C", "d6", "d7"};
    const double dvals[] = {c->m_C, c->d6, c->d7};
    for (int i = 0; i < 3; i++)
        if (!(dvals[i] > 0) || !isfinite(dvals[i])) {
            snprintf(err, n, "`%s%s` must be positive, got %.17g", prefix, dnames[i], dvals[i]);
            return err;
        }
    if (!isfinite(c->alpha) || !isfinite(c->sigma)) {
        snprintf(err, n, "`%salpha` and `%ssigma` must be finite", prefix, prefix);
        return err;
    }
    c->J = c->m * c->d3 * c->d3;
    c->omega2 = c->k / c->m_C;
    return NULL;
}

/* The geometry kernel, the one C mirror of legsea_core.geometry.kernel (same operations, same order):
 * order 0 fills k[0..1] = L (Eq. 10), sin delta; order 2 fills k[0..7] =
 * L, L', L'', sin delta, cos delta, G, G', G'' (Eq. 24 and its phi-derivatives).
 * Written once as LEGSEA_SEA_KERNEL(name, number type, sin, cos, sqrt): sea_kernel is the double
 * one; a file that needs the complex-step twin (exact directional derivatives, the C controller)
 * defines it with double complex, csin, ccos, csqrt. */
#define LEGSEA_SEA_KERNEL(NAME, NUM, SIN, COS, SQRT) \
static void NAME(const consts_t *c, NUM phi, int order, NUM *k) { \
    NUM b = c->alpha + phi, sb = SIN(b), cb = COS(b); \
    NUM L = SQRT(c->d4 * c->d4 + c->d5 * c->d5 + c->d6 * c->d6 + 2.0 * c->d6 * (c->d4 * sb - c->d5 * cb)); \
    NUM d = phi + c->alpha + 0.5 * M_PI - c->sigma, sd = SIN(d); \
    k[0] = L; k[1] = sd; \
    if (order == 0) return; \
    NUM qd = COS(d); \
    NUM L1 = c->d6 * (c->d4 * cb + c->d5 * sb) / L; \
    NUM L2 = (c->d6 * (c->d5 * cb - c->d4 * sb) - L1 * L1) / L; \
    double kappa = -1.0 / (c->k * c->d6 * c->d7); \
    NUM nn = L1 * sd - L * qd; \
    k[0] = L; k[1] = L1; k[2] = L2; k[3] = sd; k[4] = qd; \
    k[5] = kappa * L / sd; \
    k[6] = kappa * nn / (sd * sd); \
    k[7] = kappa * ((L2 + L) * sd * sd - 2.0 * qd * nn) / (sd * sd * sd); \
}
LEGSEA_SEA_KERNEL(sea_kernel, double, sin, cos, sqrt)
#endif
