/*
 * fmi2host: a minimal FMI 2.0 co-simulation host in C (not Python).
 *
 *   fmi2host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...
 *
 * FMU_DIR is an unzipped FMU. INPUT.csv has a header row whose first column is
 * time and whose other columns name input variables; at each communication
 * point t_k the inputs take the values of the last row with time <= t_k
 * (zero-order hold). OUTPUT.csv gets "time" and every Real output, one row per
 * communication point, values printed with 17 significant digits.
 *
 * It is what Simulink, OMSimulator or a HIL rig do with an FMU: dlopen the
 * binary and call the FMI 2.0 C API from a process that is not Python. For a
 * pythonfmu FMU that process must provide libpython: see `cosim doctor FMU`.
 * Exit status: 0 ok, 1 the FMU failed (rows so far are written), 2 bad usage.
 */
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 4096
#define MAX_LINE 65536

typedef struct {
    char name[256];
    unsigned int vr;
    char causality[32];
    char type[16];
} var_t;

static var_t vars[MAX_VARS];
static int n_vars = 0;

static void die(int code, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmi2host: error: ");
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
    char pat[64];
    snprintf(pat, sizeof pat, " %s=\"", key);
    const char *p = strstr(tag, pat);
    if (!p || (end && p > end)) {
        snprintf(pat, sizeof pat, "\n%s=\"", key);
        p = strstr(tag, pat);
        if (!p || (end && p > end)) { snprintf(pat, sizeof pat, "\t%s=\"", key); p = strstr(tag, pat); }
        if (!p || (end && p > end)) return 0;
    }
    p += strlen(pat);
    const char *q = strchr(p, '"');
    if (!q) return 0;
    size_t n = (size_t)(q - p) < size - 1 ? (size_t)(q - p) : size - 1;
    memcpy(out, p, n);
    out[n] = 0;
    return 1;
}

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

static var_t *find_var(const char *name) {
    for (int i = 0; i < n_vars; i++)
        if (strcmp(vars[i].name, name) == 0) return &vars[i];
    return NULL;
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

int main(int argc, char **argv) {
    if (argc < 4) die(2, "usage: fmi2host FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]...");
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

    char path[PATH_MAX], guid[256], model_id[256], resources[PATH_MAX + 16], absdir[PATH_MAX];
    if (!realpath(dir, absdir)) die(2, "%s: no such folder", dir);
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

    /* inputs from the CSV header */
    FILE *fin = fopen(in_path, "r");
    if (!fin) die(2, "%s: cannot be read", in_path);
    static char line[MAX_LINE];
    char *cells[MAX_VARS];
    if (!fgets(line, sizeof line, fin)) die(2, "%s: empty", in_path);
    int n_cols = split(line, cells, MAX_VARS);
    int n_in = n_cols - 1;
    unsigned int in_vr[MAX_VARS];
    for (int j = 0; j < n_in; j++) {
        var_t *v = find_var(cells[j + 1]);
        if (!v || strcmp(v->causality, "input") || strcmp(v->type, "Real"))
            die(2, "%s: column '%s' is not a Real input of %s", in_path, cells[j + 1], model_id);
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

    unsigned int out_vr[MAX_VARS];
    const char *out_names[MAX_VARS];
    int n_out = 0;
    for (int i = 0; i < n_vars; i++)
        if (!strcmp(vars[i].causality, "output") && !strcmp(vars[i].type, "Real")) {
            out_vr[n_out] = vars[i].vr;
            out_names[n_out++] = vars[i].name;
        }

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    snprintf(resources, sizeof resources, "file://%s/resources", absdir);
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2False);
    if (!c) die(1, "fmi2Instantiate failed");
    if (fmi2SetupExperiment(c, fmi2False, 0.0, start, fmi2True, stop) > fmi2Warning) die(1, "fmi2SetupExperiment failed");
    if (fmi2EnterInitializationMode(c) > fmi2Warning) die(1, "fmi2EnterInitializationMode failed");
    for (int i = 0; i < n_sets; i++) {
        char *eq = strchr(sets[i], '=');
        if (!eq) die(2, "--set %s: expected NAME=VALUE", sets[i]);
        *eq = 0;
        var_t *v = find_var(sets[i]);
        if (!v) die(2, "--set: %s has no variable %s", model_id, sets[i]);
        fmi2Status st;
        if (!strcmp(v->type, "Real")) { fmi2Real x = atof(eq + 1); st = fmi2SetReal(c, &v->vr, 1, &x); }
        else if (!strcmp(v->type, "Integer") || !strcmp(v->type, "Enumeration")) { fmi2Integer x = atoi(eq + 1); st = fmi2SetInteger(c, &v->vr, 1, &x); }
        else if (!strcmp(v->type, "Boolean")) { fmi2Boolean x = !strcmp(eq + 1, "true") || !strcmp(eq + 1, "1"); st = fmi2SetBoolean(c, &v->vr, 1, &x); }
        else { fmi2String x = eq + 1; st = fmi2SetString(c, &v->vr, 1, &x); }
        if (st > fmi2Warning) die(1, "setting %s failed", sets[i]);
    }

    FILE *fout = fopen(out_path, "w");
    if (!fout) die(2, "%s: cannot be written", out_path);
    fprintf(fout, "\"time\"");
    for (int j = 0; j < n_out; j++) fprintf(fout, ",\"%s\"", out_names[j]);
    fprintf(fout, "\n");

    double in_vals[MAX_VARS], out_vals[MAX_VARS];
    size_t row = 0;
    long n_steps = (long)((stop - start) / step + 0.5);
    int rc = 0;
    for (long k = 0; k <= n_steps; k++) {
        double t = start + (double)k * step;
        while (row + 1 < n_rows && rows[(row + 1) * (size_t)n_cols] <= t + 1e-9 * step) row++;
        if (n_in && n_rows) {
            for (int j = 0; j < n_in; j++) in_vals[j] = rows[row * (size_t)n_cols + (size_t)j + 1];
            if (fmi2SetReal(c, in_vr, (size_t)n_in, in_vals) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2SetReal failed at t=%.17g\n", t); rc = 1; break; }
        }
        if (k == 0 && fmi2ExitInitializationMode(c) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2ExitInitializationMode failed\n"); rc = 1; break; }
        if (fmi2GetReal(c, out_vr, (size_t)n_out, out_vals) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2GetReal failed at t=%.17g\n", t); rc = 1; break; }
        fprintf(fout, "%.17g", t);
        for (int j = 0; j < n_out; j++) fprintf(fout, ",%.17g", out_vals[j]);
        fprintf(fout, "\n");
        if (k == n_steps) break;
        if (fmi2DoStep(c, t, step, fmi2True) > fmi2Warning) { fprintf(stderr, "fmi2host: fmi2DoStep failed at t=%.17g\n", t); rc = 1; break; }
    }
    fclose(fout);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    free(rows);
    free(xml);
    return rc;
}
