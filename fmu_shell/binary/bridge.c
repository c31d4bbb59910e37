/* The Python half of our FMU binary (see bridge.h): compiled against Python.h, linked
 * without libpython; its Python symbols come from the process.
 *
 * Failures. Every Python C-API call that can fail is checked; a failure (a Python exception,
 * or memory) ends the call with QCI_STATUS_ERROR (or NULL) and one log line naming the FMI
 * function, what the bridge was doing and the exception, after everything the call took is
 * given back. Allocations go through the allocator MODEL.so lends (QcbHost); in test builds
 * its fail_point makes any one of the fallible Python calls below fail as if memory were
 * short (PYNEW / PYINT), so a test can walk every failure path.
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

#define ERROR QCI_STATUS_ERROR

static const QcbHost *host; /* set once by init, before any other call */
static __thread int pinned;

/* a fallible Python call that fails here when the test hook says so */
static int inject(void) { return host->fail_point && host->fail_point(); }
#define PYNEW(expr) (inject() ? (PyErr_NoMemory(), (PyObject *)NULL) : (expr))
#define PYINT(expr) (inject() ? (PyErr_NoMemory(), -1) : (expr))

/* memory from the host's allocator, with a MemoryError when there is none */
static void *b_alloc(size_t n) {
    void *p = host->alloc(n);
    if (!p) PyErr_NoMemory();
    return p;
}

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

/* the pending Python exception as one line "what: Type: message" (and cleared) */
static void error_text(char *out, size_t n, const char *what) {
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    if (!type) {
        snprintf(out, n, "%s: failed without a Python exception", what);
        return;
    }
    PyErr_NormalizeException(&type, &value, &tb);
    const char *tname = type && PyType_Check(type) ? ((PyTypeObject *)type)->tp_name : "error";
    PyObject *s = value ? PyObject_Str(value) : NULL;
    const char *msg = s ? PyUnicode_AsUTF8(s) : NULL;
    if (!msg) PyErr_Clear();
    if (msg && *msg) snprintf(out, n, "%s: %s: %s", what, tname, msg);
    else snprintf(out, n, "%s: %s", what, tname);
    Py_XDECREF(s);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
}

static void log_error(QcbLog log, void *ctx, const char *what) {
    char msg[2048];
    error_text(msg, sizeof msg, what);
    if (log) log(ctx, ERROR, "logStatusError", msg);
}

static void log_line(QcbLog log, void *ctx, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void log_line(QcbLog log, void *ctx, const char *fmt, ...) {
    char msg[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (log) log(ctx, ERROR, "logStatusError", msg);
}

/* a str as UTF-8 (NULL with an exception: not a str, or not encodable) */
static const char *utf8(PyObject *o) {
    if (!PyUnicode_Check(o)) {
        PyErr_Format(PyExc_TypeError, "a %.80s where a str was expected", Py_TYPE(o)->tp_name);
        return NULL;
    }
    return PyUnicode_AsUTF8AndSize(o, NULL);
}

/* a status from Python (an int 0..4) */
static int status_of(PyObject *o, int *status) {
    long s = PyLong_AsLong(o);
    if (s == -1 && PyErr_Occurred()) return -1;
    if (s < QCI_STATUS_OK || s > QCI_STATUS_FATAL) {
        PyErr_Format(PyExc_ValueError, "status %ld is no FMI status (0..4)", s);
        return -1;
    }
    *status = (int)s;
    return 0;
}

/* the messages a call logged: a list of (status, category, message) */
static int forward_logs(PyObject *logs, QcbLog log, void *ctx) {
    if (!PyList_Check(logs)) {
        PyErr_SetString(PyExc_TypeError, "the logs of a call are no list");
        return -1;
    }
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(logs); i++) {
        PyObject *m = PyList_GET_ITEM(logs, i);
        int st;
        const char *cat, *msg;
        if (!PyTuple_Check(m) || PyTuple_GET_SIZE(m) != 3) {
            PyErr_SetString(PyExc_TypeError, "a logged message is no (status, category, "
                            "message) tuple");
            return -1;
        }
        if (status_of(PyTuple_GET_ITEM(m, 0), &st) != 0
            || !(cat = utf8(PyTuple_GET_ITEM(m, 1))) || !(msg = utf8(PyTuple_GET_ITEM(m, 2))))
            return -1;
        if (log) log(ctx, st, cat, msg);
    }
    return 0;
}

/* a method's result (a new reference, or NULL after an exception): an int status, or
 * (status, [(status, category, message), ...]); the status */
static int finish(PyObject *r, const char *fn, QcbLog log, void *ctx) {
    if (!r) {
        log_error(log, ctx, fn);
        return ERROR;
    }
    int status = ERROR;
    int ok;
    if (PyLong_Check(r)) {
        ok = status_of(r, &status) == 0;
    } else if (PyTuple_Check(r) && PyTuple_GET_SIZE(r) == 2) {
        ok = status_of(PyTuple_GET_ITEM(r, 0), &status) == 0
             && forward_logs(PyTuple_GET_ITEM(r, 1), log, ctx) == 0;
    } else {
        PyErr_Format(PyExc_TypeError, "the FMU's Python side returned a %.80s, not a status",
                     Py_TYPE(r)->tp_name);
        ok = 0;
    }
    Py_DECREF(r);
    if (!ok) {
        log_error(log, ctx, fn);
        return ERROR;
    }
    return status;
}

/* ------------------------------------------------------------------ interpreter */

static int init(const QcbHost *h, char *err, size_t errlen) {
    if (!h || h->version != QCI_VERSION || h->size != sizeof(QcbHost) || !h->alloc
        || !h->release) {
        snprintf(err, errlen, "MODEL.so lends the bridge an allocator of interface version %u "
                 "(%u bytes); the bridge speaks version %d (%zu bytes)", h ? h->version : 0u,
                 h ? h->size : 0u, QCI_VERSION, sizeof(QcbHost));
        return -1;
    }
    host = h;
    return 0;
}

static int running(void) { return Py_IsInitialized(); }

/* the ':'-separated dirs of list appended to config's module search path */
static PyStatus search_path(PyConfig *config, const char *list) {
    PyStatus st = PyStatus_Ok();
    for (const char *p = list; !PyStatus_Exception(st);) {
        const char *end = strchr(p, ':');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        if (len) {
            char *dir = host->alloc(len + 1);
            if (!dir) return PyStatus_NoMemory();
            memcpy(dir, p, len);
            dir[len] = '\0';
            wchar_t *w = Py_DecodeLocale(dir, NULL); /* usable before Python runs */
            host->release(dir);
            if (!w) return PyStatus_NoMemory();
            st = PyWideStringList_Append(&config->module_search_paths, w);
            PyMem_RawFree(w);
        }
        if (!end) break;
        p = end + 1;
    }
    return st;
}

static int start(const QcbPython *py, char *err, size_t errlen) {
    PyConfig config;
    PyConfig_InitIsolatedConfig(&config); /* no PYTHON* variables, no user site, no argv */
    config.install_signal_handlers = 0;   /* the host's signals stay the host's */
    int bundled = py->path && *py->path;  /* the FMU's own runtime, nothing of the machine */
    config.site_import = !bundled;
    PyStatus st = PyConfig_SetBytesString(&config, &config.home, py->home);
    if (!PyStatus_Exception(st))
        st = PyConfig_SetBytesString(&config, &config.executable, py->executable);
    if (!PyStatus_Exception(st))
        st = PyConfig_SetBytesString(&config, &config.program_name, py->executable);
    if (bundled && !PyStatus_Exception(st)) {
        config.write_bytecode = 0; /* nothing written into the FMU's folder */
        config.user_site_directory = 0;
        config.use_environment = 0;
        config.module_search_paths_set = 1;
        st = search_path(&config, py->path);
        if (!PyStatus_Exception(st))
            st = PyConfig_SetBytesString(&config, &config.base_executable, py->executable);
        const char *prefix = py->home;
        wchar_t **fields[] = {&config.prefix, &config.exec_prefix, &config.base_prefix,
                              &config.base_exec_prefix};
        for (size_t i = 0; i < sizeof fields / sizeof *fields && !PyStatus_Exception(st); i++)
            st = PyConfig_SetBytesString(&config, fields[i], prefix);
    }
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

/* ------------------------------------------------------------------ value tables */

typedef struct {
    PyObject *host;      /* fmu_shell.host.SlaveHost */
    PyObject *do_step;   /* the unit's bound do_step: called directly on the hot path */
    PyObject *log_queue; /* the unit's log list: empty after a quiet step */
} Handle;

static void release_tables(QcbTables *t) { qcb_tables_free(t, host->release); }

/* the same with a Python exception pending: kept aside while the host's allocator runs */
static void release_tables_in_error(QcbTables *t) {
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    release_tables(t);
    PyErr_Restore(type, value, tb);
}

/* a block of NUL-ended strings: a copy and its index (count items, every one NUL-ended) */
static int split(const char *blob, Py_ssize_t len, const char *what, char **block,
                 char ***items, size_t *count) {
    size_t n = 0;
    for (Py_ssize_t i = 0; i < len; i++) n += blob[i] == '\0';
    if (len > 0 && blob[len - 1] != '\0') {
        PyErr_Format(PyExc_ValueError, "the %s do not end with a NUL byte", what);
        return -1;
    }
    if (!(*block = b_alloc((size_t)len)) || !(*items = b_alloc((n ? n : 1) * sizeof(char *))))
        return -1;
    if (len) memcpy(*block, blob, (size_t)len);
    size_t k = 0;
    for (Py_ssize_t i = 0; i < len; i++)
        if (i == 0 || (*block)[i - 1] == '\0') (*items)[k++] = *block + i;
    *count = n;
    return 0;
}

static const uint8_t ELEMENT_SIZE[QCI_ELEM_COUNT] = {0, 8, 8, 1, 4};

/* one scalar record held to qc_interface.h: 0, or -1 with a ValueError naming it */
static int check_scalar(const QciScalar *s, size_t k, const char *name) {
    const char *why = NULL;
    if (s->type >= QCI_TYPE_COUNT) why = "type";
    else if (s->causality >= QCI_CAUSALITY_COUNT) why = "causality";
    else if (s->variability >= QCI_VARIABILITY_COUNT) why = "variability";
    else if (s->initial >= QCI_INITIAL_COUNT) why = "initial";
    else if (s->element >= QCI_ELEM_COUNT) why = "element type";
    else if ((s->flags & ~QCI_FLAG_KNOWN) || s->reserved[0] || s->reserved[1]) why = "flags";
    if (why) {
        PyErr_Format(PyExc_ValueError, "scalar %zu (%s): its %s code is none of the Python/C "
                     "interface's (version %d)", k, name, why, QCI_VERSION);
        return -1;
    }
    static const uint8_t ELEMENTS_OF[QCI_TYPE_COUNT] = {
        1u << QCI_ELEM_F64, (1u << QCI_ELEM_I64) | (1u << QCI_ELEM_I32), 1u << QCI_ELEM_BOOL, 0};
    if (s->element == QCI_ELEM_NONE) {
        if (s->address || s->flags) why = "has an address or flags but no element type";
    } else if (!(ELEMENTS_OF[s->type] & (1u << s->element))) {
        why = "has an element type its variable type cannot have";
    } else if (!s->address || s->address % ELEMENT_SIZE[s->element]) {
        why = "has an element type but no (aligned) address";
    }
    if (why) {
        PyErr_Format(PyExc_ValueError, "scalar %zu (%s) %s", k, name, why);
        return -1;
    }
    return 0;
}

/* the FMI 3.0 variables cover the scalars 0..n-1 in order, each of one type */
static int check_groups(const QcbTables *t) {
    size_t next = 0;
    for (size_t j = 0; j < t->ngroup; j++) {
        QciGroup g = t->group[j];
        if (g.first != next || g.count == 0 || g.count > t->n - next) {
            PyErr_Format(PyExc_ValueError, "FMI 3.0 variable %zu (scalars %u, %u of them) "
                         "does not follow scalar %zu of %zu", j, g.first, g.count, next, t->n);
            return -1;
        }
        for (size_t k = g.first + 1; k < (size_t)g.first + g.count; k++)
            if (t->scalar[k].type != t->scalar[g.first].type) {
                PyErr_Format(PyExc_ValueError, "FMI 3.0 variable %zu mixes types", j);
                return -1;
            }
        next += g.count;
    }
    if (next != t->n) {
        PyErr_Format(PyExc_ValueError, "the FMI 3.0 variables cover %zu of %zu scalars", next,
                     t->n);
        return -1;
    }
    return 0;
}

/* SlaveHost.tables() read into t and checked: 0, or -1 with an exception (t released) */
static int read_tables(PyObject *obj, QcbTables *t) {
    memset(t, 0, sizeof *t);
    PyObject *r = PYNEW(PyObject_CallMethod(obj, "tables", NULL));
    if (!r) return -1;
    char *p[4];
    Py_ssize_t len[4];
    if (!PyTuple_Check(r) || PyTuple_GET_SIZE(r) != 5) {
        PyErr_SetString(PyExc_TypeError, "SlaveHost.tables() returned no (version, scalars, "
                        "names, categories, groups)");
        goto fail;
    }
    long version = PyLong_AsLong(PyTuple_GET_ITEM(r, 0));
    if (version == -1 && PyErr_Occurred()) goto fail;
    if (version != QCI_VERSION) {
        PyErr_Format(PyExc_ValueError, "the value tables are of Python/C interface version "
                     "%ld; this binary reads version %d", version, QCI_VERSION);
        goto fail;
    }
    for (int i = 0; i < 4; i++)
        if (PyBytes_AsStringAndSize(PyTuple_GET_ITEM(r, i + 1), &p[i], &len[i]) != 0) goto fail;
    if (len[0] % QCI_SCALAR_SIZE || len[3] % QCI_GROUP_SIZE) {
        PyErr_Format(PyExc_ValueError, "value tables of %zd bytes of scalars and %zd of groups: "
                     "not whole records of %d and %d bytes", len[0], len[3], QCI_SCALAR_SIZE,
                     QCI_GROUP_SIZE);
        goto fail;
    }
    t->n = (size_t)len[0] / QCI_SCALAR_SIZE;
    t->ngroup = (size_t)len[3] / QCI_GROUP_SIZE;
    if (t->n >= UINT32_MAX || t->ngroup > t->n) {
        PyErr_Format(PyExc_ValueError, "%zu scalars in %zu FMI 3.0 variables", t->n, t->ngroup);
        goto fail;
    }
    size_t nnames;
    if (split(p[1], len[1], "variable names", &t->name_block, &t->name, &nnames) != 0
        || split(p[2], len[2], "log categories", &t->category_block, &t->category,
                 &t->ncategory) != 0)
        goto fail;
    if (nnames != t->n) {
        PyErr_Format(PyExc_ValueError, "%zu variable names for %zu scalars", nnames, t->n);
        goto fail;
    }
    if (!(t->scalar = b_alloc(t->n * sizeof(QciScalar) + 1))
        || !(t->group = b_alloc(t->ngroup * sizeof(QciGroup) + 1)))
        goto fail;
    if (t->n) memcpy(t->scalar, p[0], t->n * sizeof(QciScalar));
    if (t->ngroup) memcpy(t->group, p[3], t->ngroup * sizeof(QciGroup));
    for (size_t k = 0; k < t->n; k++)
        if (check_scalar(&t->scalar[k], k, t->name[k]) != 0) goto fail;
    if (check_groups(t) != 0) goto fail;
    Py_DECREF(r);
    return 0;
fail:
    Py_DECREF(r);
    release_tables_in_error(t);
    return -1;
}

/* the hot path's references into the unit (again after a reset: a new unit object) */
static int bind_unit(Handle *h) {
    Py_CLEAR(h->do_step);
    Py_CLEAR(h->log_queue);
    PyObject *slave = PYNEW(PyObject_GetAttrString(h->host, "slave"));
    if (!slave) return -1;
    h->do_step = PYNEW(PyObject_GetAttrString(slave, "do_step"));
    h->log_queue = h->do_step ? PYNEW(PyObject_GetAttrString(slave, "log_queue")) : NULL;
    Py_DECREF(slave);
    if (!h->do_step || !h->log_queue) return -1;
    if (!PyList_Check(h->log_queue)) {
        PyErr_SetString(PyExc_TypeError, "the unit's log_queue is no list");
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ instances */

/* site directories recorded at build time, after the host's own (with their .pth files);
 * one already on sys.path is left alone (its .pth files ran when it was added) */
static int add_site(const char *site) {
    if (!site || !*site) return 0;
    PyObject *path = PySys_GetObject("path"); /* borrowed */
    if (!path || !PyList_Check(path)) {
        PyErr_SetString(PyExc_RuntimeError, "sys.path is no list");
        return -1;
    }
    PyObject *mod = NULL;
    int rc = 0;
    for (const char *p = site; rc == 0;) {
        const char *end = strchr(p, ':');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        if (len) {
            PyObject *dir = PYNEW(PyUnicode_DecodeFSDefaultAndSize(p, (Py_ssize_t)len));
            int has = dir ? PYINT(PySequence_Contains(path, dir)) : -1;
            if (has == 0 && !mod) mod = PYNEW(PyImport_ImportModule("site"));
            PyObject *r = has == 0 && mod ? PYNEW(PyObject_CallMethod(mod, "addsitedir", "O", dir))
                                          : NULL;
            if (has < 0 || (has == 0 && !r)) rc = -1;
            Py_XDECREF(r);
            Py_XDECREF(dir);
        }
        if (!end) break;
        p = end + 1;
    }
    Py_XDECREF(mod);
    return rc;
}

/* resources/ first on sys.path (once) */
static int put_first(PyObject *dir) {
    PyObject *path = PySys_GetObject("path"); /* borrowed */
    if (!path || !PyList_Check(path)) {
        PyErr_SetString(PyExc_RuntimeError, "sys.path is no list");
        return -1;
    }
    int has = PYINT(PySequence_Contains(path, dir));
    if (has < 0) return -1;
    return has ? 0 : PYINT(PyList_Insert(path, 0, dir));
}

/* a module: the one in sys.modules (PyImport_ImportModule, from a C thread without a Python
 * frame, leaves a block behind on every call), else imported */
static PyObject *import(const char *name) {
    PyObject *key = PYNEW(PyUnicode_FromString(name));
    if (!key) return NULL;
    PyObject *mod = PyImport_GetModule(key);
    Py_DECREF(key);
    if (mod || PyErr_Occurred()) return mod;
    return PYNEW(PyImport_ImportModule(name));
}

/* The FMU's package forgotten (it and every module under it) when the process holds it from
 * a folder that is gone: an earlier extraction of the same build, e.g. the temporary folder
 * FMPy's simulate_fmu removes. Its modules are then imported again from this instance's
 * resources/, first on sys.path; left alone, a module of the package not yet imported would
 * be looked for in the removed folder. */
static const char FORGET_STALE[] =
    "import os, sys\n"
    "held = getattr(sys.modules.get(package), '__path__', None)\n"
    "if held is not None and not any(os.path.isdir(p) for p in held):\n"
    "    for key in [k for k in sys.modules if k == package or k.startswith(package + '.')]:\n"
    "        del sys.modules[key]\n";

static int forget_stale(const char *package) {
    PyObject *globals = PYNEW(PyDict_New()), *name = NULL, *r = NULL;
    if (globals && (name = PYNEW(PyUnicode_FromString(package)))
        && PYINT(PyDict_SetItemString(globals, "package", name)) == 0)
        r = PYNEW(PyRun_String(FORGET_STALE, Py_file_input, globals, globals));
    Py_XDECREF(r);
    Py_XDECREF(name);
    Py_XDECREF(globals);
    return r ? 0 : -1;
}

/* fmu_shell.host holds the layout this bridge was compiled with against its own */
static int check_interface(PyObject *mod) {
    PyObject *fn = PYNEW(PyObject_GetAttrString(mod, "check_interface"));
    if (!fn) {
        if (PyErr_ExceptionMatches(PyExc_AttributeError)) {
            PyErr_Clear();
            PyErr_Format(PyExc_ImportError, "fmu_shell.host has no check_interface: an "
                         "fmu_shell older than Python/C interface version 3; this binary "
                         "(MODEL_python.so) speaks version %d", QCI_VERSION);
        }
        return -1;
    }
#define FIELD(T, f) #f, offsetof(T, f), sizeof(((T *)0)->f)
    PyObject *layout = PYNEW(Py_BuildValue(
        "{s:(n((snn)(snn)(snn)(snn)(snn)(snn)(snn)(snn))),s:(n((snn)(snn)))}", "QciScalar",
        sizeof(QciScalar), FIELD(QciScalar, address), FIELD(QciScalar, type),
        FIELD(QciScalar, causality), FIELD(QciScalar, variability), FIELD(QciScalar, initial),
        FIELD(QciScalar, element), FIELD(QciScalar, flags), FIELD(QciScalar, reserved),
        "QciGroup", sizeof(QciGroup), FIELD(QciGroup, first), FIELD(QciGroup, count)));
#undef FIELD
    PyObject *r = layout ? PYNEW(PyObject_CallFunction(fn, "iO", QCI_VERSION, layout)) : NULL;
    Py_DECREF(fn);
    Py_XDECREF(layout);
    Py_XDECREF(r);
    return r ? 0 : -1;
}

/* the FMU's own package: what resources/slavemodule.txt names before the first '.'
 * ("quadcosim_<12 hex>.plant_fmu": the builder gives each build's project code a package name
 * of its own, cosim/export/isolate.py); its fmu_shell.host is the one this FMU imports.
 * 0 with package filled, or -1 with a Python ImportError saying what is wrong */
static int own_package(const char *module, char *package, size_t n) {
    const char *dot = strchr(module, '.');
    size_t len = dot ? (size_t)(dot - module) : 0;
    int ok = len > 0 && len < n && dot[1] != '\0' && !(module[0] >= '0' && module[0] <= '9');
    for (size_t i = 0; ok && i < len; i++) { /* a Python identifier of ASCII letters */
        char c = module[i];
        ok = c == '_' || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z')
             || (c >= '0' && c <= '9');
    }
    if (!ok) {
        PyErr_Format(PyExc_ImportError, "it names %s; expected PACKAGE.MODULE, the FMU's own "
                     "package (quadcosim_ and 12 hex digits, at most %d characters) and its "
                     "script module, as quadcosim build writes it: rebuild the FMU", module,
                     (int)n - 1);
        return -1;
    }
    memcpy(package, module, len);
    package[len] = '\0';
    return 0;
}

static void *create(const char *resources, const char *module, const char *cls,
                    const char *instance, int visible, const char *site, QcbTables *t,
                    char *err, size_t errlen) {
    PyGILState_STATE g = enter();
    Handle *h = NULL;
    PyObject *dir = NULL, *mod = NULL, *klass = NULL, *obj = NULL;
    const char *step = "adding the site directories of resources/python.cfg";
    char package[64], name[96], what[160];
    memset(t, 0, sizeof *t);
    if (add_site(site) != 0) goto fail;
    step = "putting resources/ first on sys.path";
    if (!(dir = PYNEW(PyUnicode_DecodeFSDefault(resources))) || put_first(dir) != 0) goto fail;
    step = "resources/slavemodule.txt";
    if (own_package(module, package, sizeof package) != 0) goto fail;
    step = "forgetting the FMU's package held from a removed folder";
    if (forget_stale(package) != 0) goto fail;
    snprintf(name, sizeof name, "%s.fmu_shell.host", package);
    snprintf(what, sizeof what, "import %s", name);
    step = what;
    if (!(mod = import(name))) goto fail;
    snprintf(what, sizeof what, "the Python/C interface of resources/%s/fmu_shell", package);
    if (check_interface(mod) != 0) goto fail;
    step = "import of the FMU's module";
    klass = PYNEW(PyObject_CallMethod(mod, "load_slave_class", "Oss", dir, module, cls));
    if (!klass) goto fail;
    step = "creating the FMU's unit";
    obj = PYNEW(PyObject_CallMethod(mod, "SlaveHost", "OsOi", klass, instance, dir, visible));
    if (!obj) goto fail;
    step = "reading the FMU's variables";
    if (read_tables(obj, t) != 0) goto fail;
    step = "reading the FMU's unit";
    if (!(h = b_alloc(sizeof *h))) goto fail;
    memset(h, 0, sizeof *h);
    h->host = obj;
    obj = NULL;
    if (bind_unit(h) != 0) goto fail;
    goto done;
fail:
    error_text(err, errlen, step);
    release_tables(t);
    if (h) {
        Py_XDECREF(h->do_step);
        Py_XDECREF(h->log_queue);
        Py_XDECREF(h->host);
        host->release(h);
        h = NULL;
    }
done:
    Py_XDECREF(obj);
    Py_XDECREF(klass);
    Py_XDECREF(mod);
    Py_XDECREF(dir);
    leave(g);
    return h;
}

static int tables(void *vh, QcbTables *t, const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int rc = read_tables(h->host, t);
    if (rc == 0 && (rc = bind_unit(h)) != 0) release_tables_in_error(t);
    if (rc != 0) log_error(log, ctx, fn);
    leave(g);
    return rc == 0 ? QCI_STATUS_OK : ERROR;
}

static PyObject *op_name; /* "op", made once under the GIL */

static int call(void *vh, int op, int nargs, const double *args, const char *fn, QcbLog log,
                void *ctx) {
    if (op < 0 || op >= QCI_OP_COUNT) {
        log_line(log, ctx, "%s: operation %d is none of the Python/C interface's (0..%d)", fn,
                 op, QCI_OP_COUNT - 1);
        return ERROR;
    }
    if (nargs < 0 || nargs > QCI_OP_MAX_ARGS || (nargs > 0 && !args)) {
        log_line(log, ctx, "%s: operation %d with %d arguments%s: the Python/C interface "
                 "takes 0..%d", fn, op, nargs, nargs > 0 && !args ? " but none given" : "",
                 QCI_OP_MAX_ARGS);
        return ERROR;
    }
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *a[3 + QCI_OP_MAX_ARGS] = {NULL};
    int made = 0, status;
    if (!op_name) op_name = PYNEW(PyUnicode_InternFromString("op"));
    a[1] = h->host;
    a[2] = PYNEW(PyLong_FromLong(op));
    if (op_name && a[2])
        for (made = 0; made < nargs; made++)
            if (!(a[3 + made] = PYNEW(PyFloat_FromDouble(args[made])))) break;
    if (!op_name || !a[2] || made < nargs) {
        log_error(log, ctx, fn);
        status = ERROR;
    } else {
        status = finish(PYNEW(PyObject_VectorcallMethod(
                            op_name, a + 1, (size_t)(nargs + 2) | PY_VECTORCALL_ARGUMENTS_OFFSET,
                            NULL)),
                        fn, log, ctx);
    }
    Py_XDECREF(a[2]);
    for (int i = 0; i < made; i++) Py_DECREF(a[3 + i]);
    leave(g);
    return status;
}

/* whether the unit ended the simulation (SlaveHost.terminated, after a Discard) */
static int read_terminated(Handle *h, int *terminated) {
    PyObject *r = PYNEW(PyObject_GetAttrString(h->host, "terminated"));
    int t = r ? PyObject_IsTrue(r) : -1;
    Py_XDECREF(r);
    if (t < 0) return -1;
    *terminated = t;
    return 0;
}

/* the unit's do_step(t, h) called directly; a step that returns True and logs nothing is OK
 * without further Python; anything else is judged by SlaveHost.finish_step (or fail_step for
 * an exception), as every other call is */
static int do_step(void *vh, double t, double step, int *terminated, const char *fn,
                   QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int status;
    *terminated = 0;
    PyObject *a[3] = {NULL, PYNEW(PyFloat_FromDouble(t)), NULL};
    a[2] = a[1] ? PYNEW(PyFloat_FromDouble(step)) : NULL;
    if (!a[2]) {
        log_error(log, ctx, fn);
        Py_XDECREF(a[1]);
        leave(g);
        return ERROR;
    }
    PyObject *r = PYNEW(PyObject_Vectorcall(h->do_step, a + 1,
                                            2 | PY_VECTORCALL_ARGUMENTS_OFFSET, NULL));
    Py_DECREF(a[1]);
    Py_DECREF(a[2]);
    if (r == Py_True && PyList_GET_SIZE(h->log_queue) == 0) {
        Py_DECREF(r);
        status = QCI_STATUS_OK;
    } else if (r) {
        status = finish(PYNEW(PyObject_CallMethod(h->host, "finish_step", "O", r)), fn, log,
                        ctx);
        Py_DECREF(r);
    } else {
        PyObject *type, *value, *tb;
        PyErr_Fetch(&type, &value, &tb);
        PyErr_NormalizeException(&type, &value, &tb);
        if (tb && value) PyException_SetTraceback(value, tb);
        status = finish(PYNEW(PyObject_CallMethod(h->host, "fail_step", "O",
                                                  value ? value : Py_None)),
                        fn, log, ctx);
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(tb);
    }
    if (status == QCI_STATUS_DISCARD && read_terminated(h, terminated) != 0) {
        log_error(log, ctx, fn);
        status = ERROR;
    }
    leave(g);
    return status;
}

static PyObject *vr_list(const uint32_t *vr, size_t n) {
    PyObject *l = PYNEW(PyList_New((Py_ssize_t)n));
    for (size_t i = 0; l && i < n; i++) {
        PyObject *x = PYNEW(PyLong_FromUnsignedLong(vr[i]));
        if (!x) Py_CLEAR(l);
        else PyList_SET_ITEM(l, (Py_ssize_t)i, x);
    }
    return l;
}

/* one value from Python in the interface's C type of `type` */
static int value_from(PyObject *x, int type, void *values, size_t i) {
    switch (type) {
    case QCI_TYPE_REAL: {
        double d = PyFloat_AsDouble(x);
        if (d == -1.0 && PyErr_Occurred()) return -1;
        ((double *)values)[i] = d;
        return 0;
    }
    case QCI_TYPE_INTEGER: {
        PyObject *k = PYNEW(PyNumber_Index(x));
        long long v = k ? PyLong_AsLongLong(k) : -1;
        Py_XDECREF(k);
        if (v == -1 && PyErr_Occurred()) return -1;
        ((int64_t *)values)[i] = (int64_t)v;
        return 0;
    }
    case QCI_TYPE_BOOLEAN: {
        int b = PyObject_IsTrue(x);
        if (b < 0) return -1;
        ((int32_t *)values)[i] = b;
        return 0;
    }
    default: {
        Py_ssize_t len;
        const char *s = PyUnicode_Check(x) ? PyUnicode_AsUTF8AndSize(x, &len) : NULL;
        if (!s) {
            if (!PyErr_Occurred())
                PyErr_Format(PyExc_TypeError, "a %.80s where a str was expected",
                             Py_TYPE(x)->tp_name);
            return -1;
        }
        char *copy = b_alloc((size_t)len + 1);
        if (!copy) return -1;
        memcpy(copy, s, (size_t)len + 1);
        ((char **)values)[i] = copy;
        return 0;
    }
    }
}

static int get(void *vh, int type, const uint32_t *vr, size_t n, void *values, const char *fn,
               QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int status = QCI_STATUS_OK;
    size_t done = 0;
    PyObject *vrs = vr_list(vr, n);
    PyObject *r = vrs ? PYNEW(PyObject_CallMethod(h->host, "get", "iO", type, vrs)) : NULL;
    Py_XDECREF(vrs);
    if (r && (!PyList_Check(r) || (size_t)PyList_GET_SIZE(r) != n))
        PyErr_Format(PyExc_ValueError, "the unit's getter returned %zd values for %zu value "
                     "references", PyList_Check(r) ? PyList_GET_SIZE(r) : (Py_ssize_t)-1, n);
    if (r && !PyErr_Occurred())
        for (; done < n; done++)
            if (value_from(PyList_GET_ITEM(r, (Py_ssize_t)done), type, values, done) != 0) break;
    if (PyErr_Occurred()) {
        log_error(log, ctx, fn);
        status = ERROR;
        if (type == QCI_TYPE_STRING) /* nothing half-made reaches the caller */
            for (size_t i = 0; i < n; i++) {
                if (i < done) host->release(((char **)values)[i]);
                ((char **)values)[i] = NULL;
            }
    }
    Py_XDECREF(r);
    leave(g);
    return status;
}

static PyObject *value_to(int type, const void *values, size_t i) {
    switch (type) {
    case QCI_TYPE_REAL: return PYNEW(PyFloat_FromDouble(((const double *)values)[i]));
    case QCI_TYPE_INTEGER: return PYNEW(PyLong_FromLongLong(((const int64_t *)values)[i]));
    case QCI_TYPE_BOOLEAN: return PYNEW(PyBool_FromLong(((const int32_t *)values)[i]));
    default: {
        const char *s = ((const char *const *)values)[i];
        if (!s) {
            PyErr_SetString(PyExc_ValueError, "a NULL string");
            return NULL;
        }
        return PYNEW(PyUnicode_DecodeUTF8(s, (Py_ssize_t)strlen(s), "strict"));
    }
    }
}

static int set(void *vh, int type, const uint32_t *vr, size_t n, const void *values,
               const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int status;
    PyObject *vals = PYNEW(PyList_New((Py_ssize_t)n)), *vrs = NULL;
    for (size_t i = 0; vals && i < n; i++) {
        PyObject *x = value_to(type, values, i);
        if (!x) Py_CLEAR(vals);
        else PyList_SET_ITEM(vals, (Py_ssize_t)i, x);
    }
    if (vals && (vrs = vr_list(vr, n)))
        status = finish(PYNEW(PyObject_CallMethod(h->host, "set", "iOO", type, vrs, vals)), fn,
                        log, ctx);
    else
        status = finish(NULL, fn, log, ctx);
    Py_XDECREF(vrs);
    Py_XDECREF(vals);
    leave(g);
    return status;
}

/* ------------------------------------------------------------------ FMU state */

static void *state_get(void *vh, const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    PyObject *s = PYNEW(PyObject_CallMethod(h->host, "get_state", NULL));
    if (!s) log_error(log, ctx, fn);
    leave(g);
    return s;
}

static int state_set(void *vh, void *state, const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    int status = finish(PYNEW(PyObject_CallMethod(h->host, "set_state", "O", (PyObject *)state)),
                        fn, log, ctx);
    leave(g);
    return status;
}

static void state_free(void *state) {
    if (!state) return;
    PyGILState_STATE g = enter();
    Py_DECREF((PyObject *)state);
    leave(g);
}

static unsigned char *state_serialize(void *vh, void *state, size_t prefix, size_t *size,
                                      const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    PyGILState_STATE g = enter();
    unsigned char *out = NULL;
    PyObject *b = PYNEW(PyObject_CallMethod(h->host, "serialize", "O", (PyObject *)state));
    char *data;
    Py_ssize_t len;
    if (b && PyBytes_AsStringAndSize(b, &data, &len) == 0) {
        if ((size_t)len > SIZE_MAX - prefix)
            PyErr_SetString(PyExc_OverflowError, "the FMU state is too large");
        else if ((out = b_alloc(prefix + (size_t)len))) {
            memcpy(out + prefix, data, (size_t)len);
            *size = prefix + (size_t)len;
        }
    }
    if (!out) log_error(log, ctx, fn);
    Py_XDECREF(b);
    leave(g);
    return out;
}

static void *state_deserialize(void *vh, const unsigned char *data, size_t size, const char *fn,
                               QcbLog log, void *ctx) {
    Handle *h = vh;
    if (size > (size_t)PY_SSIZE_T_MAX) {
        log_line(log, ctx, "%s: %zu bytes of FMU state: more than Python holds", fn, size);
        return NULL;
    }
    PyGILState_STATE g = enter();
    PyObject *s = PYNEW(PyObject_CallMethod(h->host, "deserialize", "y#", (const char *)data,
                                            (Py_ssize_t)size));
    if (!s) log_error(log, ctx, fn);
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
    host->release(h);
}

static const QcbApi API = {
    QCI_VERSION, sizeof(QcbApi), sizeof(QcbTables), sizeof(QcbHost),
    init, running, start, create, tables, call, do_step, get, set,
    state_get, state_set, state_free, state_serialize, state_deserialize, destroy,
};

__attribute__((visibility("default"))) const QcbApi *qcb_api(void) { return &API; }
