/*
 * SignalSourceNative: the generic test signal of legsea_core.signal as a Python-free FMI 2.0
 * co-simulation FMU, so that the all-native walking system (scenarios/walking_native.ssd) keeps
 * its disturbance component (wired to plant.tau_D) without Python in the loop.
 *
 *     y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi frequency t + phase)
 *
 * The same variables as the pythonfmu FMU SignalSource; y mirrors legsea_core.signal.value
 * (same operations, same order). Value references and start values come from
 * legsea_signal_native_vars.h, generated from the declaration by `cosim build`.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "legsea_signal_native_vars.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define STRLEN 256

typedef struct {
    double offset, step_height, step_time, amplitude, frequency, phase;
    double t;                 /* the state: the time of the sample */
} model_t;

static const char *model_configure(const double *v, char str[][STRLEN], model_t *m, char *err, size_t n) {
    static const char *names[] = VAR_NAMES;
    (void)str;
    for (int i = 0; i <= LAST_PARAMETER_VR; i++)
        if (!IS_STRING[i] && !isfinite(v[i])) { snprintf(err, n, "`%s` must be finite, got %.17g", names[i], v[i]); return err; }
    m->offset = v[VR_offset]; m->step_height = v[VR_step_height]; m->step_time = v[VR_step_time];
    m->amplitude = v[VR_amplitude]; m->frequency = v[VR_frequency]; m->phase = v[VR_phase];
    return NULL;
}

static void model_initial_state(model_t *m, const double *v, double t0) { (void)v; m->t = t0; }

/* legsea_core.signal.value */
static double signal_value(const model_t *p, double t) {
    return (p->offset + (t >= p->step_time ? p->step_height : 0.0))
           + p->amplitude * sin(2.0 * M_PI * p->frequency * t + p->phase);
}

static void model_outputs(const model_t *m, const double *v, double h, double *y) {
    (void)v; (void)h;
    y[0] = signal_value(m, m->t);
}

static const char *model_step(model_t *m, const double *v, double t, double h, char *err, size_t n) {
    (void)v; (void)err; (void)n;
    m->t = t + h;
    return NULL;
}

static void model_latch(model_t *m, const double *v) { (void)m; (void)v; }
static double model_sample_interval(const model_t *m) { (void)m; return 0.0; }

#include "legsea_native_fmi.h"

/* test hook: y at t from the FMU's Real variables; 0 ok, 1 bad parameters */
int legsea_signal_eval(const double *vars, double t, double *y) {
    model_t m;
    char err[256];
    static char str[N_VARS][STRLEN];
    if (model_configure(vars, str, &m, err, sizeof err)) return 1;
    y[0] = signal_value(&m, t);
    return 0;
}
