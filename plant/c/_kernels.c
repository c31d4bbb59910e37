/* plant.c._kernels: the plants' C kernels as a CPython extension module.
 *
 * Each kernel of quadruped_contact.h and leg2d_contact.h is one METH_FASTCALL function with
 * the positional arguments of the numba kernel it replaces (plant/quadruped/contact.py,
 * plant/leg2d/contact.py). Arrays come through the buffer protocol and are checked before
 * any is read or written: element type (float64 'd' or bool '?'), C-contiguity, alignment,
 * number of elements and, for outputs, writability; a wrong one raises TypeError (type) or
 * ValueError (layout, length, a bad packed ground), naming the function and the argument.
 * Tree coordinates and velocities may also be a list of floats (what Exudyn hands a force
 * user function), copied in. A kernel's failure (pk_status) raises: ValueError, or
 * ZeroDivisionError where numba's Python error model raised it.
 *
 * The module also holds the layouts of the packed arrays (PAR_SIZE, O_POS, G_TERRAIN, ...)
 * and SOURCE_DIGEST, the digest of the .c and .h files of plant/c/ it was built from (setup.py).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <string.h>

#include "leg2d_contact.h"
#include "pk_common.h"
#include "quadruped_contact.h"
#include "terrain.h"

#ifndef PK_SOURCE_DIGEST
#define PK_SOURCE_DIGEST ""
#endif

/* most arrays one call holds, most tree coordinates a call copies */
#define MAX_VIEWS 12
#define MAX_COORDS 64

/* One call: the kernel's name (messages) and the buffers it holds until it returns. */
typedef struct {
    const char *fn;
    Py_buffer views[MAX_VIEWS];
    int held;
} call_t;

static void release(call_t *c)
{
    while (c->held > 0) {
        PyBuffer_Release(&c->views[--c->held]);
    }
}

typedef enum { ELEM_F64, ELEM_BOOL } elem_t;

static const char *elem_name(elem_t kind)
{
    return kind == ELEM_F64 ? "float64" : "bool";
}

/* whether a buffer format is the single native-size element code (native or little-endian
 * byte order on a little-endian host) */
static int format_is(const char *fmt, char code)
{
    if (fmt == NULL) {
        return code == 'B';
    }
    if (fmt[0] == '@' || fmt[0] == '=') {
        ++fmt;
    }
#if PY_LITTLE_ENDIAN
    else if (fmt[0] == '<') {
        ++fmt;
    }
#endif
    return fmt[0] == code && fmt[1] == '\0';
}

static int nargs_ok(const call_t *c, Py_ssize_t nargs, Py_ssize_t expected)
{
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd positional arguments (%zd given)", c->fn,
                     expected, nargs);
        return 0;
    }
    return 1;
}

/* The data of a C-contiguous, aligned array of n elements of kind (any n >= 0 if n < 0; its
 * count in *count if count is not NULL), writable if asked; held until release(c). NULL with
 * an exception set otherwise. */
static void *array_arg(call_t *c, PyObject *obj, const char *name, elem_t kind, Py_ssize_t n,
                       int writable, Py_ssize_t *count)
{
    Py_buffer *v;
    Py_ssize_t itemsize = kind == ELEM_F64 ? (Py_ssize_t)sizeof(double) : 1;
    if (c->held >= MAX_VIEWS) {
        PyErr_Format(PyExc_SystemError, "%s(): too many arrays for one call", c->fn);
        return NULL;
    }
    v = &c->views[c->held];
    if (PyObject_GetBuffer(obj, v, PyBUF_RECORDS_RO) != 0) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s(): argument '%s' must be a %s array, not %.100s",
                         c->fn, name, elem_name(kind), Py_TYPE(obj)->tp_name);
        } else {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must be a C-contiguous %s "
                         "array", c->fn, name, elem_name(kind));
        }
        return NULL;
    }
    ++c->held;
    if (v->itemsize != itemsize || !format_is(v->format, kind == ELEM_F64 ? 'd' : '?')) {
        PyErr_Format(PyExc_TypeError, "%s(): argument '%s' must be a %s array, not one of "
                     "format '%s' (%zd bytes per element)", c->fn, name, elem_name(kind),
                     v->format ? v->format : "B", v->itemsize);
        return NULL;
    }
    if (!PyBuffer_IsContiguous(v, 'C')) {
        PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must be C-contiguous", c->fn,
                     name);
        return NULL;
    }
    if ((uintptr_t)v->buf % (uintptr_t)itemsize != 0) {
        PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must be aligned to its elements",
                     c->fn, name);
        return NULL;
    }
    if (n >= 0 && v->len / itemsize != n) {
        PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must have %zd elements, not %zd",
                     c->fn, name, n, v->len / itemsize);
        return NULL;
    }
    if (writable && v->readonly) {
        PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must be writable", c->fn, name);
        return NULL;
    }
    if (count != NULL) {
        *count = v->len / itemsize;
    }
    return v->buf;
}

/* Tree coordinates copied into dst (room for MAX_COORDS): a list of floats or a float64
 * array, of n values (any number up to MAX_COORDS if n < 0; the count in *count). */
static int coords_arg(call_t *c, PyObject *obj, const char *name, Py_ssize_t n, double *dst,
                      Py_ssize_t *count)
{
    Py_ssize_t m, j;
    if (PyList_CheckExact(obj)) {
        m = PyList_GET_SIZE(obj);
        if (n >= 0 && m != n) {
            PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must have %zd elements, not "
                         "%zd", c->fn, name, n, m);
            return -1;
        }
        if (m > MAX_COORDS) {
            PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must have at most %d elements, "
                         "not %zd", c->fn, name, MAX_COORDS, m);
            return -1;
        }
        for (j = 0; j < m; ++j) {
            PyObject *item = PyList_GET_ITEM(obj, j);
            if (!PyFloat_Check(item)) {
                PyErr_Format(PyExc_TypeError, "%s(): argument '%s' must hold floats, not "
                             "%.100s (item %zd)", c->fn, name, Py_TYPE(item)->tp_name, j);
                return -1;
            }
            dst[j] = PyFloat_AS_DOUBLE(item);
        }
    } else {
        const double *data = array_arg(c, obj, name, ELEM_F64, n, 0, &m);
        if (data == NULL) {
            return -1;
        }
        if (m > MAX_COORDS) {
            PyErr_Format(PyExc_ValueError, "%s(): argument '%s' must have at most %d elements, "
                         "not %zd", c->fn, name, MAX_COORDS, m);
            return -1;
        }
        memcpy(dst, data, (size_t)m * sizeof(double));
        PyBuffer_Release(&c->views[--c->held]);  /* copied: the last view taken */
    }
    if (count != NULL) {
        *count = m;
    }
    return 0;
}

/* TypeError: argument name of the call must be what (a bool, ...), not obj's type; -1 */
static int type_error(const call_t *c, PyObject *obj, const char *name, const char *what)
{
    PyErr_Format(PyExc_TypeError, "%s(): argument '%s' must be %s, not %.100s", c->fn, name,
                 what, Py_TYPE(obj)->tp_name);
    return -1;
}

static int double_arg(const call_t *c, PyObject *obj, const char *name, double *out)
{
    if (PyFloat_CheckExact(obj)) {
        *out = PyFloat_AS_DOUBLE(obj);
        return 0;
    }
    *out = PyFloat_AsDouble(obj);
    if (*out == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        return type_error(c, obj, name, "a real number");
    }
    return 0;
}

static int bool_arg(const call_t *c, PyObject *obj, const char *name, int *out)
{
    if (!PyBool_Check(obj)) {
        return type_error(c, obj, name, "a bool");
    }
    *out = obj == Py_True;
    return 0;
}

static int long_arg(const call_t *c, PyObject *obj, const char *name, long *out)
{
    if (!PyLong_Check(obj)) {
        return type_error(c, obj, name, "an int");
    }
    *out = PyLong_AsLong(obj);
    return *out == -1 && PyErr_Occurred() ? -1 : 0;
}

/* Raise for a kernel's status (arg: the argument it is about) and release the call. */
static PyObject *failed(call_t *c, pk_status st, const char *arg)
{
    release(c);
    if (st == PK_E_ZERO_DIVISION) {
        PyErr_Format(PyExc_ZeroDivisionError, "%s(): %s", c->fn, pk_status_message(st));
    } else {
        PyErr_Format(PyExc_ValueError, "%s(): argument '%s': %s", c->fn, arg,
                     pk_status_message(st));
    }
    return NULL;
}

static PyObject *bail(call_t *c)
{
    release(c);
    return NULL;
}

static PyObject *done(call_t *c, PyObject *result)
{
    release(c);
    return result;
}

/* ------------------------------------------------------------------------- quadruped */

#define F64_IN(var, i, name, n) \
    const double *var = array_arg(&c, args[i], name, ELEM_F64, n, 0, NULL); \
    if (var == NULL) return bail(&c)
#define F64_OUT(var, i, name, n) \
    double *var = array_arg(&c, args[i], name, ELEM_F64, n, 1, NULL); \
    if (var == NULL) return bail(&c)
#define BOOL_IN(var, i, name, n) \
    const unsigned char *var = array_arg(&c, args[i], name, ELEM_BOOL, n, 0, NULL); \
    if (var == NULL) return bail(&c)
#define BOOL_OUT(var, i, name, n) \
    unsigned char *var = array_arg(&c, args[i], name, ELEM_BOOL, n, 1, NULL); \
    if (var == NULL) return bail(&c)
#define GROUND_IN(var, n_var, i, name) \
    Py_ssize_t n_var; \
    const double *var = array_arg(&c, args[i], name, ELEM_F64, -1, 0, &n_var); \
    if (var == NULL) return bail(&c)
#define COORDS_IN(var, i, name, n) \
    double var[MAX_COORDS]; \
    if (coords_arg(&c, args[i], name, n, var, NULL) != 0) return bail(&c)
#define DOUBLE_IN(var, i, name) \
    double var; \
    if (double_arg(&c, args[i], name, &var) != 0) return bail(&c)
#define BOOL_ARG(var, i, name) \
    int var; \
    if (bool_arg(&c, args[i], name, &var) != 0) return bail(&c)
/* call a kernel; a status other than PK_OK raises about argument arg (which may name it st) */
#define RUN(call, arg) \
    do { \
        pk_status st = (call); \
        if (st != PK_OK) return failed(&c, st, arg); \
    } while (0)
#define BEGIN(name, n) \
    call_t c; \
    c.fn = name; \
    c.held = 0; \
    (void)self; \
    if (!nargs_ok(&c, nargs, n)) return NULL

static PyObject *k_terrain(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double out[4];
    BEGIN("terrain", 3);
    {
        GROUND_IN(gv, n_gv, 0, "gv");
        DOUBLE_IN(x, 1, "x");
        DOUBLE_IN(y, 2, "y");
        RUN(pkq_terrain(gv, (size_t)n_gv, x, y, out), "gv");
    }
    return done(&c, Py_BuildValue("(dddd)", out[0], out[1], out[2], out[3]));
}

static PyObject *k_gap(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double g;
    BEGIN("gap", 4);
    {
        GROUND_IN(gv, n_gv, 0, "gv");
        DOUBLE_IN(x, 1, "x");
        DOUBLE_IN(y, 2, "y");
        DOUBLE_IN(z, 3, "z");
        RUN(pkq_gap(gv, (size_t)n_gv, x, y, z, &g), "gv");
    }
    return done(&c, PyFloat_FromDouble(g));
}

static PyObject *k_foot_force(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double g;
    int slipping;
    BEGIN("foot_force", 8);
    {
        GROUND_IN(gv, n_gv, 0, "gv");
        F64_IN(contact, 1, "contact", 4);
        F64_IN(p, 2, "p", 3);
        F64_IN(v, 3, "v", 3);
        F64_IN(anchor, 4, "anchor", 3);
        F64_OUT(f, 6, "f", 3);
        F64_OUT(v_slip, 7, "v_slip", 3);
        BOOL_ARG(anchored, 5, "anchored");
        RUN(pkq_foot_force(gv, (size_t)n_gv, contact, p, v, anchor, anchored, f, v_slip, &g,
                           &slipping),
            "gv");
    }
    return done(&c, Py_BuildValue("(dO)", g, slipping ? Py_True : Py_False));
}

static PyObject *k_touchdown_point(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double s;
    BEGIN("touchdown_point", 4);
    {
        GROUND_IN(gv, n_gv, 0, "gv");
        F64_IN(prev, 1, "prev", 3);
        F64_IN(pos, 2, "pos", 3);
        F64_OUT(anchor, 3, "anchor", 3);
        RUN(pkq_touchdown_point(gv, (size_t)n_gv, prev, pos, anchor, &s), "gv");
    }
    return done(&c, PyFloat_FromDouble(s));
}

static PyObject *k_slide_anchor(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    BEGIN("slide_anchor", 5);
    {
        GROUND_IN(gv, n_gv, 0, "gv");
        F64_IN(contact, 1, "contact", 4);
        F64_IN(p, 2, "p", 3);
        F64_IN(f, 3, "f", 3);
        F64_OUT(anchor, 4, "anchor", 3);
        RUN(pkq_slide_anchor(gv, (size_t)n_gv, contact, p, f, anchor), "gv");
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_foot_jacobians(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    BEGIN("foot_jacobians", 4);
    {
        COORDS_IN(qt, 0, "qt", PK_Q_N_COORDS);
        F64_IN(geom, 1, "geom", PK_Q_GEOM_SIZE);
        F64_OUT(pos, 2, "pos", 3 * PK_Q_N_LEGS);
        F64_OUT(jac, 3, "jac", 3 * (PK_Q_N_BASE + PK_Q_LEG_JOINTS) * PK_Q_N_LEGS);
        pkq_foot_jacobians(qt, geom, pos, jac);
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_packed_forces(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    BEGIN("packed_forces", 7);
    {
        COORDS_IN(qt, 0, "qt", PK_Q_N_COORDS);
        COORDS_IN(qt_t, 1, "qt_t", PK_Q_N_COORDS);
        GROUND_IN(par, n_par, 2, "par");
        F64_IN(inp, 3, "inp", PK_Q_INP_SIZE);
        F64_IN(anchors, 4, "anchors", 3 * PK_Q_N_LEGS);
        BOOL_IN(anchored, 5, "anchored", PK_Q_N_LEGS);
        F64_OUT(out, 6, "out", PK_Q_OUT_SIZE);
        RUN(pkq_packed_forces(qt, qt_t, par, (size_t)n_par, inp, anchors, anchored, out), "par");
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_latch_anchors(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int changed;
    BEGIN("latch_anchors", 6);
    {
        GROUND_IN(gv, n_gv, 0, "ground");
        F64_IN(pos, 1, "pos", 3 * PK_Q_N_LEGS);
        F64_IN(gaps, 2, "gaps", PK_Q_N_LEGS);
        F64_OUT(prev, 3, "prev", 3 * PK_Q_N_LEGS);
        F64_OUT(anchors, 4, "anchors", 3 * PK_Q_N_LEGS);
        BOOL_OUT(anchored, 5, "anchored", PK_Q_N_LEGS);
        RUN(pkq_latch_anchors(gv, (size_t)n_gv, pos, gaps, prev, anchors, anchored, &changed),
            "ground");
    }
    return done(&c, PyBool_FromLong(changed));
}

static PyObject *k_slide_anchors(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int moved;
    BEGIN("slide_anchors", 5);
    {
        GROUND_IN(gv, n_gv, 0, "ground");
        F64_IN(contact, 1, "contact", 4);
        F64_IN(out, 2, "out", PK_Q_OUT_SIZE);
        F64_OUT(anchors, 3, "anchors", 3 * PK_Q_N_LEGS);
        BOOL_IN(anchored, 4, "anchored", PK_Q_N_LEGS);
        RUN(pkq_slide_anchors(gv, (size_t)n_gv, contact, out, anchors, anchored, &moved),
            "ground");
    }
    return done(&c, PyBool_FromLong(moved));
}

static PyObject *k_touchdown_fraction(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double s;
    BEGIN("touchdown_fraction", 4);
    {
        GROUND_IN(gv, n_gv, 0, "ground");
        F64_IN(prev, 1, "prev", 3 * PK_Q_N_LEGS);
        F64_IN(gaps, 2, "gaps", PK_Q_N_LEGS);
        BOOL_IN(anchored, 3, "anchored", PK_Q_N_LEGS);
        RUN(pkq_touchdown_fraction(gv, (size_t)n_gv, prev, gaps, anchored, &s), "ground");
    }
    return done(&c, PyFloat_FromDouble(s));
}

static PyObject *k_finish_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double result;
    BEGIN("finish_step", 11);
    {
        COORDS_IN(qt, 0, "qt", PK_Q_N_COORDS);
        COORDS_IN(qt_t, 1, "qt_t", PK_Q_N_COORDS);
        GROUND_IN(par, n_par, 2, "par");
        F64_IN(inp, 3, "inp", PK_Q_INP_SIZE);
        F64_OUT(anchors, 4, "anchors", 3 * PK_Q_N_LEGS);
        BOOL_OUT(anchored, 5, "anchored", PK_Q_N_LEGS);
        F64_OUT(prev, 6, "prev", 3 * PK_Q_N_LEGS);
        DOUBLE_IN(max_position, 7, "max_position");
        DOUBLE_IN(max_velocity, 8, "max_velocity");
        F64_OUT(out, 9, "out", PK_Q_OUT_SIZE);
        BOOL_ARG(split, 10, "split");
        RUN(pkq_finish_step(qt, qt_t, par, (size_t)n_par, inp, anchors, anchored, prev,
                            max_position, max_velocity, out, split, &result),
            "par");
    }
    return done(&c, PyFloat_FromDouble(result));
}

static PyObject *k_write_outputs(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    BEGIN("write_outputs", 10);
    {
        COORDS_IN(qt, 0, "qt", PK_Q_N_COORDS);
        COORDS_IN(qt_t, 1, "qt_t", PK_Q_N_COORDS);
        F64_IN(out, 2, "out", PK_Q_OUT_SIZE);
        F64_OUT(q, 3, "q", PK_Q_N_COORDS);
        F64_OUT(dq, 4, "dq", PK_Q_N_COORDS);
        BOOL_OUT(contact, 5, "contact", PK_Q_N_LEGS);
        F64_OUT(grf, 6, "grf", 3 * PK_Q_N_LEGS);
        F64_OUT(p_foot, 7, "p_foot", 3 * PK_Q_N_LEGS);
        F64_OUT(v_slip, 8, "v_slip", 3 * PK_Q_N_LEGS);
        BOOL_OUT(slipping, 9, "slipping", PK_Q_N_LEGS);
        pkq_write_outputs(qt, qt_t, out, q, dq, contact, grf, p_foot, v_slip, slipping);
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_state_is_sane(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double qt[MAX_COORDS], qt_t[MAX_COORDS], max_position, max_velocity;
    Py_ssize_t n, n_t;
    int sane;
    BEGIN("state_is_sane", 4);
    if (coords_arg(&c, args[0], "qt", -1, qt, &n) != 0
        || coords_arg(&c, args[1], "qt_t", n, qt_t, &n_t) != 0
        || double_arg(&c, args[2], "max_position", &max_position) != 0
        || double_arg(&c, args[3], "max_velocity", &max_velocity) != 0) {
        return bail(&c);
    }
    RUN(pk_state_is_sane(qt, qt_t, (size_t)n, max_position, max_velocity, &sane), "qt");
    return done(&c, PyBool_FromLong(sane));
}

/* ------------------------------------------------------------------------- 2D leg */

static PyObject *k_leg2d_foot_jacobian(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double qt[MAX_COORDS];
    Py_ssize_t n;
    long pitch_col;
    BEGIN("leg2d_foot_jacobian", 5);
    if (coords_arg(&c, args[0], "qt", -1, qt, &n) != 0
        || long_arg(&c, args[2], "pitch_col", &pitch_col) != 0) {
        return bail(&c);
    }
    {
        F64_IN(geom, 1, "geom", PK_L_GEOM_SIZE);
        F64_OUT(pos, 3, "pos", 2);
        F64_OUT(jac, 4, "jac", 2 * n);
        RUN(pkl_foot_jacobian(qt, (size_t)n, geom, pitch_col, pos, jac),
            st == PK_E_COORDS ? "qt" : "pitch_col");
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_leg2d_generalized_forces(PyObject *self, PyObject *const *args,
                                            Py_ssize_t nargs)
{
    double qt[MAX_COORDS], qt_t[MAX_COORDS], joint_damping;
    Py_ssize_t n;
    long pitch_col;
    BEGIN("leg2d_generalized_forces", 14);
    if (coords_arg(&c, args[0], "qt", -1, qt, &n) != 0
        || coords_arg(&c, args[1], "qt_t", n, qt_t, NULL) != 0
        || long_arg(&c, args[3], "pitch_col", &pitch_col) != 0
        || double_arg(&c, args[8], "joint_damping", &joint_damping) != 0) {
        return bail(&c);
    }
    {
        F64_IN(geom, 2, "geom", PK_L_GEOM_SIZE);
        F64_IN(contact, 4, "contact", 4);
        F64_IN(anchor, 5, "anchor", 1);
        BOOL_IN(anchored, 6, "anchored", 1);
        F64_IN(torques, 7, "torques", 2);
        F64_OUT(jac, 9, "jac", 2 * n);
        F64_OUT(out_q, 10, "out_q", n);
        F64_OUT(out_pos, 11, "out_pos", 2);
        F64_OUT(out_vel, 12, "out_vel", 2);
        F64_OUT(out_grf, 13, "out_grf", 2);
        RUN(pkl_generalized_forces(qt, qt_t, (size_t)n, geom, pitch_col, contact, anchor,
                                   anchored, torques, joint_damping, jac, out_q, out_pos,
                                   out_vel, out_grf),
            st == PK_E_COORDS ? "qt" : "pitch_col");
    }
    return done(&c, Py_NewRef(Py_None));
}

static PyObject *k_leg2d_latch_anchor(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int changed;
    BEGIN("leg2d_latch_anchor", 4);
    {
        F64_IN(pos, 0, "pos", 2);
        F64_OUT(prev, 1, "prev", 2);
        F64_OUT(anchor, 2, "anchor", 1);
        BOOL_OUT(anchored, 3, "anchored", 1);
        changed = pkl_latch_anchor(pos, prev, anchor, anchored);
    }
    return done(&c, PyBool_FromLong(changed));
}

/* ------------------------------------------------------------------------- module */

#define KERNEL(name, doc) {#name, (PyCFunction)(void (*)(void))k_##name, METH_FASTCALL, doc}

static PyMethodDef methods[] = {
    KERNEL(terrain, "terrain(gv, x, y) -> (h, nx, ny, nz): terrain height (m) and unit normal "
           "at world (x, y)"),
    KERNEL(gap, "gap(gv, x, y, z) -> height of a world point above the terrain (m)"),
    KERNEL(foot_force, "foot_force(gv, contact, p, v, anchor, anchored, f, v_slip) -> (gap, "
           "slipping): ground force on one foot into f, its tangential velocity into v_slip"),
    KERNEL(touchdown_point, "touchdown_point(gv, prev, pos, anchor) -> s: where the path "
           "prev -> pos crossed the terrain, into anchor"),
    KERNEL(slide_anchor, "slide_anchor(gv, contact, p, f, anchor): move a slipping foot's "
           "anchor to the Coulomb limit"),
    KERNEL(foot_jacobians, "foot_jacobians(qt, geom, pos, jac): foot positions (4, 3) and "
           "Jacobians (4, 3, 9)"),
    KERNEL(packed_forces, "packed_forces(qt, qt_t, par, inp, anchors, anchored, out): "
           "generalized forces and every output into out"),
    KERNEL(latch_anchors, "latch_anchors(ground, pos, gaps, prev, anchors, anchored) -> "
           "changed: store and release touchdown points"),
    KERNEL(slide_anchors, "slide_anchors(ground, contact, out, anchors, anchored) -> moved"),
    KERNEL(touchdown_fraction, "touchdown_fraction(ground, prev, gaps, anchored) -> s: first "
           "touchdown in the last inner step (2.0: none)"),
    KERNEL(finish_step, "finish_step(qt, qt_t, par, inp, anchors, anchored, prev, "
           "max_position, max_velocity, out, split) -> STEP_DONE, STATE_NOT_SANE or a split "
           "fraction"),
    KERNEL(write_outputs, "write_outputs(qt, qt_t, out, q, dq, contact, grf, p_foot, v_slip, "
           "slipping): the plant outputs from the packed ones"),
    KERNEL(state_is_sane, "state_is_sane(qt, qt_t, max_position, max_velocity) -> bool"),
    KERNEL(leg2d_foot_jacobian, "leg2d_foot_jacobian(qt, geom, pitch_col, pos, jac): the 2D "
           "leg's foot position (2,) and Jacobian (2, n)"),
    KERNEL(leg2d_generalized_forces, "leg2d_generalized_forces(qt, qt_t, geom, pitch_col, "
           "contact, anchor, anchored, torques, joint_damping, jac, out_q, out_pos, out_vel, "
           "out_grf)"),
    KERNEL(leg2d_latch_anchor, "leg2d_latch_anchor(pos, prev, anchor, anchored) -> changed"),
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    "_kernels",
    "The plants' kernels in C (plant/c/): contact, terrain, kinematics; see _kernels.c.",
    -1,
    methods,
    NULL, NULL, NULL, NULL
};

typedef struct {
    const char *name;
    long value;
} int_constant;

static const int_constant INT_CONSTANTS[] = {
    {"GEOM_SIZE", PK_Q_GEOM_SIZE}, {"PAR_SIZE", PK_Q_PAR_SIZE}, {"INP_SIZE", PK_Q_INP_SIZE},
    {"OUT_SIZE", PK_Q_OUT_SIZE}, {"O_POS", PK_Q_O_POS}, {"O_VEL", PK_Q_O_VEL},
    {"O_GRF", PK_Q_O_GRF}, {"O_GAP", PK_Q_O_GAP}, {"O_SLIP", PK_Q_O_SLIP},
    {"O_SLIPPING", PK_Q_O_SLIPPING},
    {"MAX_STEP_EDGES", PK_MAX_STEP_EDGES},
    {"FLAT", PK_FLAT}, {"SLOPE", PK_SLOPE}, {"STEPS", PK_STEPS}, {"HEIGHTMAP", PK_HEIGHTMAP},
    {"LINEAR", PK_LINEAR}, {"NONLINEAR", PK_NONLINEAR},
    {"G_TERRAIN", PK_G_TERRAIN}, {"G_LAW", PK_G_LAW}, {"G_MU", PK_G_MU}, {"G_KN", PK_G_KN},
    {"G_LAMBDA", PK_G_LAMBDA}, {"G_N", PK_G_N}, {"G_TAN", PK_G_TAN}, {"G_COS", PK_G_COS},
    {"G_SIN", PK_G_SIN}, {"G_S0", PK_G_S0}, {"G_NSTEPS", PK_G_NSTEPS}, {"G_RAMP", PK_G_RAMP},
    {"G_EDGES", PK_G_EDGES}, {"G_HEIGHTS", PK_G_HEIGHTS}, {"G_HM", PK_G_HM},
    {"G_GRID", PK_G_GRID},
    {"LEG2D_GEOM_SIZE", PK_L_GEOM_SIZE},
    {NULL, 0}
};

static int add_float(PyObject *m, const char *name, double value)
{
    PyObject *v = PyFloat_FromDouble(value);
    int rc = v == NULL ? -1 : PyModule_AddObjectRef(m, name, v);
    Py_XDECREF(v);
    return rc;
}

PyMODINIT_FUNC PyInit__kernels(void)
{
    const int_constant *k;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) {
        return NULL;
    }
    for (k = INT_CONSTANTS; k->name != NULL; ++k) {
        if (PyModule_AddIntConstant(m, k->name, k->value) != 0) {
            goto fail;
        }
    }
    if (add_float(m, "STEP_DONE", PK_Q_STEP_DONE) != 0
        || add_float(m, "STATE_NOT_SANE", PK_Q_STATE_NOT_SANE) != 0
        || add_float(m, "SPLIT_MARGIN", PK_Q_SPLIT_MARGIN) != 0
        || PyModule_AddStringConstant(m, "SOURCE_DIGEST", PK_SOURCE_DIGEST) != 0) {
        goto fail;
    }
    return m;
fail:
    Py_DECREF(m);
    return NULL;
}
