/* Python's float semantics, messages and parameter-table checks (see qc_util.h). */
#include "qc_util.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Veltkamp's splitting constant 2^27 + 1: x * SPLIT splits a double into two 26-bit halves */
#define SPLIT 134217729.0

double qc_py_max(double a, double b) { return b > a ? b : a; }

double qc_py_min(double a, double b) { return b < a ? b : a; }

double qc_py_mod(double x, double y)
{
    double r = fmod(x, y);
    if (r != 0.0 || r != r) { /* NaN stays NaN: the sign test below is false for it */
        if ((y < 0.0) != (r < 0.0)) {
            r += y;
        }
    } else {
        r = copysign(0.0, y);
    }
    return r;
}

int qc_finite(double x) { return x == x && x - x == 0.0; }

/* a = hi + lo exactly, hi with the upper 26 bits of a (requires no contraction into fma) */
static void split(double a, double *hi, double *lo)
{
    double t = a * SPLIT;
    *hi = t - (t - a);
    *lo = a - *hi;
}

/* add v to the running sum csum and its error into *frac (csum >= |v| holds throughout) */
static void add_exact(double *csum, double *frac, double v)
{
    double old = *csum;
    *csum += v;
    *frac += (old - *csum) + v;
}

double qc_py_hypot(double x, double y)
{
    double ax = fabs(x), ay = fabs(y);
    double big = 0.0, v[2], csum = 1.0, f1 = 0.0, f2 = 0.0, f3 = 0.0, scale, h, hi, lo, d;
    int e, i;
    v[0] = ax;
    v[1] = ay;
    if (ax > big) {
        big = ax;
    }
    if (ay > big) {
        big = ay;
    }
    if (isinf(big)) {
        return big;
    }
    if (ax != ax || ay != ay) {
        return NAN;
    }
    if (big == 0.0) {
        return big;
    }
    (void)frexp(big, &e);
    if (e < -1023) { /* subnormal largest term: divide by it instead of scaling by 2^-e */
        for (i = 0; i < 2; i++) {
            d = v[i] / big;
            add_exact(&csum, &f1, d * d);
        }
        return big * sqrt(csum - 1.0 + f1);
    }
    scale = ldexp(1.0, -e); /* lossless: the largest term lands in [0.5, 1) */
    for (i = 0; i < 2; i++) {
        split(v[i] * scale, &hi, &lo);
        add_exact(&csum, &f1, hi * hi); /* the square hi^2 + 2 hi lo + lo^2 in three parts */
        add_exact(&csum, &f2, 2.0 * hi * lo);
        f3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (f1 + f2 + f3));
    /* differential correction: subtract h^2 exactly, then h += residual / (2 h) */
    split(h, &hi, &lo);
    add_exact(&csum, &f1, -hi * hi);
    add_exact(&csum, &f2, -2.0 * hi * lo);
    add_exact(&csum, &f3, -lo * lo);
    d = csum - 1.0 + (f1 + f2 + f3);
    return (h + d / (2.0 * h)) / scale;
}

void qc_format_double(char *buf, size_t len, double x)
{
    int p, digits = 1;
    double ax = fabs(x);
    if (len == 0) {
        return;
    }
    if (!qc_finite(x)) {
        (void)snprintf(buf, len, "%s", x != x ? "nan" : (x > 0.0 ? "inf" : "-inf"));
        return;
    }
    while (digits < 16 && ax >= pow(10.0, (double)digits)) {
        digits++; /* integer digits, so that 100 prints as 100 and not 1e+02 */
    }
    for (p = 1; p <= 17; p++) {
        (void)snprintf(buf, len, "%.*g", p < digits ? digits : p, x);
        if (strtod(buf, NULL) == x) {
            break;
        }
    }
    if (strpbrk(buf, ".e") == NULL && strlen(buf) + 3 <= len) {
        strcat(buf, ".0"); /* a whole number reads as a float, as in Python: 2.0 */
    }
}

int qc_fail(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    if (err != NULL && errlen > 0) {
        va_start(ap, fmt);
        (void)vsnprintf(err, errlen, fmt, ap);
        va_end(ap);
        err[errlen - 1] = '\0';
    }
    return QC_LAW_ERROR;
}

double qc_real_at(const void *block, size_t offset)
{
    double v;
    memcpy(&v, (const char *)block + offset, sizeof v);
    return v;
}

int32_t qc_int_at(const void *block, size_t offset)
{
    int32_t v;
    memcpy(&v, (const char *)block + offset, sizeof v);
    return v;
}

static size_t entry_size(int32_t kind) { return kind == QC_REAL ? sizeof(double) : sizeof(int32_t); }

const char *qc_first_difference(const QcParam *table, int32_t n, const void *a, const void *b)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        size_t off = table[i].offset;
        if (memcmp((const char *)a + off, (const char *)b + off, entry_size(table[i].kind)) != 0) {
            return table[i].name;
        }
    }
    return NULL;
}

static int check_real(const QcParam *p, const QcCheck *c, double v, char *err, size_t errlen)
{
    char text[40];
    const char *expected = NULL;
    switch (c->check) {
    case QC_CHECK_ANY:
        if (!qc_finite(v)) {
            expected = "a finite number";
        }
        break;
    case QC_CHECK_POSITIVE:
        if (!(qc_finite(v) && v > 0.0)) {
            expected = "a finite number > 0";
        }
        break;
    case QC_CHECK_NONNEGATIVE:
        if (!(qc_finite(v) && v >= 0.0)) {
            expected = "a finite number >= 0";
        }
        break;
    case QC_CHECK_UNIT_INTERVAL:
        if (!(0.0 <= v && v <= 1.0)) {
            expected = "a number in [0, 1]";
        }
        break;
    default:
        return qc_fail(err, errlen, "%s: unknown check %d in the law's table", p->name,
                       (int)c->check);
    }
    if (expected != NULL) {
        qc_format_double(text, sizeof text, v);
        return qc_fail(err, errlen, "%s = %s: expected %s (%s)", p->name, text, expected,
                       c->unit);
    }
    return QC_LAW_OK;
}

static int choice_error(const QcParam *p, int32_t k, char *err, size_t errlen)
{
    char list[256];
    size_t used = 0;
    int32_t j;
    list[0] = '\0';
    for (j = 0; j < p->n_choices && used < sizeof list; j++) {
        int w = snprintf(list + used, sizeof list - used, "%s%ld (%s)",
                         j == 0 ? "" : (j == p->n_choices - 1 ? " or " : ", "), (long)j,
                         p->choices[j]);
        if (w < 0) {
            break;
        }
        used += (size_t)w;
    }
    return qc_fail(err, errlen, "%s = %ld: expected %s", p->name, (long)k, list);
}

int qc_check_table(const QcParam *table, const QcCheck *checks, int32_t n, const void *params,
                   char *err, size_t errlen)
{
    int32_t i, k;
    for (i = 0; i < n; i++) {
        const QcParam *p = &table[i];
        if (p->kind == QC_REAL) {
            if (check_real(p, &checks[i], qc_real_at(params, p->offset), err, errlen)) {
                return QC_LAW_ERROR;
            }
        } else if (p->kind == QC_BOOLEAN) {
            k = qc_int_at(params, p->offset);
            if (k != 0 && k != 1) {
                return qc_fail(err, errlen, "%s = %ld: expected 0 (false) or 1 (true)", p->name,
                               (long)k);
            }
        } else if (p->kind == QC_CHOICE) {
            k = qc_int_at(params, p->offset);
            if (k < 0 || k >= p->n_choices) {
                return choice_error(p, k, err, errlen);
            }
        } else {
            k = qc_int_at(params, p->offset); /* QC_INTEGER: any whole number */
            (void)k;
        }
    }
    return QC_LAW_OK;
}

static int check_link(const char *name, double com, double length, char *err, size_t errlen)
{
    char a[40], b[40];
    if (com > length) {
        qc_format_double(a, sizeof a, com);
        qc_format_double(b, sizeof b, length);
        return qc_fail(err, errlen, "robot.%s_com = %s: the CoG must lie on the link, expected "
                       "<= robot.%s_length = %s m", name, a, name, b);
    }
    return QC_LAW_OK;
}

int qc_check_leg_chain(double hip_com, double hip_length, double thigh_com, double thigh_length,
                       double shank_com, double shank_length, char *err, size_t errlen)
{
    if (check_link("hip", hip_com, hip_length, err, errlen)
        || check_link("thigh", thigh_com, thigh_length, err, errlen)
        || check_link("shank", shank_com, shank_length, err, errlen)) {
        return QC_LAW_ERROR;
    }
    return QC_LAW_OK;
}

int qc_check_stance(double t_initial, double t_min, double t_max, double filter, char *err,
                    size_t errlen)
{
    char a[40], b[40], c[40];
    if (!(t_min <= t_initial && t_initial <= t_max)) {
        qc_format_double(a, sizeof a, t_initial);
        qc_format_double(b, sizeof b, t_min);
        qc_format_double(c, sizeof c, t_max);
        return qc_fail(err, errlen, "stance.t_initial = %s s: expected within [stance.t_min, "
                       "stance.t_max] = [%s, %s] s", a, b, c);
    }
    if (filter == 0.0) {
        return qc_fail(err, errlen, "stance.filter = 0.0: the stance time would never be "
                       "measured; expected (0, 1]");
    }
    return QC_LAW_OK;
}

int qc_check_swing_torque(double swing_limit, double limit, char *err, size_t errlen)
{
    char a[40], b[40];
    if (swing_limit > limit) {
        qc_format_double(a, sizeof a, swing_limit);
        qc_format_double(b, sizeof b, limit);
        return qc_fail(err, errlen, "swing.torque_limit = %s N m: expected <= limits.torque = "
                       "%s N m", a, b);
    }
    return QC_LAW_OK;
}

int qc_check_step_time(const char *law, int32_t ready, double t, double t_prev, char *err,
                       size_t errlen)
{
    char a[40], b[40];
    if (!ready) {
        return qc_fail(err, errlen, "%s step() before reset()", law);
    }
    if (!(t >= t_prev)) {
        qc_format_double(a, sizeof a, t);
        qc_format_double(b, sizeof b, t_prev);
        return qc_fail(err, errlen, "step(t=%s) after t=%s: time must not decrease", a, b);
    }
    return QC_LAW_OK;
}

int qc_check_flag(const char *name, int32_t v, char *err, size_t errlen)
{
    if (v != 0 && v != 1) {
        return qc_fail(err, errlen, "state: %s = %ld, expected 0 or 1", name, (long)v);
    }
    return QC_LAW_OK;
}

int qc_check_state_params(const QcParam *table, int32_t n, const void *held, const void *fresh,
                          int pad_differs, char *err, size_t errlen)
{
    const char *differs = qc_first_difference(table, n, held, fresh);
    if (differs != NULL || pad_differs) {
        return qc_fail(err, errlen, "state: made with another value of %s than these parameters",
                       differs != NULL ? differs : "the padding");
    }
    return QC_LAW_OK;
}

int qc_check_derived(const void *held, const void *fresh, size_t size, char *err, size_t errlen)
{
    if (memcmp(held, fresh, size) != 0) {
        return qc_fail(err, errlen, "state: its derived constants (derived.*) are not those of "
                       "its parameters");
    }
    return QC_LAW_OK;
}

int qc_check_phase(int32_t phase, int n_phases, char *err, size_t errlen)
{
    if (phase < 0 || phase >= n_phases) {
        return qc_fail(err, errlen, "state: phase = %ld, expected 0..%d", (long)phase,
                       n_phases - 1);
    }
    return QC_LAW_OK;
}

int qc_check_stance_time(double stance_time, char *err, size_t errlen)
{
    char a[40];
    if (!(stance_time > 0.0 && qc_finite(stance_time))) {
        qc_format_double(a, sizeof a, stance_time);
        return qc_fail(err, errlen, "state: stance_time = %s s, expected a finite time > 0", a);
    }
    return QC_LAW_OK;
}
