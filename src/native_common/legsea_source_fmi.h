/*
 * The model part of a source FMU, written once for GaitReferenceNative and SignalSourceNative:
 * outputs that are a pure function of the parameters and the time of the sample, no inputs, no
 * other state. The time is the only state, a step only advances it, there is no latch and no
 * sample interval; every Real parameter must be finite (the checks of legsea_fmi's slaves, same
 * message). Then the FMI 2.0 layer (legsea_native_fmi.h), and a test hook that evaluates the
 * source at any t from the FMU's Real variables (0 ok, 1 bad parameters).
 *
 * The including file defines, before including this header:
 *   STRLEN, M_PI where it is missing, and the generated <model>_vars.h;
 *   source_t, the resolved parameters;
 *   source_configure(v, str, p, err, n): the checks beyond finiteness and p from v / str,
 *     NULL or the message written into err;
 *   source_outputs(p, t, y): the outputs at t;
 *   SOURCE_EVAL, the test hook's name (legsea_gait_eval, legsea_signal_eval).
 */
#ifndef LEGSEA_SOURCE_FMI_H
#define LEGSEA_SOURCE_FMI_H
#include <math.h>
#include <stdio.h>

typedef struct {
    source_t p;
    double t;                 /* the state: the time of the sample */
} model_t;

static const char *model_configure(const double *v, char str[][STRLEN], model_t *m, char *err, size_t n) {
    static const char *names[] = VAR_NAMES;
    for (int i = 0; i <= LAST_PARAMETER_VR; i++)
        if (!IS_STRING[i] && !isfinite(v[i])) { snprintf(err, n, "`%s` must be finite, got %.17g", names[i], v[i]); return err; }
    return source_configure(v, str, &m->p, err, n);
}

static void model_initial_state(model_t *m, const double *v, double t0) { (void)v; m->t = t0; }

static void model_outputs(const model_t *m, const double *v, double h, double *y) {
    (void)v; (void)h;
    source_outputs(&m->p, m->t, y);
}

static const char *model_step(model_t *m, const double *v, double t, double h, char *err, size_t n) {
    (void)v; (void)err; (void)n;
    m->t = t + h;
    return NULL;
}

static void model_latch(model_t *m, const double *v) { (void)m; (void)v; }
static double model_sample_interval(const model_t *m) { (void)m; return 0.0; }

#include "legsea_native_fmi.h"

int SOURCE_EVAL(const double *vars, double t, double *y) {
    model_t m;
    char err[256];
    static char str[N_VARS][STRLEN];
    if (model_configure(vars, str, &m, err, sizeof err)) return 1;
    source_outputs(&m.p, t, y);
    return 0;
}
#endif
