/*
 * legsea_pyshim_slaves.h: the Python slave behind each FMI instance, for the directional
 * derivatives pythonfmu 0.7's and pythonfmu3 0.3.4's binaries do not give (docs/interop.md,
 * "Directional derivatives of our FMUs"). Shared by legsea_pyshim.c (FMI 2.0) and
 * legsea_pyshim3.c (FMI 3.0); include after legsea_pyshim_core.h.
 *
 *   slaves_claim(instance, name, env, logger)
 *       right after pythonfmu's Instantiate (or Reset: it constructs a new Python object) returned
 *       `instance`: take the GIL, ask legsea_fmi.claim_constructed() (the module in sys.modules: the
 *       shim imports nothing) for the slave constructed last
 *       in this thread and remember it (a strong reference) with the host's logger; no slave (not
 *       one of ours, or an older legsea_fmi without the registry): nothing remembered;
 *   slaves_directional(instance, unknowns, nu, knowns, nk, seed, out, &e)
 *       -1 no slave remembered (the caller forwards to pythonfmu's library); 0 out filled; 1 error,
 *       the message logged through the remembered logger (e: the entry, for the front end's logger);
 *   slaves_reclaim(instance)
 *       after pythonfmu's Reset: the new slave, with the entry's name and logger;
 *   slaves_drop(instance)
 *       at FreeInstance, before pythonfmu's: forget the entry and release the reference.
 *
 * The Python C API is resolved with dlsym (the shim includes no Python.h: it is built with the
 * machine's C compiler against the FMI headers only): in a Python host it is in the process, in
 * another host legsea_pyshim_core.h loaded libpython with global symbols. Only functions are
 * called (no macros, no struct layouts): Py_IncRef / Py_DecRef, PyList_Size and so on.
 */
#ifndef LEGSEA_PYSHIM_SLAVES_H
#define LEGSEA_PYSHIM_SLAVES_H

#include <sys/types.h>

typedef struct _object PyObject;     /* opaque */

static struct {
    int (*IsInitialized)(void);
    int (*Ensure)(void);             /* PyGILState_STATE is an enum */
    void (*Release)(int);
    PyObject *(*ModuleDict)(void);   /* sys.modules, borrowed */
    PyObject *(*DictGetItemString)(PyObject *, const char *);   /* borrowed */
    PyObject *(*CallMethod)(PyObject *, const char *, const char *, ...);
    PyObject *(*ListNew)(ssize_t);
    int (*ListSetItem)(PyObject *, ssize_t, PyObject *);
    ssize_t (*ListSize)(PyObject *);
    PyObject *(*ListGetItem)(PyObject *, ssize_t);
    PyObject *(*FromUnsignedLong)(unsigned long);
    PyObject *(*FromDouble)(double);
    double (*AsDouble)(PyObject *);
    const char *(*AsUTF8)(PyObject *);
    PyObject *(*ErrOccurred)(void);
    void (*ErrClear)(void);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    PyObject *(*Str)(PyObject *);
    void (*IncRef)(PyObject *);
    void (*DecRef)(PyObject *);
    PyObject *None;
    int ok;
} py;
static pthread_once_t py_once = PTHREAD_ONCE_INIT;

static void py_resolve(void) {
    int n = 0;
#define LEGSEA_PY(field, sym) n += (py.field = (__typeof__(py.field))dlsym(RTLD_DEFAULT, sym)) != NULL;
    LEGSEA_PY(IsInitialized, "Py_IsInitialized") LEGSEA_PY(Ensure, "PyGILState_Ensure")
    LEGSEA_PY(Release, "PyGILState_Release") LEGSEA_PY(ModuleDict, "PyImport_GetModuleDict")
    LEGSEA_PY(DictGetItemString, "PyDict_GetItemString")
    LEGSEA_PY(CallMethod, "PyObject_CallMethod") LEGSEA_PY(ListNew, "PyList_New")
    LEGSEA_PY(ListSetItem, "PyList_SetItem") LEGSEA_PY(ListSize, "PyList_Size")
    LEGSEA_PY(ListGetItem, "PyList_GetItem") LEGSEA_PY(FromUnsignedLong, "PyLong_FromUnsignedLong")
    LEGSEA_PY(FromDouble, "PyFloat_FromDouble") LEGSEA_PY(AsDouble, "PyFloat_AsDouble")
    LEGSEA_PY(AsUTF8, "PyUnicode_AsUTF8") LEGSEA_PY(ErrOccurred, "PyErr_Occurred")
    LEGSEA_PY(ErrClear, "PyErr_Clear") LEGSEA_PY(ErrFetch, "PyErr_Fetch") LEGSEA_PY(Str, "PyObject_Str")
    LEGSEA_PY(IncRef, "Py_IncRef") LEGSEA_PY(DecRef, "Py_DecRef") LEGSEA_PY(None, "_Py_NoneStruct")
#undef LEGSEA_PY
    py.ok = n == 21;
}

/* the Python C API, once Python runs (pythonfmu's library initializes it in a non-Python host) */
static int py_ready(void) {
    pthread_once(&py_once, py_resolve);
    return py.ok && py.IsInitialized();
}

typedef struct slave_entry {
    void *instance;
    PyObject *slave;
    char name[256];                  /* the instance name, for the log line */
    void *env;                       /* the host's environment pointer and logger (FMI 2: componentEnvironment */
    void (*logger)(void);            /* and fmi2CallbackLogger; FMI 3: instanceEnvironment and logMessage) */
    struct slave_entry *next;
} slave_entry;

static slave_entry *slaves = NULL;
static pthread_mutex_t slaves_lock = PTHREAD_MUTEX_INITIALIZER;

/* with the GIL: the entry's slave, a new reference, and a copy of the entry's logger fields */
static PyObject *slaves_find(void *instance, slave_entry *copy) {
    PyObject *s = NULL;
    pthread_mutex_lock(&slaves_lock);
    for (slave_entry *e = slaves; e; e = e->next)
        if (e->instance == instance) { s = e->slave; py.IncRef(s); *copy = *e; break; }
    pthread_mutex_unlock(&slaves_lock);
    return s;
}

/* 1 and a copy of the entry (its slave pointer borrowed, not to be used) if `instance` has one */
static inline int slaves_known(void *instance, slave_entry *copy) {
    int found = 0;
    pthread_mutex_lock(&slaves_lock);
    for (slave_entry *e = slaves; e; e = e->next)
        if (e->instance == instance) { *copy = *e; found = 1; break; }
    pthread_mutex_unlock(&slaves_lock);
    return found;
}

/* unlinked entry of `instance`, or NULL */
static slave_entry *slaves_unlink(void *instance) {
    slave_entry *found = NULL;
    pthread_mutex_lock(&slaves_lock);
    for (slave_entry **p = &slaves; *p; p = &(*p)->next)
        if ((*p)->instance == instance) { found = *p; *p = found->next; break; }
    pthread_mutex_unlock(&slaves_lock);
    return found;
}

/* legsea_fmi.claim_constructed() with the GIL held: a new reference, or NULL. legsea_fmi as the
 * slaves imported it (sys.modules), never imported here: the first FMU's slave module must be the
 * one that imports it, from its own resources/ (legsea_fmi's docstring) */
static PyObject *claim_constructed(void) {
    PyObject *modules = py.ModuleDict();
    PyObject *mod = modules ? py.DictGetItemString(modules, "legsea_fmi") : NULL;
    if (mod) py.IncRef(mod);
    PyObject *s = mod ? py.CallMethod(mod, "claim_constructed", NULL) : NULL;
    if (mod) py.DecRef(mod);
    if (!s) py.ErrClear();
    else if (s == py.None) { py.DecRef(s); s = NULL; }
    return s;
}

/* before pythonfmu's Instantiate: forget a slave constructed but not claimed (not by an FMI call) */
static void slaves_forget_unclaimed(void) {
    if (!py_ready()) return;
    int g = py.Ensure();
    PyObject *s = claim_constructed();
    if (s) py.DecRef(s);
    py.Release(g);
}

static void slaves_claim(void *instance, const char *name, void *env, void (*logger)(void)) {
    if (!instance || !py_ready()) return;
    int g = py.Ensure();
    PyObject *s = claim_constructed();
    slave_entry *old = slaves_unlink(instance);      /* Reset: the same instance, a new slave */
    if (old) { py.DecRef(old->slave); free(old); }
    slave_entry *e = s ? calloc(1, sizeof *e) : NULL;
    if (e) {
        e->instance = instance;
        e->slave = s;
        snprintf(e->name, sizeof e->name, "%s", name ? name : "");
        e->env = env;
        e->logger = logger;
        pthread_mutex_lock(&slaves_lock);
        e->next = slaves;
        slaves = e;
        pthread_mutex_unlock(&slaves_lock);
    } else if (s) {
        py.DecRef(s);
    }
    py.Release(g);
}

/* after pythonfmu's Reset of `instance`: its new slave, with the name and logger of the old entry */
static void slaves_reclaim(void *instance) {
    slave_entry *old = slaves_unlink(instance);
    if (!old) return;
    slaves_claim(instance, old->name, old->env, old->logger);
    if (py_ready()) {
        int g = py.Ensure();
        py.DecRef(old->slave);
        py.Release(g);
    }
    free(old);
}

static void slaves_drop(void *instance) {
    slave_entry *e = slaves_unlink(instance);
    if (!e) return;
    if (py_ready()) {
        int g = py.Ensure();
        py.DecRef(e->slave);
        py.Release(g);
    }
    free(e);
}

static PyObject *list_of_vrs(const unsigned int *v, size_t n) {
    PyObject *l = py.ListNew((ssize_t)n);
    for (size_t i = 0; l && i < n; i++) py.ListSetItem(l, (ssize_t)i, py.FromUnsignedLong(v[i]));
    return l;
}

static PyObject *list_of_doubles(const double *v, size_t n) {
    PyObject *l = py.ListNew((ssize_t)n);
    for (size_t i = 0; l && i < n; i++) py.ListSetItem(l, (ssize_t)i, py.FromDouble(v[i]));
    return l;
}

/* the str of the pending Python exception, cleared, into msg */
static void py_error_text(char *msg, size_t size, const char *what) {
    PyObject *t = NULL, *v = NULL, *tb = NULL;
    py.ErrFetch(&t, &v, &tb);
    PyObject *s = v ? py.Str(v) : NULL;
    const char *text = s ? py.AsUTF8(s) : NULL;
    snprintf(msg, size, "%s: %s", what, text ? text : "(no message)");
    if (s) py.DecRef(s);
    if (t) py.DecRef(t);
    if (v) py.DecRef(v);
    if (tb) py.DecRef(tb);
    py.ErrClear();
}

/* the slave's legsea_directional_derivative(unknowns, knowns, seed): a list (out) or a str (msg) */
static int slaves_directional(void *instance, const unsigned int *unknowns, size_t nu, const unsigned int *knowns,
                              size_t nk, const double *seed, double *out, slave_entry *e, char *msg, size_t size) {
    if (!py_ready()) return -1;
    int g = py.Ensure();
    PyObject *s = slaves_find(instance, e);
    if (!s) { py.Release(g); return -1; }
    int rc = 1;
    PyObject *U = list_of_vrs(unknowns, nu), *K = list_of_vrs(knowns, nk), *S = list_of_doubles(seed, nk);
    PyObject *r = (U && K && S) ? py.CallMethod(s, "legsea_directional_derivative", "(OOO)", U, K, S) : NULL;
    if (!r) {
        py_error_text(msg, size, "legsea_pyshim: the slave's legsea_directional_derivative raised");
    } else {
        const char *text = py.AsUTF8(r);
        if (text) {
            snprintf(msg, size, "%s", text);
        } else {
            py.ErrClear();
            ssize_t n = py.ListSize(r);
            if (n != (ssize_t)nu) {
                py.ErrClear();
                snprintf(msg, size, "%s: legsea_pyshim: the slave gave %zd derivatives for %zu unknowns", e->name, n, nu);
            } else {
                for (size_t i = 0; i < nu; i++) out[i] = py.AsDouble(py.ListGetItem(r, (ssize_t)i));
                if (py.ErrOccurred()) py_error_text(msg, size, "legsea_pyshim: a derivative is not a float");
                else rc = 0;
            }
        }
        py.DecRef(r);
    }
    if (U) py.DecRef(U);
    if (K) py.DecRef(K);
    if (S) py.DecRef(S);
    py.DecRef(s);
    py.Release(g);
    return rc;
}

#endif
