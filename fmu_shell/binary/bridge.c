/* The Python half of our FMU binary (see bridge.h): compiled against Python.h, linked
 * without libpython; its Python symbols come from the process.
 *
 * Threads. A host may call from any thread (libcosim steps units on a pool of workers). Each
 * call takes the GIL with PyGILState_Ensure and gives it back with PyGILState_Release. A
 * thread Python does not know gets a thread state that is kept for the thread's life (one
 * extra PyGILState_Ensure that is never released): a thread state made and destroyed around
 * every call would make extension modules that cache per-thread state (pybind11, so Exudyn)
 * find a dead one on the next call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bridge.h"

static __thread int pinned;

static PyGILState_STATE enter(void) {
    if (!pinned) {
        if (PyGILState_GetThisThreadState() == NULL) {
            PyGILState_Ensure(); /* the thread's own state, kept */
            PyEval_SaveThread();
        }
        pinned = 1;
    }
    return PyGILState_Ensure();
}

static void leave(PyGILState_STATE g) { PyGILState_Release(g); }

/* the pending Python exception as one line (and cleared) */
static void error_text(char *out, size_t n, const char *what) {
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    const char *tname = type ? ((PyTypeObject *)type)->tp_name : "error";
    PyObject *s = value ? PyObject_Str(value) : NULL;
    const char *msg = s ? PyUnicode_AsUTF8(s) : NULL;
    if (!msg) PyErr_Clear();
    snprintf(out, n, "%s: %s: %s", what, tname, msg ? msg : "(no message)");
    Py_XDECREF(s);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
}

static void log_error(QcbLog log, void *ctx, const char *what) {
    char msg[2048];
    error_text(msg, sizeof msg, what);
    if (log) log(ctx, 3, "logStatusError", msg);
}

/* a method's result: an int status, or (status, [(status, category, message), ...]) */
static int finish(PyObject *r, QcbLog log, void *ctx, const char *what) {
    if (!r) {
        log_error(log, ctx, what);
        return 3;
    }
    int status = 0;
    if (PyLong_Check(r)) {
        status = (int)PyLong_AsLong(r);
    } else if (PyTuple_Check(r) && PyTuple_GET_SIZE(r) == 2) {
        status = (int)PyLong_AsLong(PyTuple_GET_ITEM(r, 0));
        PyObject *logs = PyTuple_GET_ITEM(r, 1);
        Py_ssize_t n = PyList_Check(logs) ? PyList_GET_SIZE(logs) : 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            int st;
            const char *cat, *msg;
            if (!PyArg_ParseTuple(PyList_GET_ITEM(logs, i), "iss", &st, &cat, &msg)) {
                log_error(log, ctx, what);
                status = 3;
                continue;
            }
            if (log) log(ctx, st, cat, msg);
        }
    } else {
        if (log) log(ctx, 3, "logStatusError", "the FMU's Python side returned no status");
        status = 3;
    }
    if (PyErr_Occurred()) {
        log_error(log, ctx, what);
        status = 3;
    }
    Py_DECREF(r);
    return status < 0 || status > 4 ? 3 : status;
}

/* ------------------------------------------------------------------ interpreter */

static int running(void) { return Py_IsInitialized(); }

static int start(const QcbPython *py, char *err, size_t errlen) {
    PyConfig config;
    PyConfig_InitIsolatedConfig(&config); /* no PYTHON* variables, no user site, no argv */
    config.install_signal_handlers = 0;   /* the host's signals stay the host's */
    config.site_import = 1;
    PyStatus st = PyConfig_SetBytesString(&config, &config.home, py->home);
    if (!PyStatus_Exception(st))
        st = PyConfig_SetBytesString(&config, &config.executable, py->executable);
    if (!PyStatus_Exception(st))
        st = PyConfig_SetBytesString(&config, &config.program_name, py->executable);
    if (!PyStatus_Exception(st)) st = Py_InitializeFromConfig(&config);
    PyConfig_Clear(&config);
    if (PyStatus_Exception(st)) {
        snprintf(err, errlen, "Python did not start (home %s): %s%s%s", py->home,
                 st.func ? st.func : "", st.func ? ": " : "", st.err_msg ? st.err_msg : "");
        return -1;
    }
    PyEval_SaveThread(); /* this thread's state stays; the GIL is free for every thread */
    pinned = 1;
    return 0;
}

/* ------------------------------------------------------------------ instances */

typedef struct {
    PyObject *host;      /* fmu_shell.host.SlaveHost */
    PyObject *do_step;   /* the unit's bound do_step: called directly on the hot path */
    PyObject *log_queue; /* the unit's log list: empty after a quiet step */
} Handle;

/* the hot path's references into the unit (again after fmi2Reset: a new unit object) */
static int bind_unit(Handle *h) {
    Py_CLEAR(h->do_step);
    Py_CLEAR(h->log_queue);
    PyObject *slave = PyObject_GetAttrString(h->host, "slave");
    if (!slave) return -1;
    h->do_step = PyObject_GetAttrString(slave, "do_step");
    h->log_queue = PyObject_GetAttrString(slave, "log_queue");
    Py_DECREF(slave);
    if (!h->do_step || !h->log_queue || !PyList_Check(h->log_queue)) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "the unit's log_queue is no list");
        return -1;
    }
    return 0;
}

static char *split_copy(const char *blob, Py_ssize_t len, char ***items, size_t *count) {
    char *copy = malloc((size_t)len + 1);
    memcpy(copy, blob, (size_t)len);
    copy[len] = '\0';
    size_t n = len ? 1 : 0;
    for (Py_ssize_t i = 0; i < len; i++) n += copy[i] == '\0';
    *items = calloc(n ? n : 1, sizeof(char *));
    size_t k = 0;
    if (len) {
        (*items)[k++] = copy;
        for (Py_ssize_t i = 0; i < len; i++)
            if (copy[i] == '\0') (*items)[k++] = copy + i + 1;
    }
    *count = n;
    return copy;
}

static int read_tables(PyObject *host, QcbTables *t) {
    PyObject *r = PyObject_CallMethod(host, "tables", NULL);
    if (!r) return -1;
    const char *p[9];
    Py_ssize_t len[9];
    if (!PyArg_ParseTuple(r, "y#y#y#y#y#y#y#y#y#", &p[0], &len[0], &p[1], &len[1], &p[2],
                          &len[2], &p[3], &len[3], &p[4], &len[4], &p[5], &len[5], &p[6],
                          &len[6], &p[7], &len[7], &p[8], &len[8])) {
        Py_DECREF(r);
        return -1;
    }
    size_t n = (size_t)len[0];
    uint8_t **dst[5] = {&t->type, &t->causality, &t->variability, &t->initial, &t->element};
    for (int i = 0; i < 5; i++) {
        *dst[i] = malloc(n ? n : 1);
        memcpy(*dst[i], p[i], n);
    }
    t->address = calloc(n ? n : 1, sizeof(void *));
    memcpy(t->address, p[5], n * sizeof(void *));
    size_t nnames;
    split_copy(p[6], len[6], &t->name, &nnames);
    split_copy(p[7], len[7], &t->category, &t->ncategory);
    t->ngroup = (size_t)len[8] / (2 * sizeof(uint32_t));
    t->group = malloc(len[8] ? (size_t)len[8] : 1);
    memcpy(t->group, p[8], (size_t)len[8]);
    t->n = n;
    Py_DECREF(r);
    if (nnames != n) {
        PyErr_SetString(PyExc_ValueError, "value tables of different lengths");
        return -1;
    }
    return 0;
}

static void add_site(const char *site) {
    /* site directories recorded at build time, after the host's own (with their .pth) */
    PyObject *mod = PyImport_ImportModule("site");
    if (!mod) {
        PyErr_Clear();
        return;
    }
    char *copy = strdup(site ? site : "");
    for (char *s = strtok(copy, ":"); s; s = strtok(NULL, ":")) {
        PyObject *r = PyObject_CallMethod(mod, "addsitedir", "s", s);
        if (!r) PyErr_Clear();
        Py_XDECREF(r);
    }
    free(copy);
    Py_DECREF(mod);
}

static void *create(const char *resources, const char *module, const char *cls,
                    const char *instance, int visible, const char *site, QcbTables *tables,
                    QcbLog log, void *ctx, char *err, size_t errlen) {
    (void)log;
    (void)ctx;
    PyGILState_STATE g = enter();
    Handle *h = NULL;
    PyObject *host_mod = NULL, *klass = NULL, *host = NULL;
    add_site(site);
    PyObject *sys_path = PySys_GetObject("path"); /* borrowed */
    PyObject *res = PyUnicode_FromString(resources);
    if (sys_path && res && PySequence_Contains(sys_path, res) == 0) PyList_Insert(sys_path, 0, res);
    Py_XDECREF(res);
    host_mod = PyImport_ImportModule("fmu_shell.host");
    if (!host_mod) {
        error_text(err, errlen, "import fmu_shell.host");
        goto done;
    }
    klass = PyObject_CallMethod(host_mod, "load_slave_class", "sss", resources, module, cls);
    if (!klass) {
        error_text(err, errlen, "import of the FMU's module");
        goto done;
    }
    host = PyObject_CallMethod(host_mod, "SlaveHost", "Ossi", klass, instance, resources,
                               visible);
    if (!host) {
        error_text(err, errlen, "creating the FMU's unit");
        goto done;
    }
    if (read_tables(host, tables) != 0) {
        error_text(err, errlen, "reading the FMU's variables");
        goto done;
    }
    h = calloc(1, sizeof *h);
    h->host = host;
    host = NULL;
    if (bind_unit(h) != 0) {
        error_text(err, errlen, "reading the FMU's unit");
        Py_CLEAR(h->host);
        free(h);
        h = NULL;
    }
done:
    Py_XDECREF(host);
    Py_XDECREF(klass);
    Py_XDECREF(host_mod);
    leave(g);
    return h;
}

static int tables(void *vh, QcbTables *t, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int rc = read_tables(h->host, t);
    if (rc == 0) rc = bind_unit(h);
    if (rc != 0) log_error(log, ctx, "reading the FMU's variables");
    leave(g);
    return rc;
}

static int call(void *vh, const char *method, int nargs, const double *args, QcbLog log,
                void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *name = PyUnicode_FromString(method);
    PyObject *r = NULL;
    switch (nargs) {
    case 0: r = PyObject_CallMethodNoArgs(h->host, name); break;
    default: {
        PyObject *a[8];
        a[0] = h->host;
        int k = nargs > 7 ? 7 : nargs;
        for (int i = 0; i < k; i++) a[i + 1] = PyFloat_FromDouble(args[i]);
        r = PyObject_VectorcallMethod(name, a, (size_t)(k + 1) | PY_VECTORCALL_ARGUMENTS_OFFSET,
                                      NULL);
        for (int i = 0; i < k; i++) Py_DECREF(a[i + 1]);
    }
    }
    Py_DECREF(name);
    int status = finish(r, log, ctx, method);
    leave(g);
    return status;
}

/* fmi2DoStep: the unit's do_step(t, h) called directly; a step that returns True and logs
 * nothing is OK without further Python; anything else is judged by SlaveHost.finish_step
 * (or fail_step for an exception), as every other call is */
static int do_step(void *vh, double t, double step, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *a[3] = {NULL, PyFloat_FromDouble(t), PyFloat_FromDouble(step)};
    PyObject *r = PyObject_Vectorcall(h->do_step, a + 1, 2 | PY_VECTORCALL_ARGUMENTS_OFFSET,
                                      NULL);
    Py_DECREF(a[1]);
    Py_DECREF(a[2]);
    int status;
    if (r == Py_True && PyList_GET_SIZE(h->log_queue) == 0) {
        Py_DECREF(r);
        status = 0;
    } else if (r) {
        status = finish(PyObject_CallMethod(h->host, "finish_step", "O", r), log, ctx, "do_step");
        Py_DECREF(r);
    } else {
        PyObject *type, *value, *tb;
        PyErr_Fetch(&type, &value, &tb);
        PyErr_NormalizeException(&type, &value, &tb);
        if (tb) PyException_SetTraceback(value, tb);
        status = finish(PyObject_CallMethod(h->host, "fail_step", "O", value ? value : Py_None),
                        log, ctx, "do_step");
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(tb);
    }
    leave(g);
    return status;
}

static int terminated(void *vh) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *r = PyObject_GetAttrString(h->host, "terminated");
    int t = r ? PyObject_IsTrue(r) == 1 : 0;
    if (!r) PyErr_Clear();
    Py_XDECREF(r);
    leave(g);
    return t;
}

static PyObject *vr_list(const unsigned int *vr, size_t n) {
    PyObject *l = PyList_New((Py_ssize_t)n);
    for (size_t i = 0; i < n; i++) PyList_SET_ITEM(l, i, PyLong_FromUnsignedLong(vr[i]));
    return l;
}

static int get(void *vh, int type, const unsigned int *vr, size_t n, void *values, QcbLog log,
               void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int status = 0;
    PyObject *vrs = vr_list(vr, n);
    PyObject *r = PyObject_CallMethod(h->host, "get", "iO", type, vrs);
    Py_DECREF(vrs);
    if (!r || !PyList_Check(r) || (size_t)PyList_GET_SIZE(r) != n) {
        if (r && !PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "the getter returned the wrong number of values");
        log_error(log, ctx, "get");
        status = 3;
        goto done;
    }
    for (size_t i = 0; i < n && status == 0; i++) {
        PyObject *x = PyList_GET_ITEM(r, i);
        switch (type) {
        case QCB_REAL: ((double *)values)[i] = PyFloat_AsDouble(x); break;
        case QCB_INTEGER: ((int *)values)[i] = (int)PyLong_AsLong(x); break;
        case QCB_BOOLEAN: ((int *)values)[i] = PyObject_IsTrue(x) == 1; break;
        case QCB_STRING: {
            const char *s = PyUnicode_Check(x) ? PyUnicode_AsUTF8(x) : NULL;
            if (!s && !PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "not a str");
            ((char **)values)[i] = s ? strdup(s) : NULL;
            break;
        }
        }
        if (PyErr_Occurred()) {
            log_error(log, ctx, "get");
            status = 3;
        }
    }
done:
    Py_XDECREF(r);
    leave(g);
    return status;
}

static int set(void *vh, int type, const unsigned int *vr, size_t n, const void *values,
               QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *vals = PyList_New((Py_ssize_t)n);
    for (size_t i = 0; i < n; i++) {
        PyObject *x = NULL;
        switch (type) {
        case QCB_REAL: x = PyFloat_FromDouble(((const double *)values)[i]); break;
        case QCB_INTEGER: x = PyLong_FromLong(((const int *)values)[i]); break;
        case QCB_BOOLEAN: x = PyBool_FromLong(((const int *)values)[i]); break;
        case QCB_STRING: {
            const char *s = ((const char *const *)values)[i];
            x = PyUnicode_FromString(s ? s : "");
            break;
        }
        }
        PyList_SET_ITEM(vals, i, x);
    }
    PyObject *vrs = vr_list(vr, n);
    PyObject *r = PyObject_CallMethod(h->host, "set", "iOO", type, vrs, vals);
    Py_DECREF(vrs);
    Py_DECREF(vals);
    int status = finish(r, log, ctx, "set");
    leave(g);
    return status;
}

static void *state_get(void *vh, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *s = PyObject_CallMethod(h->host, "get_state", NULL);
    if (!s) log_error(log, ctx, "fmi2GetFMUstate");
    leave(g);
    return s;
}

static int state_set(void *vh, void *state, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *r = PyObject_CallMethod(h->host, "set_state", "O", (PyObject *)state);
    int status = finish(r, log, ctx, "fmi2SetFMUstate");
    leave(g);
    return status;
}

static void state_free(void *state) {
    if (!state) return;
    PyGILState_STATE g = enter();
    Py_DECREF((PyObject *)state);
    leave(g);
}

static unsigned char *state_serialize(void *vh, void *state, size_t *size, QcbLog log,
                                      void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    unsigned char *out = NULL;
    PyObject *b = PyObject_CallMethod(h->host, "serialize", "O", (PyObject *)state);
    if (b && PyBytes_Check(b)) {
        *size = (size_t)PyBytes_GET_SIZE(b);
        out = malloc(*size ? *size : 1);
        memcpy(out, PyBytes_AS_STRING(b), *size);
    } else {
        log_error(log, ctx, "fmi2SerializeFMUstate");
    }
    Py_XDECREF(b);
    leave(g);
    return out;
}

static void *state_deserialize(void *vh, const unsigned char *data, size_t size, QcbLog log,
                               void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *s = PyObject_CallMethod(h->host, "deserialize", "y#", (const char *)data,
                                      (Py_ssize_t)size);
    if (!s) log_error(log, ctx, "fmi2DeSerializeFMUstate");
    leave(g);
    return s;
}

static void destroy(void *vh) {
    Handle *h = vh;
    if (!h) return;
    PyGILState_STATE g = enter();
    Py_XDECREF(h->do_step);
    Py_XDECREF(h->log_queue);
    Py_XDECREF(h->host);
    leave(g);
    free(h);
}

static const QcbApi API = {
    QCB_ABI, running, start, create, tables, call, do_step, terminated, get, set, state_get,
    state_set,
    state_free, state_serialize, state_deserialize, destroy,
};

__attribute__((visibility("default"))) const QcbApi *qcb_api(void) { return &API; }
