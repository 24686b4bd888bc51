/*
 * fmi2host: a minimal FMI 2.0 co-simulation host in C (not Python).
 *
 *   fmi2host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...
 *            [--directional DD.csv]
 *
 * FMU_DIR is an unzipped FMU. INPUT.csv has a header row whose first column is
 * time and whose other columns name input variables; at each communication
 * point t_k the inputs take the values of the last row with time <= t_k
 * (zero-order hold). OUTPUT.csv gets "time" and every Real output, one row per
 * communication point, values printed with 17 significant digits. --directional: DD.csv gets,
 * at each point after the outputs, fmi2GetDirectionalDerivative of every output with respect
 * to each input column (seed 1), one column per (input, output).
 *
 * It is what Simulink, OMSimulator or a HIL rig do with an FMU: dlopen the
 * binary and call the FMI 2.0 C API from a process that is not Python. For a
 * pythonfmu FMU that process must provide libpython: see `cosim doctor FMU`.
 * Exit status: 0 ok, 1 the FMU failed (rows so far are written), 2 bad usage.
 */
#include <dlfcn.h>

#include "fmi2Functions.h"

#define HOST_NAME "fmi2host"
#include "chost_common.h"

static void parse_model_description(const char *xml, char *guid, char *model_id) {
    const char *root = strstr(xml, "<fmiModelDescription");
    if (!root || !attr(root, "guid", guid, 256)) die(2, "modelDescription.xml: no fmiModelDescription guid");
    const char *cs = strstr(xml, "<CoSimulation");
    if (!cs || !attr(cs, "modelIdentifier", model_id, 256)) die(2, "modelDescription.xml: not a co-simulation FMU");
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        if (n_vars >= MAX_VARS) die(2, "too many variables");
        var_t *v = &vars[n_vars];
        char vr[32] = "";
        if (!attr(p, "name", v->name, sizeof v->name) || !attr(p, "valueReference", vr, sizeof vr))
            die(2, "modelDescription.xml: ScalarVariable without name or valueReference");
        v->vr = (unsigned int)strtoul(vr, NULL, 10);
        if (!attr(p, "causality", v->causality, sizeof v->causality)) strcpy(v->causality, "local");
        const char *child = strchr(p, '>');
        strcpy(v->type, "?");
        if (child) {
            child = strchr(child, '<');
            const char *types[] = {"Real", "Integer", "Boolean", "String", "Enumeration"};
            for (int i = 0; child && i < 5; i++)
                if (strncmp(child + 1, types[i], strlen(types[i])) == 0) strcpy(v->type, types[i]);
        }
        n_vars++;
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)category;
    static const char *label[] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"};
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s] %s: ", status <= fmi2Pending ? label[status] : "?", instance ? instance : "");
    vfprintf(stderr, message, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

int main(int argc, char **argv) {
    args_t a;
    parse_args(argc, argv, &a);
    double step = a.step, stop = a.stop, start = a.start;

    char path[PATH_MAX], guid[256], model_id[256], resources[PATH_MAX + 16], absdir[PATH_MAX];
    if (!realpath(a.dir, absdir)) die(2, "%s: no such folder", a.dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", absdir);
    char *xml = read_file(path);
    if (!xml) die(2, "%s: cannot be read", path);
    parse_model_description(xml, guid, model_id);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", absdir, model_id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die(2, "cannot load %s: %s", path, dlerror());
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
    LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2SetInteger); LOAD(fmi2SetBoolean); LOAD(fmi2SetString);

    static inputs_t in;
    read_inputs(a.in_path, "Real", model_id, &in);
    static unsigned int out_vr[MAX_VARS];
    static const char *out_names[MAX_VARS];
    int n_out = collect_outputs("Real", out_vr, out_names);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    snprintf(resources, sizeof resources, "file://%s/resources", absdir);
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2False);
    if (!c) die(1, "fmi2Instantiate failed");
    if (fmi2SetupExperiment(c, fmi2False, 0.0, start, fmi2True, stop) > fmi2Warning) die(1, "fmi2SetupExperiment failed");
    if (fmi2EnterInitializationMode(c) > fmi2Warning) die(1, "fmi2EnterInitializationMode failed");
    for (int i = 0; i < a.n_sets; i++) {
        char *text;
        var_t *v = set_target(a.sets[i], model_id, &text);
        fmi2Status st;
        if (!strcmp(v->type, "Real")) { fmi2Real x = atof(text); st = fmi2SetReal(c, &v->vr, 1, &x); }
        else if (!strcmp(v->type, "Integer") || !strcmp(v->type, "Enumeration")) { fmi2Integer x = atoi(text); st = fmi2SetInteger(c, &v->vr, 1, &x); }
        else if (!strcmp(v->type, "Boolean")) { fmi2Boolean x = !strcmp(text, "true") || !strcmp(text, "1"); st = fmi2SetBoolean(c, &v->vr, 1, &x); }
        else { fmi2String x = text; st = fmi2SetString(c, &v->vr, 1, &x); }
        if (st > fmi2Warning) die(1, "setting %s failed", a.sets[i]);
    }

    FILE *fout = open_output(a.out_path, out_names, n_out);
    FILE *fdd = a.dd_path ? open_directional(a.dd_path, out_names, n_out, &in) : NULL;
    fmi2GetDirectionalDerivativeTYPE *fmi2GetDirectionalDerivative =
        (fmi2GetDirectionalDerivativeTYPE *)dlsym(lib, "fmi2GetDirectionalDerivative");
    if (fdd && !fmi2GetDirectionalDerivative) die(2, "the binary has no fmi2GetDirectionalDerivative");
    static double in_vals[MAX_VARS], out_vals[MAX_VARS], dd_vals[MAX_VARS];
    size_t row = 0;
    long n_steps = (long)((stop - start) / step + 0.5);
    int rc = 0;
    for (long k = 0; k <= n_steps; k++) {
        double t = start + (double)k * step;
        row = input_row(&in, row, t, step);
        if (in.n_in && in.n_rows) {
            for (int j = 0; j < in.n_in; j++) in_vals[j] = in.rows[row * (size_t)in.n_cols + (size_t)j + 1];
            if (fmi2SetReal(c, in.vr, (size_t)in.n_in, in_vals) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2SetReal failed at t=%.17g\n", t); rc = 1; break; }
        }
        if (k == 0 && fmi2ExitInitializationMode(c) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2ExitInitializationMode failed\n"); rc = 1; break; }
        if (fmi2GetReal(c, out_vr, (size_t)n_out, out_vals) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2GetReal failed at t=%.17g\n", t); rc = 1; break; }
        write_row(fout, t, out_vals, n_out);
        if (fdd) {
            const fmi2Real one = 1.0;
            fprintf(fdd, "%.17g", t);
            for (int j = 0; j < in.n_in && !rc; j++) {
                if (fmi2GetDirectionalDerivative(c, out_vr, (size_t)n_out, &in.vr[j], 1, &one, dd_vals) > fmi2Warning) {
                    fprintf(stderr, "fmi2host: fmi2GetDirectionalDerivative failed at t=%.17g\n", t); rc = 1;
                }
                for (int i = 0; i < n_out; i++) fprintf(fdd, ",%.17g", dd_vals[i]);
            }
            fprintf(fdd, "\n");
            if (rc) break;
        }
        if (k == n_steps) break;
        if (fmi2DoStep(c, t, step, fmi2True) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2DoStep failed at t=%.17g\n", t); rc = 1; break; }
    }
    fclose(fout);
    if (fdd) fclose(fdd);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    free(in.rows);
    free(xml);
    return rc;
}
