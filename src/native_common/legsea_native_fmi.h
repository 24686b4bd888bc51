/*
 * The FMI 2.0 co-simulation layer shared by the project's C FMUs generated from a declaration
 * (MracBacksteppingControllerNative, GaitReferenceNative): the C counterpart of
 * legsea_fmi.ComponentSlave, with the same behaviour:
 *   - variables by value reference from the generated <model>_vars.h (parameters, inputs, outputs);
 *   - evaluation once per sample: outputs are computed after each doStep and on a getReal after an
 *     input changed (the evaluation is a pure function of state, inputs and sample interval);
 *   - model_latch() on the first setReal of a new sample (the inputs before the new ones);
 *   - bad parameters: one fmi2Error naming the parameter, outputs NaN, doStep refused;
 *     a rejected step or a non-finite output: fmi2Error logged and fmi2Discard;
 *   - the whole instance state (values, strings, model state, flags) is one struct: FMU state
 *     get/set/serialize copy it byte for byte.
 * The including file defines, before including this header, model_t and:
 *   model_configure, model_initial_state, model_outputs, model_step, model_latch, model_sample_interval;
 *   and, to provide directional derivatives (fmi2GetDirectionalDerivative; declared in the
 *   modelDescription by legsea_tools.native.DIRECTIONAL), MODEL_DIRECTIONAL and
 *   model_directional(m, v, seed, dy): dy = d(outputs)/d(inputs) . seed, seed by value reference.
 */
#ifndef LEGSEA_NATIVE_FMI_H
#define LEGSEA_NATIVE_FMI_H
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    double v[N_VARS];               /* every Real variable by value reference */
    char str[N_VARS][STRLEN];       /* String parameters by value reference */
    model_t m;                      /* resolved constants and the model's own state */
    double t;
    int initialized, params_changed, failed, sample_open, ev_valid;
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

static void set_outputs_nan(state_t *s) {
    for (int i = 0; i < N_OUTPUTS; i++) s->v[OUTPUT_VRS[i]] = NAN;
}

static void evaluate(state_t *s, double h) {
    double y[N_OUTPUTS];
    model_outputs(&s->m, s->v, h, y);
    for (int i = 0; i < N_OUTPUTS; i++) s->v[OUTPUT_VRS[i]] = y[i];
    s->ev_valid = 1;
}

static fmi2Status refresh(comp_t *c) {
    state_t *s = &c->s;
    if (s->params_changed) {
        char err[512];
        s->params_changed = 0;
        s->ev_valid = 0;
        if (model_configure(s->v, s->str, &s->m, err, sizeof err)) {
            logf_(c, fmi2Error, "%s: %s", c->name, err);
            s->failed = 1;
            set_outputs_nan(s);
            return fmi2Error;
        }
        s->failed = 0;
        if (!s->initialized) model_initial_state(&s->m, s->v, s->t);
    }
    return s->failed ? fmi2Error : fmi2OK;
}

static void init_values(state_t *s) {
    memset(s, 0, sizeof *s);
    memcpy(s->v, START_VALUES, sizeof s->v);
    for (int i = 0; i < N_VARS; i++)
        if (IS_STRING[i]) snprintf(s->str[i], STRLEN, "%s", STRING_START[i]);
    s->params_changed = 1;
    s->sample_open = 1;
}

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
    init_values(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_def, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_def, fmi2Real stop) {
    (void)tol_def; (void)tol; (void)stop_def; (void)stop;
    comp_t *cc = c;
    cc->s.t = start;
    if (!cc->s.initialized) cc->s.params_changed = 1;   /* the initial state is taken at the start time */
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    comp_t *cc = c;
    fmi2Status st = refresh(cc);
    cc->s.initialized = 1;
    cc->s.sample_open = 0;
    return st;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    init_values(&((comp_t *)c)->s);
    return fmi2OK;
}

static int is_parameter(unsigned int vr) { return vr <= LAST_PARAMETER_VR; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    comp_t *cc = c;
    state_t *s = &cc->s;
    if (s->params_changed) refresh(cc);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || IS_STRING[vr[i]]) {
            logf_(cc, fmi2Error, "%s: no Real variable with value reference %u", cc->name, vr[i]);
            return fmi2Error;
        }
        if (IS_OUTPUT[vr[i]] && !s->failed && !s->ev_valid) evaluate(s, model_sample_interval(&s->m));
        value[i] = s->v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    comp_t *cc = c;
    state_t *s = &cc->s;
    if (!s->sample_open) {       /* the first set of a new sample: remember the previous inputs */
        s->sample_open = 1;
        if (s->initialized && !s->failed && !s->params_changed) {
            model_latch(&s->m, s->v);
            s->ev_valid = 0;
        }
    }
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || IS_OUTPUT[vr[i]] || IS_STRING[vr[i]]) {
            logf_(cc, fmi2Error, "%s: value reference %u cannot be set as a Real", cc->name, vr[i]);
            return fmi2Error;
        }
        if (is_parameter(vr[i]) && s->initialized && IS_FIXED[vr[i]]) {
            logf_(cc, fmi2Error, "%s: fixed parameter with value reference %u cannot change after initialization", cc->name, vr[i]);
            return fmi2Error;
        }
        if (is_parameter(vr[i])) {
            s->v[vr[i]] = value[i];
            s->params_changed = 1;
            s->failed = 0;
        } else if (value[i] != s->v[vr[i]] || value[i] != value[i]) {
            s->v[vr[i]] = value[i];
            s->ev_valid = 0;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    comp_t *cc = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || !IS_STRING[vr[i]]) {
            logf_(cc, fmi2Error, "%s: no String variable with value reference %u", cc->name, vr[i]);
            return fmi2Error;
        }
        v[i] = cc->s.str[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    comp_t *cc = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || !IS_STRING[vr[i]]) {
            logf_(cc, fmi2Error, "%s: value reference %u is not a String parameter", cc->name, vr[i]);
            return fmi2Error;
        }
        if (cc->s.initialized && IS_FIXED[vr[i]]) {
            logf_(cc, fmi2Error, "%s: fixed parameter with value reference %u cannot change after initialization", cc->name, vr[i]);
            return fmi2Error;
        }
        const char *x = v[i] ? v[i] : "";
        if (strlen(x) >= STRLEN) {
            logf_(cc, fmi2Error, "%s: the string for value reference %u is longer than %d characters", cc->name, vr[i], STRLEN - 1);
            return fmi2Error;
        }
        snprintf(cc->s.str[vr[i]], STRLEN, "%s", x);
        cc->s.params_changed = 1;
        cc->s.failed = 0;
    }
    return fmi2OK;
}

static fmi2Status no_such_type(fmi2Component c, size_t n) {
    if (n == 0) return fmi2OK;
    logf_(c, fmi2Error, "%s: this FMU has only Real and String variables", ((comp_t *)c)->name);
    return fmi2Error;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { (void)vr; (void)v; return no_such_type(c, n); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { (void)vr; (void)v; return no_such_type(c, n); }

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

/* dz = (d unknowns / d knowns) . dv: unknowns are outputs, knowns inputs (the Outputs' and the
 * InitialUnknowns' dependencies on inputs in the modelDescription); exact, from the model's
 * model_directional (MODEL_DIRECTIONAL), at the current state, inputs and sample interval */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    comp_t *cc = c;
#ifdef MODEL_DIRECTIONAL
    state_t *s = &cc->s;
    if (s->params_changed) refresh(cc);
    if (s->failed) { logf_(cc, fmi2Error, "%s: no directional derivatives with bad parameters", cc->name); return fmi2Error; }
    double seed[N_VARS] = {0.0}, dy[N_OUTPUTS > 0 ? N_OUTPUTS : 1];
    for (size_t j = 0; j < nz; j++) {
        if (z[j] >= N_VARS || is_parameter(z[j]) || IS_OUTPUT[z[j]] || IS_STRING[z[j]]) {
            logf_(cc, fmi2Error, "%s: directional derivatives are with respect to inputs; value reference %u is not an input",
                  cc->name, z[j]);
            return fmi2Error;
        }
        seed[z[j]] += dv[j];
    }
    for (size_t i = 0; i < nu; i++) {
        int k = -1;
        for (int o = 0; o < N_OUTPUTS; o++) if (u[i] == OUTPUT_VRS[o]) k = o;
        if (k < 0) {
            logf_(cc, fmi2Error, "%s: directional derivatives are of outputs; value reference %u is not an output",
                  cc->name, u[i]);
            return fmi2Error;
        }
    }
    model_directional(&s->m, s->v, seed, dy);
    for (size_t i = 0; i < nu; i++)
        for (int o = 0; o < N_OUTPUTS; o++) if (u[i] == OUTPUT_VRS[o]) dz[i] = dy[o];
    return fmi2OK;
#else
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    logf_(cc, fmi2Error, "%s: directional derivatives are not provided", cc->name);
    return fmi2Error;
#endif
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
    s->sample_open = 0;
    char err[512];
    if (model_step(&s->m, s->v, t, h, err, sizeof err)) {
        logf_(cc, fmi2Error, "%s: %s", cc->name, err);
        s->failed = 1;
        s->ev_valid = 0;
        return fmi2Discard;
    }
    s->t = t + h;
    evaluate(s, model_sample_interval(&s->m));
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
#endif
