/*
 * SignalSourceNative: the generic test signal of legsea_core.signal as a Python-free FMI 2.0
 * co-simulation FMU, so that the all-native walking system (scenarios/walking_native.ssd) keeps
 * its disturbance component (wired to plant.tau_D) without Python in the loop.
 *
 *     y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi frequency t + phase)
 *
 * The same variables as the pythonfmu FMU SignalSource; y mirrors legsea_core.signal.value
 * (same operations, same order). Value references and start values come from
 * legsea_signal_native_vars.h, generated from the declaration by `cosim build`; the rest of a
 * source FMU (time as the state, FMI layer, test hook legsea_signal_eval) from legsea_source_fmi.h.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "legsea_signal_native_vars.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define STRLEN 256

typedef struct { double offset, step_height, step_time, amplitude, frequency, phase; } source_t;

static const char *source_configure(const double *v, char str[][STRLEN], source_t *m, char *err, size_t n) {
    (void)str; (void)err; (void)n;
    m->offset = v[VR_offset]; m->step_height = v[VR_step_height]; m->step_time = v[VR_step_time];
    m->amplitude = v[VR_amplitude]; m->frequency = v[VR_frequency]; m->phase = v[VR_phase];
    return NULL;
}

/* legsea_core.signal.value */
static void source_outputs(const source_t *p, double t, double *y) {
    y[0] = (p->offset + (t >= p->step_time ? p->step_height : 0.0))
           + p->amplitude * sin(2.0 * M_PI * p->frequency * t + p->phase);
}

#define SOURCE_EVAL legsea_signal_eval     /* y at t */
#include "legsea_source_fmi.h"
