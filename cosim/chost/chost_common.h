/*
 * chost_common.h: what fmi2host.c and fmi3host.c share (not FMI calls): the command line,
 * reading modelDescription.xml's attributes, the variable table, the input CSV (zero-order
 * hold table) and the output CSV's header. The including file defines HOST_NAME ("fmi2host")
 * and, after including, parses its own modelDescription into vars[] (parse_model_description)
 * and makes the FMI calls.
 */
#ifndef CHOST_COMMON_H
#define CHOST_COMMON_H

#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_VARS 4096
#define MAX_LINE 65536

typedef struct {
    char name[256];
    unsigned int vr;
    char causality[32];
    char type[16];
    int array;          /* FMI 3: has <Dimension>, not a scalar; FMI 2: always 0 */
} var_t;

static var_t vars[MAX_VARS];
static int n_vars = 0;

static void die(int code, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, HOST_NAME ": error: ");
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

static var_t *find_var(const char *name) {
    for (int i = 0; i < n_vars; i++)
        if (strcmp(vars[i].name, name) == 0) return &vars[i];
    return NULL;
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

typedef struct {
    const char *dir, *in_path, *out_path;
    const char *dd_path;    /* --directional DD.csv: every output's derivative w.r.t. every input column */
    double step, stop, start;
    char *sets[256];
    int n_sets;
} args_t;

static void parse_args(int argc, char **argv, args_t *a) {
    if (argc < 4) die(2, "usage: " HOST_NAME " FMU_DIR INPUT.csv OUTPUT.csv --step H --stop T [--start T0] [--set NAME=VALUE]... "
                      "[--directional DD.csv]");
    memset(a, 0, sizeof *a);
    a->dir = argv[1]; a->in_path = argv[2]; a->out_path = argv[3];
    for (int i = 4; i < argc; i++) {
        if (!strcmp(argv[i], "--step") && i + 1 < argc) a->step = atof(argv[++i]);
        else if (!strcmp(argv[i], "--stop") && i + 1 < argc) a->stop = atof(argv[++i]);
        else if (!strcmp(argv[i], "--start") && i + 1 < argc) a->start = atof(argv[++i]);
        else if (!strcmp(argv[i], "--set") && i + 1 < argc && a->n_sets < 256) a->sets[a->n_sets++] = argv[++i];
        else if (!strcmp(argv[i], "--directional") && i + 1 < argc) a->dd_path = argv[++i];
        else die(2, "unknown argument %s", argv[i]);
    }
    if (!(a->step > 0)) die(2, "--step must be positive");
    if (!(a->stop > a->start)) die(2, "--stop must be greater than --start");
}

/* the input CSV: its columns (after time) name scalar inputs of `type`; every row kept */
typedef struct {
    int n_cols, n_in;
    unsigned int vr[MAX_VARS];
    double *rows;
    size_t n_rows;
} inputs_t;

static void read_inputs(const char *in_path, const char *type, const char *model_id, inputs_t *in) {
    FILE *fin = fopen(in_path, "r");
    if (!fin) die(2, "%s: cannot be read", in_path);
    static char line[MAX_LINE];
    static char *cells[MAX_VARS];
    if (!fgets(line, sizeof line, fin)) die(2, "%s: empty", in_path);
    in->n_cols = split(line, cells, MAX_VARS);
    in->n_in = in->n_cols - 1;
    for (int j = 0; j < in->n_in; j++) {
        var_t *v = find_var(cells[j + 1]);
        if (!v || strcmp(v->causality, "input") || strcmp(v->type, type) || v->array)
            die(2, "%s: column '%s' is not a scalar %s input of %s", in_path, cells[j + 1], type, model_id);
        in->vr[j] = v->vr;
    }
    /* all rows (small files: the test's and a user's recorded inputs) */
    size_t cap = 1024;
    in->n_rows = 0;
    in->rows = malloc(cap * (size_t)in->n_cols * sizeof(double));
    while (fgets(line, sizeof line, fin)) {
        if (line[0] == '\n' || line[0] == '\r' || line[0] == 0) continue;
        if (in->n_rows == cap) { cap *= 2; in->rows = realloc(in->rows, cap * (size_t)in->n_cols * sizeof(double)); }
        int n = split(line, cells, MAX_VARS);
        if (n != in->n_cols) die(2, "%s: row %zu has %d columns, expected %d", in_path, in->n_rows + 2, n, in->n_cols);
        for (int j = 0; j < in->n_cols; j++) in->rows[in->n_rows * (size_t)in->n_cols + (size_t)j] = atof(cells[j]);
        in->n_rows++;
    }
    fclose(fin);
}

/* the row of the input table that holds at t (zero-order hold), from `row` on */
static size_t input_row(const inputs_t *in, size_t row, double t, double step) {
    while (row + 1 < in->n_rows && in->rows[(row + 1) * (size_t)in->n_cols] <= t + 1e-9 * step) row++;
    return row;
}

/* every scalar output of `type`, in modelDescription order; the output CSV's header */
static int collect_outputs(const char *type, unsigned int *out_vr, const char **out_names) {
    int n_out = 0;
    for (int i = 0; i < n_vars; i++)
        if (!strcmp(vars[i].causality, "output") && !strcmp(vars[i].type, type) && !vars[i].array) {
            out_vr[n_out] = vars[i].vr;
            out_names[n_out++] = vars[i].name;
        }
    return n_out;
}

/* --directional: the derivatives' CSV, columns "time" and d<output>/d<input> (input by input) */
static FILE *open_directional(const char *dd_path, const char **out_names, int n_out, const inputs_t *in) {
    FILE *f = fopen(dd_path, "w");
    if (!f) die(2, "%s: cannot be written", dd_path);
    fprintf(f, "time");
    for (int j = 0; j < in->n_in; j++)
        for (int i = 0; i < n_out; i++) {
            const char *name = "?";
            for (int k = 0; k < n_vars; k++) if (vars[k].vr == in->vr[j] && !strcmp(vars[k].causality, "input")) name = vars[k].name;
            fprintf(f, ",d%s/d%s", out_names[i], name);
        }
    fprintf(f, "\n");
    return f;
}

static FILE *open_output(const char *out_path, const char **out_names, int n_out) {
    FILE *fout = fopen(out_path, "w");
    if (!fout) die(2, "%s: cannot be written", out_path);
    fprintf(fout, "\"time\"");
    for (int j = 0; j < n_out; j++) fprintf(fout, ",\"%s\"", out_names[j]);
    fprintf(fout, "\n");
    return fout;
}

static void write_row(FILE *fout, double t, const double *vals, int n) {
    fprintf(fout, "%.17g", t);
    for (int j = 0; j < n; j++) fprintf(fout, ",%.17g", vals[j]);
    fprintf(fout, "\n");
}

/* NAME=VALUE of a --set, split in place; the variable (a usage error if there is none) */
static var_t *set_target(char *set, const char *model_id, char **value) {
    char *eq = strchr(set, '=');
    if (!eq) die(2, "--set %s: expected NAME=VALUE", set);
    *eq = 0;
    *value = eq + 1;
    var_t *v = find_var(set);
    if (!v) die(2, "--set: %s has no variable %s", model_id, set);
    return v;
}

#define LOAD(name) \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) die(2, "the binary has no %s", #name)

#endif
