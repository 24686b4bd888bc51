/*
 * fmi3host: a minimal FMI 3.0 co-simulation host in C (not Python); the FMI 3.0 twin of fmi2host.c.
 *
 *   fmi3host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...
 *
 * FMU_DIR is an unzipped FMU. INPUT.csv has a header row whose first column is
 * time and whose other columns name Float64 input variables; at each communication
 * point t_k the inputs take the values of the last row with time <= t_k
 * (zero-order hold). OUTPUT.csv gets "time" and every scalar Float64 output, one row
 * per communication point, values printed with 17 significant digits.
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
#include <limits.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define MAX_VARS 4096
#define MAX_LINE 65536

typedef struct {
    char name[256];
    unsigned int vr;
    char causality[32];
    char type[16];
    int array;          /* has <Dimension>: not a scalar */
} var_t;

static var_t vars[MAX_VARS];
static int n_vars = 0;

static void die(int code, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmi3host: error: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(code);
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) { fclose(f); free(buf); return NULL; }
    buf[n] = 0;
    fclose(f);
    return buf;
}

/* value of attribute `key` inside the tag that starts at `tag` (up to '>') */
static int attr(const char *tag, const char *key, char *out, size_t size) {
    const char *end = strchr(tag, '>');
    const char *seps = " \n\t\r";
    const char *p = NULL;
    char pat[64];
    for (int i = 0; seps[i] && !p; i++) {
        snprintf(pat, sizeof pat, "%c%s=\"", seps[i], key);
        p = strstr(tag, pat);
        if (p && end && p > end) p = NULL;
    }
    if (!p) return 0;
    p += strlen(pat);
    const char *q = strchr(p, '"');
    if (!q) return 0;
    size_t n = (size_t)(q - p) < size - 1 ? (size_t)(q - p) : size - 1;
    memcpy(out, p, n);
    out[n] = 0;
    return 1;
}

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

static var_t *find_var(const char *name) {
    for (int i = 0; i < n_vars; i++)
        if (strcmp(vars[i].name, name) == 0) return &vars[i];
    return NULL;
}

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)category;
    static const char *label[] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL"};
    fprintf(stderr, "[%s] %s: %s\n", status <= fmi3Fatal ? label[status] : "?", env ? (const char *)env : "",
            message ? message : "");
}

/* split a CSV line in place; strips double quotes and the line end */
static int split(char *line, char **cells, int max) {
    int n = 0;
    char *p = line;
    while (n < max) {
        while (*p == ' ') p++;
        char *start = p;
        if (*p == '"') { start = ++p; while (*p && *p != '"') p++; if (*p == '"') *p++ = 0; }
        while (*p && *p != ',' && *p != '\n' && *p != '\r') p++;
        char c = *p;
        *p = 0;
        cells[n++] = start;
        if (c != ',') break;
        p++;
    }
    return n;
}

#define LOAD(name) \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) die(2, "the binary has no %s", #name)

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
    if (argc < 4) die(2, "usage: fmi3host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...");
    const char *dir = argv[1], *in_path = argv[2], *out_path = argv[3];
    double step = 0, stop = 0, start = 0;
    char *sets[256];
    int n_sets = 0;
    for (int i = 4; i < argc; i++) {
        if (!strcmp(argv[i], "--step") && i + 1 < argc) step = atof(argv[++i]);
        else if (!strcmp(argv[i], "--stop") && i + 1 < argc) stop = atof(argv[++i]);
        else if (!strcmp(argv[i], "--start") && i + 1 < argc) start = atof(argv[++i]);
        else if (!strcmp(argv[i], "--set") && i + 1 < argc && n_sets < 256) sets[n_sets++] = argv[++i];
        else die(2, "unknown argument %s", argv[i]);
    }
    if (!(step > 0)) die(2, "--step must be positive");
    if (!(stop > start)) die(2, "--stop must be greater than --start");

    char path[PATH_MAX + 64], token[256], model_id[256], resources[PATH_MAX + 16], absdir[PATH_MAX];
    if (!realpath(dir, absdir)) die(2, "%s: no such folder", dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", absdir);
    char *xml = read_file(path);
    if (!xml) die(2, "%s: cannot be read", path);
    parse_model_description(xml, token, model_id);
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", absdir, model_id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die(2, "cannot load %s: %s", path, dlerror());
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3EnterInitializationMode); LOAD(fmi3ExitInitializationMode);
    LOAD(fmi3DoStep); LOAD(fmi3Terminate); LOAD(fmi3FreeInstance); LOAD(fmi3SetFloat64); LOAD(fmi3GetFloat64);

    /* inputs from the CSV header */
    FILE *fin = fopen(in_path, "r");
    if (!fin) die(2, "%s: cannot be read", in_path);
    static char line[MAX_LINE];
    static char *cells[MAX_VARS];
    if (!fgets(line, sizeof line, fin)) die(2, "%s: empty", in_path);
    int n_cols = split(line, cells, MAX_VARS);
    int n_in = n_cols - 1;
    static fmi3ValueReference in_vr[MAX_VARS];
    for (int j = 0; j < n_in; j++) {
        var_t *v = find_var(cells[j + 1]);
        if (!v || strcmp(v->causality, "input") || strcmp(v->type, "Float64") || v->array)
            die(2, "%s: column '%s' is not a scalar Float64 input of %s", in_path, cells[j + 1], model_id);
        in_vr[j] = v->vr;
    }
    /* all rows (small files: the test's and a user's recorded inputs) */
    size_t cap = 1024, n_rows = 0;
    double *rows = malloc(cap * (size_t)n_cols * sizeof(double));
    while (fgets(line, sizeof line, fin)) {
        if (line[0] == '\n' || line[0] == '\r' || line[0] == 0) continue;
        if (n_rows == cap) { cap *= 2; rows = realloc(rows, cap * (size_t)n_cols * sizeof(double)); }
        int n = split(line, cells, MAX_VARS);
        if (n != n_cols) die(2, "%s: row %zu has %d columns, expected %d", in_path, n_rows + 2, n, n_cols);
        for (int j = 0; j < n_cols; j++) rows[n_rows * (size_t)n_cols + (size_t)j] = atof(cells[j]);
        n_rows++;
    }
    fclose(fin);

    static fmi3ValueReference out_vr[MAX_VARS];
    static const char *out_names[MAX_VARS];
    int n_out = 0;
    for (int i = 0; i < n_vars; i++)
        if (!strcmp(vars[i].causality, "output") && !strcmp(vars[i].type, "Float64") && !vars[i].array) {
            out_vr[n_out] = vars[i].vr;
            out_names[n_out++] = vars[i].name;
        }

    snprintf(resources, sizeof resources, "%s/resources/", absdir);
    char instance_name[] = "host";
    fmi3Instance c = fmi3InstantiateCoSimulation(instance_name, token, resources, fmi3False, fmi3False,
                                                 fmi3False, fmi3False, NULL, 0, instance_name, log_message, NULL);
    if (!c) die(1, "fmi3InstantiateCoSimulation failed");
    if (fmi3EnterInitializationMode(c, fmi3False, 0.0, start, fmi3True, stop) > fmi3Warning)
        die(1, "fmi3EnterInitializationMode failed");
    for (int i = 0; i < n_sets; i++) {
        char *eq = strchr(sets[i], '=');
        if (!eq) die(2, "--set %s: expected NAME=VALUE", sets[i]);
        *eq = 0;
        var_t *v = find_var(sets[i]);
        if (!v) die(2, "--set: %s has no variable %s", model_id, sets[i]);
        if (v->array) die(2, "--set %s: an array variable cannot be set from the command line", sets[i]);
        if (set_value(lib, c, v, eq + 1) > fmi3Warning) die(1, "setting %s failed", sets[i]);
    }

    FILE *fout = fopen(out_path, "w");
    if (!fout) die(2, "%s: cannot be written", out_path);
    fprintf(fout, "\"time\"");
    for (int j = 0; j < n_out; j++) fprintf(fout, ",\"%s\"", out_names[j]);
    fprintf(fout, "\n");

    static double in_vals[MAX_VARS], out_vals[MAX_VARS];
    size_t row = 0;
    long n_steps = (long)((stop - start) / step + 0.5);
    int rc = 0;
    for (long k = 0; k <= n_steps; k++) {
        double t = start + (double)k * step;
        while (row + 1 < n_rows && rows[(row + 1) * (size_t)n_cols] <= t + 1e-9 * step) row++;
        if (n_in && n_rows) {
            for (int j = 0; j < n_in; j++) in_vals[j] = rows[row * (size_t)n_cols + (size_t)j + 1];
            if (fmi3SetFloat64(c, in_vr, (size_t)n_in, in_vals, (size_t)n_in) > fmi3Warning) {
                fprintf(stderr, "fmi3host: fmi3SetFloat64 failed at t=%.17g\n", t); rc = 1; break;
            }
        }
        if (k == 0 && fmi3ExitInitializationMode(c) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3ExitInitializationMode failed\n"); rc = 1; break;
        }
        if (fmi3GetFloat64(c, out_vr, (size_t)n_out, out_vals, (size_t)n_out) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3GetFloat64 failed at t=%.17g\n", t); rc = 1; break;
        }
        fprintf(fout, "%.17g", t);
        for (int j = 0; j < n_out; j++) fprintf(fout, ",%.17g", out_vals[j]);
        fprintf(fout, "\n");
        if (k == n_steps) break;
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        if (fmi3DoStep(c, t, step, fmi3True, &event, &terminate, &early, &last) > fmi3Warning) {
            fprintf(stderr, "fmi3host: fmi3DoStep failed at t=%.17g\n", t); rc = 1; break;
        }
        if (terminate) { fprintf(stderr, "fmi3host: the FMU asked to terminate at t=%.17g\n", last); break; }
    }
    fclose(fout);
    fmi3Terminate(c);
    fmi3FreeInstance(c);
    free(rows);
    free(xml);
    return rc;
}
