/*
 * GaitReferenceNative: the gait reference (four-harmonic Fourier fit of normative hip flexion,
 * docs/model.md "Reference trajectory") as a Python-free FMI 2.0 co-simulation FMU.
 *
 * The same variables as the pythonfmu FMU GaitReference (period, scale, offset, c0, a1..a4,
 * b1..b4, table_file; outputs r, r_dot, r_ddot, r_dddot); r, r', r'' and r''' mirror
 * legsea_core.reference.fourier and fourier_jerk (same operations, same order). A reference
 * table (table_file) is not supported in C: a non-empty table_file is refused with an fmi2Error
 * (use the pythonfmu GaitReference for a table). Value references and start values come from
 * legsea_gait_native_vars.h, generated from the declaration by `cosim build`; the rest of a source
 * FMU (time as the state, FMI layer, test hook legsea_gait_eval) from legsea_source_fmi.h.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "legsea_gait_native_vars.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define STRLEN 256

typedef struct { double period, scale, offset, c0, a[4], b[4]; } source_t;

static const char *source_configure(const double *v, char str[][STRLEN], source_t *m, char *err, size_t n) {
    if (!(v[VR_period] > 0)) { snprintf(err, n, "`period` must be positive, got %.17g", v[VR_period]); return err; }
    if (str[VR_table_file][0]) {
        snprintf(err, n, "table_file='%s': GaitReferenceNative has the Fourier fit only; a reference table "
                 "needs the pythonfmu FMU GaitReference", str[VR_table_file]);
        return err;
    }
    m->period = v[VR_period]; m->scale = v[VR_scale]; m->offset = v[VR_offset]; m->c0 = v[VR_c0];
    const int a[4] = {VR_a1, VR_a2, VR_a3, VR_a4}, b[4] = {VR_b1, VR_b2, VR_b3, VR_b4};
    for (int i = 0; i < 4; i++) { m->a[i] = v[a[i]]; m->b[i] = v[b[i]]; }
    return NULL;
}

/* legsea_core.reference.fourier_jerk */
static void source_outputs(const source_t *p, double t, double *y) {
    const double TWO_PI = 2.0 * M_PI, DEG = M_PI / 180.0;
    double w = TWO_PI / p->period;
    double th = p->c0, thd = 0.0, thdd = 0.0, thddd = 0.0;
    double c1 = cos(w * t), s1 = sin(w * t);
    double cs = 1.0, sn = 0.0;
    for (int i = 0; i < 4; i++) {
        double a = p->a[i], b = p->b[i];
        double cs2 = cs * c1 - sn * s1, sn2 = sn * c1 + cs * s1;
        cs = cs2; sn = sn2;
        double wn = (double)(i + 1) * w;
        th += a * cs + b * sn;
        thd += wn * (-a * sn + b * cs);
        thdd += -wn * wn * (a * cs + b * sn);
        thddd += wn * wn * wn * (a * sn - b * cs);
    }
    double k = p->scale * DEG;
    y[0] = p->offset + k * th; y[1] = k * thd; y[2] = k * thdd; y[3] = p->scale * DEG * thddd;
}

#define SOURCE_EVAL legsea_gait_eval     /* (r, r', r'', r''') at t */
#include "legsea_source_fmi.h"
