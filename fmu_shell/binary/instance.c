/* The version-independent part of an instance of our FMU binary (instance.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "qc_utf8.h"
#include "python_start.h"

#ifndef FMU_GUID
#error "compile with -DFMU_GUID=\"{...}\""
#endif

/* the unit's codes (qc_interface.h) are the permission table's (permissions.h): checked here */
typedef char qc_codes_of_the_interface_are_the_tables[
    (QCI_CAUSALITY_PARAMETER == QCP_PARAMETER && QCI_CAUSALITY_INPUT == QCP_INPUT
     && QCI_CAUSALITY_OUTPUT == QCP_OUTPUT && QCI_CAUSALITY_LOCAL == QCP_LOCAL
     && QCI_CAUSALITY_INDEPENDENT == QCP_INDEPENDENT
     && QCI_CAUSALITY_CALCULATED_PARAMETER == QCP_CALCULATED_PARAMETER
     && QCI_VARIABILITY_CONSTANT == QCP_CONSTANT && QCI_VARIABILITY_FIXED == QCP_FIXED
     && QCI_VARIABILITY_TUNABLE == QCP_TUNABLE && QCI_VARIABILITY_DISCRETE == QCP_DISCRETE
     && QCI_VARIABILITY_CONTINUOUS == QCP_CONTINUOUS && QCI_INITIAL_NONE == QCP_INITIAL_NONE
     && QCI_INITIAL_EXACT == QCP_EXACT && QCI_INITIAL_APPROX == QCP_APPROX
     && QCI_INITIAL_CALCULATED == QCP_CALCULATED && QCI_CAUSALITY_COUNT == 6)
        ? 1 : -1];
static const char *const TYPE_NAME[QCI_TYPE_COUNT] = {"Real", "Integer", "Boolean", "String"};

/* ---------------------------------------------------------------- logging */

const char *status_category(int s) {
    switch (s) {
    case ST_WARNING: return "logStatusWarning";
    case ST_DISCARD: return "logStatusDiscard";
    case ST_ERROR_STATUS: return "logStatusError";
    case ST_FATAL_STATUS: return "logStatusFatal";
    default: return "logAll";
    }
}

static int wanted(const Inst *in, int status, const char *category) {
    if (status >= ST_ERROR_STATUS) return 1; /* errors always reach the host */
    if (!in->logging_on) return 0;
    if (!in->categories_named) return 1;
    for (size_t i = 0; i < in->t.ncategory; i++)
        if (in->category_on[i]
            && (!strcmp(in->t.category[i], category) || !strcmp(in->t.category[i], "logAll")))
            return 1;
    return 0;
}

void inst_emit(Inst *in, int status, const char *category, const char *message) {
    if (in->has_logger && wanted(in, status, category)) in->sink(in, status, category, message);
}

void bridge_log(void *ctx, int status, const char *category, const char *message) {
    inst_emit((Inst *)ctx, status, category ? category : "logAll", message ? message : "");
}

void inst_logf(Inst *in, int status, const char *fmt, ...) {
    char msg[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    inst_emit(in, status, status_category(status), msg);
}

int inst_illegal(Inst *in, const char *fn, const char *fmt, ...) {
    char why[1536];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    inst_logf(in, ST_ERROR_STATUS, "illegal call: %s in state %s: %s", fn,
              in->state_names[in->state], why);
    if (in->state != QCP_FATAL) in->state = QCP_ERROR;
    return ST_ERROR_STATUS;
}

int inst_no_memory(Inst *in, const char *fn, const char *what, size_t bytes) {
    inst_logf(in, ST_ERROR_STATUS, "%s: out of memory (%zu bytes for %s)", fn, bytes, what);
    return inst_status(in, ST_ERROR_STATUS);
}

int inst_allowed(Inst *in, const char *fn, int call) {
    if (qcp_allowed(call, in->state)) return 1;
    char allowed[320];
    size_t n = 0;
    allowed[0] = '\0';
    for (int s = 0; s < QCP_N_STATES; s++)
        if (qcp_allowed(call, s) && in->state_names[s]) {
            int w = snprintf(allowed + n, sizeof allowed - n, "%s%s", n ? ", " : "",
                             in->state_names[s]);
            if (w > 0 && (size_t)w < sizeof allowed - n) n += (size_t)w;
        }
    if (n == 0)
        inst_illegal(in, fn, "allowed in no state of this FMU (%s)", in->standard);
    else
        inst_illegal(in, fn, "allowed only in state(s) %s (%s)", allowed, in->standard);
    return 0;
}

int inst_set_logging(Inst *in, const char *fn, int on, size_t n, const char *const names[]) {
    if (!inst_allowed(in, fn, QCP_SET_DEBUG_LOGGING)) return ST_ERROR_STATUS;
    if (n && !names) return inst_illegal(in, fn, "nCategories=%zu but categories is NULL", n);
    for (size_t i = 0; i < n; i++) {
        size_t k = 0;
        while (k < in->t.ncategory && (!names[i] || strcmp(names[i], in->t.category[k]))) k++;
        if (k == in->t.ncategory) {
            char why[64];
            if (names[i] && utf8_problem(names[i], why, sizeof why))
                return inst_illegal(in, fn, "log category %zu is not UTF-8 (%s)", i, why);
            return inst_illegal(in, fn, "unknown log category %.200s (see LogCategories in "
                                "modelDescription.xml)", names[i] ? names[i] : "NULL");
        }
    }
    /* every name known: nothing can fail from here on */
    memset(in->category_on, 0, in->t.ncategory);
    for (size_t i = 0; i < n; i++)
        for (size_t k = 0; k < in->t.ncategory; k++)
            if (!strcmp(names[i], in->t.category[k])) in->category_on[k] = 1;
    in->logging_on = on;
    in->categories_named = n > 0;
    return ST_OK;
}

const char *utf8_problem(const char *s, char *buf, size_t n) {
    return qc_utf8_problem(s, buf, n);
}

/* ---------------------------------------------------------------- life cycle */

static void free_tables(QcbTables *t) { qcb_tables_free(t, qc_free); }

static void free_strings(Inst *in) {
    for (size_t i = 0; i < in->nstrings; i++) qc_free(in->strings[i]);
    qc_free(in->strings);
    in->strings = NULL;
    in->nstrings = 0;
}

static void free_snapshot(Inst *in, Snapshot *s) {
    in->api->state_free(s->py);
    qc_free(s->image);
    qc_free(s);
}

int inst_create(Inst *in, const char *resources, const char *model_identifier, int visible,
                char *err, size_t errlen) {
    PythonCfg cfg;
    char module[256];
    if (read_cfg(resources, &cfg, err, errlen) != 0
        || python_ready(&cfg, &in->api, err, errlen) != 0
        || read_module(resources, module, sizeof module, err, errlen) != 0)
        return -1;
    in->handle = in->api->create(resources, module, model_identifier, in->name, visible,
                                 cfg.site, &in->t, err, errlen);
    if (!in->handle) return -1;
    if (!(in->category_on = qc_calloc(in->t.ncategory, 1))) {
        snprintf(err, errlen, "out of memory (%zu bytes for the log categories)",
                 in->t.ncategory);
        return -1;
    }
    return 0;
}

void inst_free(Inst *in) {
    while (in->snapshots) { /* FMU states the host did not free: they go with the instance */
        Snapshot *s = in->snapshots;
        in->snapshots = s->next;
        free_snapshot(in, s);
    }
    if (in->handle) in->api->destroy(in->handle);
    free_tables(&in->t);
    free_strings(in);
    qc_free(in->scratch);
    qc_free(in->index);
    qc_free(in->category_on);
    qc_free(in->name);
    qc_free(in);
}

int inst_status(Inst *in, int status) {
    if (status == ST_ERROR_STATUS && in->state != QCP_FATAL) in->state = QCP_ERROR;
    if (status == ST_FATAL_STATUS) in->state = QCP_FATAL;
    return status;
}

int inst_op(Inst *in, const char *fn, int op, int nargs, const double *args) {
    return inst_status(in, in->api->call(in->handle, op, nargs, args, fn, bridge_log, in));
}

int inst_simple_call(Inst *in, const char *fn, int call, int op, State next) {
    if (!inst_allowed(in, fn, call)) return ST_ERROR_STATUS;
    int s = in->api->call(in->handle, op, 0, NULL, fn, bridge_log, in);
    if (s <= ST_WARNING) in->state = next;
    return inst_status(in, s == ST_DISCARD ? ST_ERROR_STATUS : s);
}

/* no direct access to the unit's arrays any more: after a failed reset the tables may point
 * into arrays of the unit that is gone; values then go through Python */
static void drop_addresses(QcbTables *t) {
    for (size_t k = 0; k < t->n; k++) {
        t->scalar[k].address = 0;
        t->scalar[k].element = QCI_ELEM_NONE;
        t->scalar[k].flags = 0;
    }
}

int inst_reset(Inst *in, const char *fn) {
    if (!inst_allowed(in, fn, QCP_RESET)) return ST_ERROR_STATUS;
    int s = in->api->call(in->handle, QCI_OP_RESET, 0, NULL, fn, bridge_log, in);
    if (s > ST_WARNING) {
        drop_addresses(&in->t);
        return inst_status(in, s == ST_DISCARD ? ST_ERROR_STATUS : s);
    }
    QcbTables t;
    memset(&t, 0, sizeof t);
    if (in->api->tables(in->handle, &t, fn, bridge_log, in) != ST_OK) {
        drop_addresses(&in->t);
        return inst_status(in, ST_ERROR_STATUS);
    }
    unsigned char *flags = qc_calloc(t.ncategory, 1);
    if (!flags) {
        free_tables(&t);
        drop_addresses(&in->t);
        return inst_no_memory(in, fn, "the log categories", t.ncategory);
    }
    free_tables(&in->t);
    in->t = t;
    qc_free(in->category_on);
    in->category_on = flags;
    in->categories_named = 0;
    in->state = QCP_INSTANTIATED;
    in->terminated = 0;
    in->last_time = 0.0;
    in->set_up = 0;
    in->stop_time = INFINITY;
    return s;
}

int inst_do_step(Inst *in, const char *fn, double t, double h) {
    if (!inst_allowed(in, fn, QCP_DO_STEP)) return ST_ERROR_STATUS;
    if (!isfinite(t) || !(h > 0) || !isfinite(h) || !isfinite(t + h))
        return inst_illegal(in, fn, "currentCommunicationPoint %g, communicationStepSize %g: "
                            "the step must be finite and > 0", t, h);
    /* the same tolerance as the units' own check: hosts that count time in integers
     * (libcosim: ns) pass t_{n+1} - t_n, which varies in the last bits */
    double tol = 1e-9 * fmax(1.0, fabs(t));
    if (fabs(t - in->last_time) > tol)
        return inst_illegal(in, fn, "currentCommunicationPoint %.17g differs from the FMU's "
                            "time %.17g (the end of the last step, or where a restored FMU "
                            "state was)", t, in->last_time);
    if (t + h > in->stop_time + tol)
        return inst_illegal(in, fn, "a step to %.17g goes beyond the stopTime %.17g of the "
                            "experiment", t + h, in->stop_time);
    int terminated = 0;
    int s = in->api->do_step(in->handle, t, h, &terminated, fn, bridge_log, in);
    switch (s) {
    case ST_OK:
    case ST_WARNING:
        in->last_time = t + h;
        in->state = QCP_STEP;
        in->terminated = 0;
        break;
    case ST_DISCARD:
        in->last_time = t;
        in->terminated = terminated;
        in->state = QCP_STEP_FAILED;
        break;
    default: break;
    }
    return inst_status(in, s);
}

/* ---------------------------------------------------------------- values */

void *inst_buffer(Inst *in, const char *fn, void **buf, size_t *have, size_t size) {
    if (size <= *have) return *buf;
    void *bigger = qc_malloc(size);
    if (!bigger) {
        inst_no_memory(in, fn, "a buffer of values", size);
        return NULL;
    }
    qc_free(*buf);
    *buf = bigger;
    *have = size;
    return bigger;
}

/* checks common to get and set: 1 if every value is in memory (no Python call needed) */
static int check_refs(Inst *in, const char *fn, int type, const uint32_t idx[], size_t n,
                      const void *values, int setting, int *bad) {
    *bad = ST_OK;
    if (n > 0 && (!idx || !values)) {
        *bad = inst_illegal(in, fn, "%zu values but the value references or the values are "
                            "NULL", n);
        return 0;
    }
    int direct = 1;
    const QcbTables *t = &in->t;
    for (size_t i = 0; i < n; i++) {
        size_t k = idx[i];
        if (k >= t->n) {
            *bad = inst_illegal(in, fn, "value reference %u is none of this FMU's",
                                (unsigned)idx[i]);
            return 0;
        }
        const QciScalar *v = &t->scalar[k];
        if (v->type != type) {
            *bad = inst_illegal(in, fn, "%s is of type %s, not %s", t->name[k],
                                TYPE_NAME[v->type], TYPE_NAME[type]);
            return 0;
        }
        if (setting) {
            const char *why = qcp_set_violation(in->state, v->causality, v->variability,
                                                v->initial, in->inputs_when_instantiated);
            if (why) {
                *bad = inst_illegal(in, fn, "%s (causality %s): %s", t->name[k],
                                    QCP_CAUSALITY_NAMES[v->causality], why);
                return 0;
            }
            if (v->element == QCI_ELEM_NONE || (v->flags & QCI_FLAG_SET_BY_PYTHON)) direct = 0;
        } else if (v->element == QCI_ELEM_NONE) { /* reads: any variable wherever QCP_GET
                                                   * is allowed, as the FMI project's
                                                   * Reference-FMUs answer them */
            direct = 0;
        }
    }
    return direct;
}

/* the C type the bridge passes values of `type` in (qc_interface.h) */
static size_t bridge_size(int type) {
    switch (type) {
    case QCI_TYPE_REAL: return sizeof(double);
    case QCI_TYPE_INTEGER: return sizeof(int64_t);
    case QCI_TYPE_BOOLEAN: return sizeof(int32_t);
    default: return sizeof(char *);
    }
}

/* the host's C type differs from the bridge's: FMI 2.0 Integer (int32), FMI 3.0 Boolean */
static int converted(int type, CType ct) {
    return (type == QCI_TYPE_INTEGER && ct == CT_I32) || (type == QCI_TYPE_BOOLEAN && ct == CT_BOOL_BYTE);
}

static int no_fit(Inst *in, const char *fn, uint32_t k, long long v) {
    inst_logf(in, ST_ERROR_STATUS, "%s: %s = %lld does not fit the 32 bits of an fmi2Integer",
              fn, in->t.name[k], v);
    return inst_status(in, ST_ERROR_STATUS);
}

static int get_via_python(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[],
                          size_t n, void *values) {
    if (type == QCI_TYPE_STRING) {
        free_strings(in);
        char **keep = qc_calloc(n, sizeof(char *));
        if (!keep) return inst_no_memory(in, fn, "the strings", n * sizeof(char *));
        int s = in->api->get(in->handle, type, idx, n, values, fn, bridge_log, in);
        if (s != ST_OK) {
            qc_free(keep);
            return inst_status(in, s);
        }
        memcpy(keep, values, n * sizeof(char *)); /* kept until the next string get */
        in->strings = keep;
        in->nstrings = n;
        return ST_OK;
    }
    void *buf = values;
    if (converted(type, ct)) {
        if (n > SIZE_MAX / 8) return inst_no_memory(in, fn, "a buffer of values", SIZE_MAX);
        if (!(buf = inst_buffer(in, fn, &in->scratch, &in->scratch_size, n * bridge_size(type))))
            return ST_ERROR_STATUS;
    }
    int s = in->api->get(in->handle, type, idx, n, buf, fn, bridge_log, in);
    if (s != ST_OK) return inst_status(in, s);
    if (buf == values) return ST_OK;
    if (ct == CT_I32) {
        const int64_t *v = buf;
        for (size_t i = 0; i < n; i++)
            if (v[i] < INT32_MIN || v[i] > INT32_MAX) return no_fit(in, fn, idx[i], (long long)v[i]);
        for (size_t i = 0; i < n; i++) ((int32_t *)values)[i] = (int32_t)v[i];
    } else {
        for (size_t i = 0; i < n; i++) ((uint8_t *)values)[i] = ((const int32_t *)buf)[i] != 0;
    }
    return ST_OK;
}

int inst_get(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             void *values) {
    if (!inst_allowed(in, fn, QCP_GET)) return ST_ERROR_STATUS;
    int bad;
    int direct = check_refs(in, fn, type, idx, n, values, 0, &bad);
    if (bad != ST_OK) return bad;
    if (n == 0) return ST_OK;
    if (!direct) return get_via_python(in, fn, type, ct, idx, n, values);
    const QciScalar *sc = in->t.scalar;
    if (ct == CT_I32) /* every value fits, or none is written */
        for (size_t i = 0; i < n; i++)
            if (sc[idx[i]].element == QCI_ELEM_I64) {
                int64_t v;
                memcpy(&v, (const void *)(uintptr_t)sc[idx[i]].address, sizeof v);
                if (v < INT32_MIN || v > INT32_MAX) return no_fit(in, fn, idx[i], (long long)v);
            }
    for (size_t i = 0; i < n; i++) {
        const QciScalar *v = &sc[idx[i]];
        const void *p = (const void *)(uintptr_t)v->address;
        int64_t iv = 0;
        double dv = 0.0;
        switch (v->element) {
        case QCI_ELEM_F64: dv = *(const double *)p; break;
        case QCI_ELEM_I64: iv = *(const int64_t *)p; break;
        case QCI_ELEM_I32: iv = *(const int32_t *)p; break;
        case QCI_ELEM_BOOL: iv = *(const uint8_t *)p != 0; break;
        }
        switch (ct) {
        case CT_F64: ((double *)values)[i] = dv; break;
        case CT_I32: ((int32_t *)values)[i] = (int32_t)iv; break;
        case CT_I64: ((int64_t *)values)[i] = iv; break;
        case CT_BOOL_INT: ((int *)values)[i] = iv != 0; break;
        case CT_BOOL_BYTE: ((uint8_t *)values)[i] = iv != 0; break;
        case CT_STRING: break;
        }
    }
    return ST_OK;
}

/* the values a set may not take: NaN, an infinity but for a parameter, a NULL or non-UTF-8
 * string, an integer that does not fit the unit's 32-bit element */
static int check_values(Inst *in, const char *fn, CType ct, const uint32_t idx[], size_t n,
                        const void *values, int direct) {
    const QcbTables *t = &in->t;
    for (size_t i = 0; i < n; i++) {
        const QciScalar *sc = &t->scalar[idx[i]];
        const char *name = t->name[idx[i]];
        if (ct == CT_F64) { /* NaN never; an infinity only for a parameter (ground.mu = inf) */
            double v = ((const double *)values)[i];
            if (isnan(v) || (isinf(v) && sc->causality != QCI_CAUSALITY_PARAMETER))
                return inst_illegal(in, fn, "%s = %g: not a finite number%s", name, v,
                                    isnan(v) ? "" : " (only a parameter may be infinite)");
        } else if (ct == CT_STRING) {
            const char *s = ((const char *const *)values)[i];
            char why[64];
            if (!s) return inst_illegal(in, fn, "%s: the value is NULL", name);
            if (utf8_problem(s, why, sizeof why))
                return inst_illegal(in, fn, "%s: the value is not UTF-8 (%s)", name, why);
        } else if (ct == CT_I64 && direct && sc->element == QCI_ELEM_I32) {
            int64_t v = ((const int64_t *)values)[i];
            if (v < INT32_MIN || v > INT32_MAX)
                return inst_illegal(in, fn, "%s = %lld does not fit the 32-bit integer the "
                                    "unit keeps it in", name, (long long)v);
        }
    }
    return ST_OK;
}

static int set_via_python(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[],
                          size_t n, const void *values) {
    const void *buf = values;
    if (converted(type, ct)) {
        if (n > SIZE_MAX / 8) return inst_no_memory(in, fn, "a buffer of values", SIZE_MAX);
        void *b = inst_buffer(in, fn, &in->scratch, &in->scratch_size, n * bridge_size(type));
        if (!b) return ST_ERROR_STATUS;
        for (size_t i = 0; i < n; i++) {
            if (ct == CT_I32) ((int64_t *)b)[i] = ((const int32_t *)values)[i];
            else ((int32_t *)b)[i] = ((const uint8_t *)values)[i] != 0;
        }
        buf = b;
    }
    return inst_status(in, in->api->set(in->handle, type, idx, n, buf, fn, bridge_log, in));
}

int inst_set(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             const void *values) {
    if (!inst_allowed(in, fn, QCP_SET)) return ST_ERROR_STATUS;
    int bad;
    int direct = check_refs(in, fn, type, idx, n, values, 1, &bad);
    if (bad != ST_OK) return bad;
    if (check_values(in, fn, ct, idx, n, values, direct) != ST_OK) return ST_ERROR_STATUS;
    if (n == 0) return ST_OK;
    if (!direct) return set_via_python(in, fn, type, ct, idx, n, values);
    const QciScalar *sc = in->t.scalar;
    for (size_t i = 0; i < n; i++) {
        const QciScalar *v = &sc[idx[i]];
        void *p = (void *)(uintptr_t)v->address;
        int64_t iv = 0;
        double dv = 0.0;
        switch (ct) {
        case CT_F64: dv = ((const double *)values)[i]; break;
        case CT_I32: iv = ((const int32_t *)values)[i]; break;
        case CT_I64: iv = ((const int64_t *)values)[i]; break;
        case CT_BOOL_INT: iv = ((const int *)values)[i] != 0; break;
        case CT_BOOL_BYTE: iv = ((const uint8_t *)values)[i] != 0; break;
        case CT_STRING: break;
        }
        switch (v->element) {
        case QCI_ELEM_F64: *(double *)p = dv; break;
        case QCI_ELEM_I64: *(int64_t *)p = iv; break;
        case QCI_ELEM_I32: *(int32_t *)p = (int32_t)iv; break;
        case QCI_ELEM_BOOL: *(uint8_t *)p = iv != 0; break;
        }
    }
    return ST_OK;
}

/* ---------------------------------------------------------------- FMU state */

/* the instance's own FMU state `state` (never reads through a pointer it did not make) */
static Snapshot *find(Inst *in, const void *state) {
    for (Snapshot *s = in->snapshots; s; s = s->next)
        if (s == state) return s;
    return NULL;
}

static Snapshot *checked(Inst *in, const char *fn, void *state) {
    if (!state) {
        inst_illegal(in, fn, "the FMU state is NULL");
        return NULL;
    }
    Snapshot *s = find(in, state);
    if (!s)
        inst_illegal(in, fn, "the FMU state was not made by this instance's get or deserialize "
                     "(or is freed)");
    return s;
}

/* a new FMU state on the instance's list, or the host's one to reuse (*state not NULL) */
static Snapshot *take_snapshot(Inst *in, const char *fn, void **state) {
    if (*state) return checked(in, fn, *state);
    Snapshot *s = qc_calloc(1, sizeof *s);
    if (!s) {
        inst_no_memory(in, fn, "an FMU state", sizeof *s);
        return NULL;
    }
    s->next = in->snapshots;
    in->snapshots = s;
    return s;
}

static void unlink_snapshot(Inst *in, Snapshot *s) {
    for (Snapshot **p = &in->snapshots; *p; p = &(*p)->next)
        if (*p == s) {
            *p = s->next;
            return;
        }
}

static void fill(Inst *in, Snapshot *s, void *py, State st, int terminated, double last_time) {
    if (s->py) in->api->state_free(s->py);
    qc_free(s->image);
    s->image = NULL;
    s->image_size = 0;
    s->py = py;
    s->state = st;
    s->terminated = terminated;
    s->last_time = last_time;
}

int inst_state_get(Inst *in, const char *fn, void **state) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    if (!state) return inst_illegal(in, fn, "the FMU state pointer is NULL");
    if (*state && !checked(in, fn, *state)) return ST_ERROR_STATUS; /* "a previous call's" */
    void *py = in->api->state_get(in->handle, fn, bridge_log, in);
    if (!py) return inst_status(in, ST_ERROR_STATUS);
    Snapshot *s = take_snapshot(in, fn, state);
    if (!s) {
        in->api->state_free(py);
        return ST_ERROR_STATUS;
    }
    fill(in, s, py, in->state, in->terminated, in->last_time);
    *state = s;
    return ST_OK;
}

int inst_state_set(Inst *in, const char *fn, void *state) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    Snapshot *s = checked(in, fn, state);
    if (!s) return ST_ERROR_STATUS;
    int r = in->api->state_set(in->handle, s->py, fn, bridge_log, in);
    if (r > ST_WARNING) return inst_status(in, r == ST_DISCARD ? ST_ERROR_STATUS : r);
    in->state = s->state;
    in->terminated = s->terminated;
    in->last_time = s->last_time;
    return r;
}

int inst_state_free(Inst *in, const char *fn, void **state) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    if (!state) return inst_illegal(in, fn, "the FMU state pointer is NULL");
    if (!*state) return ST_OK; /* "If *FMUstate is NULL, the call is ignored" */
    Snapshot *s = checked(in, fn, *state);
    if (!s) return ST_ERROR_STATUS;
    unlink_snapshot(in, s);
    free_snapshot(in, s);
    *state = NULL;
    return ST_OK;
}

/* serialized image: "QCFS", the format version, the GUID of the build, machine state,
 * terminated, last time, the payload's size, then the payload: the unit's state in the format
 * of fmu_shell/state_codec.py (numbers and containers, checked there before it is used) */
#define STATE_FORMAT_VERSION 2u
typedef struct {
    char magic[4];
    uint32_t version;
    char guid[64];
    int32_t state, terminated;
    double last_time;
    uint64_t payload;
} Header;

/* the state's image, made once (a size query and the serialization then agree) */
static int image_of(Inst *in, const char *fn, Snapshot *s) {
    if (s->image) return ST_OK;
    size_t n = 0;
    unsigned char *bytes = in->api->state_serialize(in->handle, s->py, sizeof(Header), &n, fn,
                                                    bridge_log, in);
    if (!bytes) return inst_status(in, ST_ERROR_STATUS);
    Header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, "QCFS", 4);
    h.version = STATE_FORMAT_VERSION;
    snprintf(h.guid, sizeof h.guid, "%s", FMU_GUID);
    h.payload = (uint64_t)(n - sizeof h);
    h.state = (int32_t)s->state;
    h.terminated = s->terminated;
    h.last_time = s->last_time;
    memcpy(bytes, &h, sizeof h);
    s->image = bytes;
    s->image_size = n;
    return ST_OK;
}

int inst_serialized_size(Inst *in, const char *fn, void *state, size_t *size) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    if (!size) return inst_illegal(in, fn, "size is NULL");
    Snapshot *s = checked(in, fn, state);
    if (!s) return ST_ERROR_STATUS;
    int r = image_of(in, fn, s);
    if (r == ST_OK) *size = s->image_size;
    return r;
}

int inst_serialize_into(Inst *in, const char *fn, const char *size_fn, void *state,
                        unsigned char *data, size_t size) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    if (!data) return inst_illegal(in, fn, "serializedState is NULL");
    Snapshot *s = checked(in, fn, state);
    if (!s) return ST_ERROR_STATUS;
    int r = image_of(in, fn, s);
    if (r != ST_OK) return r;
    if (size < s->image_size)
        return inst_illegal(in, fn, "size %zu is less than %s's %zu", size, size_fn,
                            s->image_size);
    memcpy(data, s->image, s->image_size);
    return ST_OK;
}

int inst_deserialize(Inst *in, const char *fn, const unsigned char *data, size_t size,
                     void **state) {
    if (!inst_allowed(in, fn, QCP_FMU_STATE)) return ST_ERROR_STATUS;
    if (!data || !state) return inst_illegal(in, fn, "the serialized state or the FMU state "
                                             "pointer is NULL");
    if (*state && !checked(in, fn, *state)) return ST_ERROR_STATUS;
    Header h;
    if (size < sizeof h) return inst_illegal(in, fn, "%zu bytes: too short for an FMU state",
                                             size);
    memcpy(&h, data, sizeof h);
    h.guid[sizeof h.guid - 1] = '\0';
    if (memcmp(h.magic, "QCFS", 4) != 0)
        return inst_illegal(in, fn, "the bytes are no FMU state serialized by this FMU (no "
                            "QCFS header; GUID %s)", FMU_GUID);
    if (h.version != STATE_FORMAT_VERSION)
        return inst_illegal(in, fn, "FMU state format version %u; this FMU reads version %u",
                            (unsigned)h.version, STATE_FORMAT_VERSION);
    for (size_t i = 0; h.guid[i]; i++) /* printable only: the GUID goes into the message */
        if ((unsigned char)h.guid[i] < 0x20 || (unsigned char)h.guid[i] > 0x7e) h.guid[i] = '?';
    if (strcmp(h.guid, FMU_GUID) != 0)
        return inst_illegal(in, fn, "the FMU state is of the build with GUID %s; this FMU is "
                            "the build with GUID %s", h.guid, FMU_GUID);
    if (h.payload != (uint64_t)(size - sizeof h))
        return inst_illegal(in, fn, "the FMU state declares %llu bytes of unit state but "
                            "%zu follow its header", (unsigned long long)h.payload,
                            size - sizeof h);
    if (h.state < 0 || h.state >= QCP_N_STATES || h.state == QCP_FATAL || !in->state_names[h.state])
        return inst_illegal(in, fn, "serialized machine state %d is not valid", (int)h.state);
    if ((h.terminated != 0 && h.terminated != 1) || !isfinite(h.last_time))
        return inst_illegal(in, fn, "serialized terminated flag %d or time %g is not valid",
                            (int)h.terminated, h.last_time);
    void *py = in->api->state_deserialize(in->handle, data + sizeof h, size - sizeof h, fn,
                                          bridge_log, in);
    if (!py) return inst_status(in, ST_ERROR_STATUS);
    Snapshot *s = take_snapshot(in, fn, state);
    if (!s) {
        in->api->state_free(py);
        return ST_ERROR_STATUS;
    }
    fill(in, s, py, (State)h.state, h.terminated, h.last_time);
    *state = s;
    return ST_OK;
}
