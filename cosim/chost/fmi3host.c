/*
 * fmi3host: a minimal FMI 3.0 co-simulation host in C (not Python); the FMI 3.0 twin of fmi2host.c.
 *
 *   fmi3host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...
 *            [--directional DD.csv]
 *
 * FMU_DIR is an unzipped FMU. INPUT.csv has a header row whose first column is
 * time and whose other columns name Float64 input variables; at each communication
 * point t_k the inputs take the values of the last row with time <= t_k
 * (zero-order hold). OUTPUT.csv gets "time" and every scalar Float64 output, one row
 * per communication point, values printed with 17 significant digits. --directional: DD.csv
 * gets, at each point after the outputs, fmi3GetDirectionalDerivative of every output with
 * respect to each input column (seed 1), one column per (input, output).
 *
 * The calls: fmi3InstantiateCoSimulation (no event mode, no early return, no
 * intermediate update), fmi3EnterInitializationMode(start, stop), the --set values,
 * then per communication point: inputs set (fmi3SetFloat64), at the first one
 * fmi3ExitInitializationMode, outputs got (fmi3GetFloat64), fmi3DoStep; at the end
 * fmi3Terminate and fmi3FreeInstance. The binary is binaries/x86_64-linux/<id>.so;
 * the resource path is FMU_DIR/resources/ (an absolute path with a trailing slash).
 * A step that asks to terminate the simulation ends the run there (exit 0).
 *
 * For a plain pythonfmu3 FMU the process must provide libpython: see `cosim doctor FMU`.
 * Exit status: 0 ok, 1 the FMU failed (rows so far are written), 2 bad usage.
 */
#include <dlfcn.h>
#include <stdint.h>

#include "fmi3Functions.h"

#define HOST_NAME "fmi3host"
#include "chost_common.h"

static const char *TYPES[] = {"Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                              "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration", "Clock"};
#define N_TYPES (sizeof TYPES / sizeof TYPES[0])

/* the variable type whose start tag begins at p ("<Float64 ..."), or NULL */
static const char *type_at(const char *p) {
    for (size_t i = 0; i < N_TYPES; i++) {
        size_t n = strlen(TYPES[i]);
        if (strncmp(p + 1, TYPES[i], n) == 0 && strchr(" \n\t\r/>", p[1 + n])) return TYPES[i];
    }
    return NULL;
}

static void parse_model_description(const char *xml, char *token, char *model_id) {
    const char *root = strstr(xml, "<fmiModelDescription");
    char version[32] = "";
    if (!root || !attr(root, "fmiVersion", version, sizeof version) || strncmp(version, "3.", 2))
        die(2, "modelDescription.xml: not an FMI 3.0 model description (fmiVersion \"%s\")", version);
    if (!attr(root, "instantiationToken", token, 256)) die(2, "modelDescription.xml: no instantiationToken");
    const char *cs = strstr(xml, "<CoSimulation");
    if (!cs || !attr(cs, "modelIdentifier", model_id, 256)) die(2, "modelDescription.xml: not a co-simulation FMU");
    const char *mv = strstr(xml, "<ModelVariables");
    const char *mv_end = mv ? strstr(mv, "</ModelVariables>") : NULL;
    if (!mv || !mv_end) return;
    for (const char *p = strchr(mv + 1, '<'); p && p < mv_end; p = strchr(p + 1, '<')) {
        const char *type = type_at(p);
        if (!type) continue;        /* a closing tag, <Dimension>, <Start>, <Alias>, ... */
        if (n_vars >= MAX_VARS) die(2, "too many variables");
        var_t *v = &vars[n_vars];
        char vr[32] = "";
        if (!attr(p, "name", v->name, sizeof v->name) || !attr(p, "valueReference", vr, sizeof vr))
            die(2, "modelDescription.xml: %s variable without name or valueReference", type);
        v->vr = (unsigned int)strtoul(vr, NULL, 10);
        if (!attr(p, "causality", v->causality, sizeof v->causality)) strcpy(v->causality, "local");
        snprintf(v->type, sizeof v->type, "%s", type);
        /* children up to </Type> unless the tag closes itself */
        const char *gt = strchr(p, '>');
        v->array = 0;
        if (gt && gt[-1] != '/') {
            char close[32];
            snprintf(close, sizeof close, "</%s>", type);
            const char *end = strstr(gt, close);
            const char *dim = strstr(gt, "<Dimension");
            v->array = dim && end && dim < end;
            if (end) p = end;
        }
        n_vars++;
    }
}

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)category;
    static const char *label[] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL"};
    fprintf(stderr, "[%s] %s: %s\n", status <= fmi3Fatal ? label[status] : "?", env ? (const char *)env : "",
            message ? message : "");
}

/* --set NAME=VALUE for a scalar of any FMI 3.0 type but Binary and Clock */
static fmi3Status set_value(void *lib, fmi3Instance c, const var_t *v, const char *text) {
    const fmi3ValueReference vr = v->vr;
    const char *t = v->type;
#define SET_INT(T, CT, conv) \
    if (!strcmp(t, #T)) { \
        fmi3Set##T##TYPE *f = (fmi3Set##T##TYPE *)dlsym(lib, "fmi3Set" #T); \
        CT x = (CT)conv(text, NULL, 10); \
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error; \
    }
    SET_INT(Int8, fmi3Int8, strtoll) SET_INT(UInt8, fmi3UInt8, strtoull) SET_INT(Int16, fmi3Int16, strtoll)
    SET_INT(UInt16, fmi3UInt16, strtoull) SET_INT(Int32, fmi3Int32, strtoll) SET_INT(UInt32, fmi3UInt32, strtoull)
    SET_INT(Int64, fmi3Int64, strtoll) SET_INT(UInt64, fmi3UInt64, strtoull)
    if (!strcmp(t, "Enumeration")) {
        fmi3SetInt64TYPE *f = (fmi3SetInt64TYPE *)dlsym(lib, "fmi3SetInt64");
        fmi3Int64 x = strtoll(text, NULL, 10);
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error;
    }
    if (!strcmp(t, "Float64")) {
        fmi3SetFloat64TYPE *f = (fmi3SetFloat64TYPE *)dlsym(lib, "fmi3SetFloat64");
        fmi3Float64 x = atof(text);
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error;
    }
    if (!strcmp(t, "Float32")) {
        fmi3SetFloat32TYPE *f = (fmi3SetFloat32TYPE *)dlsym(lib, "fmi3SetFloat32");
        fmi3Float32 x = (fmi3Float32)atof(text);
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error;
    }
    if (!strcmp(t, "Boolean")) {
        fmi3SetBooleanTYPE *f = (fmi3SetBooleanTYPE *)dlsym(lib, "fmi3SetBoolean");
        fmi3Boolean x = !strcmp(text, "true") || !strcmp(text, "1");
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error;
    }
    if (!strcmp(t, "String")) {
        fmi3SetStringTYPE *f = (fmi3SetStringTYPE *)dlsym(lib, "fmi3SetString");
        fmi3String x = text;
        return f ? f(c, &vr, 1, &x, 1) : fmi3Error;
    }
    die(2, "--set %s: a %s variable cannot be set from the command line", v->name, t);
    return fmi3Error;
}

int main(int argc, char **argv) {
    args_t a;
    parse_args(argc, argv, &a);
    double step = a.step, stop = a.stop, start = a.start;

    char path[PATH_MAX + 64], token[256], model_id[256], resources[PATH_MAX + 16], absdir[PATH_MAX];
    if (!realpath(a.dir, absdir)) die(2, "%s: no such folder", a.dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", absdir);
    char *xml = read_file(path);
    if (!xml) die(2, "%s: cannot be read", path);
    parse_model_description(xml, token, model_id);
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", absdir, model_id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die(2, "cannot load %s: %s", path, dlerror());
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3EnterInitializationMode); LOAD(fmi3ExitInitializationMode);
    LOAD(fmi3DoStep); LOAD(fmi3Terminate); LOAD(fmi3FreeInstance); LOAD(fmi3SetFloat64); LOAD(fmi3GetFloat64);

    static inputs_t in;
    read_inputs(a.in_path, "Float64", model_id, &in);
    static fmi3ValueReference out_vr[MAX_VARS];
    static const char *out_names[MAX_VARS];
    int n_out = collect_outputs("Float64", out_vr, out_names);

    snprintf(resources, sizeof resources, "%s/resources/", absdir);
    char instance_name[] = "host";
    fmi3Instance c = fmi3InstantiateCoSimulation(instance_name, token, resources, fmi3False, fmi3False,
                                                 fmi3False, fmi3False, NULL, 0, instance_name, log_message, NULL);
    if (!c) die(1, "fmi3InstantiateCoSimulation failed");
    if (fmi3EnterInitializationMode(c, fmi3False, 0.0, start, fmi3True, stop) > fmi3Warning)
        die(1, "fmi3EnterInitializationMode failed");
    for (int i = 0; i < a.n_sets; i++) {
        char *text;
        var_t *v = set_target(a.sets[i], model_id, &text);
        if (v->array) die(2, "--set %s: an array variable cannot be set from the command line", a.sets[i]);
        if (set_value(lib, c, v, text) > fmi3Warning) die(1, "setting %s failed", a.sets[i]);
    }

    FILE *fout = open_output(a.out_path, out_names, n_out);
    FILE *fdd = a.dd_path ? open_directional(a.dd_path, out_names, n_out, &in) : NULL;
    fmi3GetDirectionalDerivativeTYPE *fmi3GetDirectionalDerivative =
        (fmi3GetDirectionalDerivativeTYPE *)dlsym(lib, "fmi3GetDirectionalDerivative");
    if (fdd && !fmi3GetDirectionalDerivative) die(2, "the binary has no fmi3GetDirectionalDerivative");
    static double in_vals[MAX_VARS], out_vals[MAX_VARS], dd_vals[MAX_VARS];
    size_t row = 0;
    long n_steps = (long)((stop - start) / step + 0.5);
    int rc = 0;
    for (long k = 0; k <= n_steps; k++) {
        double t = start + (double)k * step;
        row = input_row(&in, row, t, step);
        if (in.n_in && in.n_rows) {
            for (int j = 0; j < in.n_in; j++) in_vals[j] = in.rows[row * (size_t)in.n_cols + (size_t)j + 1];
            if (fmi3SetFloat64(c, in.vr, (size_t)in.n_in, in_vals, (size_t)in.n_in) > fmi3Warning) {
                fprintf(stderr, "fmi3host: fmi3SetFloat64 failed at t=%.17g\n", t); rc = 1; break;
            }
        }
        if (k == 0 && fmi3ExitInitializationMode(c) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3ExitInitializationMode failed\n"); rc = 1; break;
        }
        if (fmi3GetFloat64(c, out_vr, (size_t)n_out, out_vals, (size_t)n_out) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3GetFloat64 failed at t=%.17g\n", t); rc = 1; break;
        }
        write_row(fout, t, out_vals, n_out);
        if (fdd) {
            const fmi3Float64 one = 1.0;
            fprintf(fdd, "%.17g", t);
            for (int j = 0; j < in.n_in && !rc; j++) {
                if (fmi3GetDirectionalDerivative(c, out_vr, (size_t)n_out, &in.vr[j], 1, &one, 1, dd_vals,
                                                 (size_t)n_out) > fmi3Warning) {
                    fprintf(stderr, "fmi3host: fmi3GetDirectionalDerivative failed at t=%.17g\n", t); rc = 1;
                }
                for (int i = 0; i < n_out; i++) fprintf(fdd, ",%.17g", dd_vals[i]);
            }
            fprintf(fdd, "\n");
            if (rc) break;
        }
        if (k == n_steps) break;
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        if (fmi3DoStep(c, t, step, fmi3True, &event, &terminate, &early, &last) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3DoStep failed at t=%.17g\n", t); rc = 1; break;
        }
        if (terminate) { fprintf(stderr, "fmi3host: the FMU asked to terminate at t=%.17g\n", last); break; }
    }
    fclose(fout);
    if (fdd) fclose(fdd);
    fmi3Terminate(c);
    fmi3FreeInstance(c);
    free(in.rows);
    free(xml);
    return rc;
}
