/* The version-independent part of an instance of our FMU binary (instance.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "python_start.h"

#ifndef FMU_GUID
#error "compile with -DFMU_GUID=\"{...}\""
#endif

/* causality, variability, initial codes (fmu_shell/host.py) */
enum { CA_PARAMETER, CA_CALCULATED_PARAMETER, CA_INPUT, CA_OUTPUT, CA_LOCAL, CA_INDEPENDENT };
enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS };
enum { IN_NONE, IN_EXACT, IN_APPROX, IN_CALCULATED };
static const char *const CAUSALITY_NAME[] = {"parameter", "calculatedParameter", "input",
                                             "output", "local", "independent"};
static const char *const TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};
#define SET_ONLY_BY_PYTHON 0x80 /* element flag: the unit's setter has side effects */
#define SNAPSHOT_MAGIC 0x51434653u /* "QCFS" */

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
    if (in->logger && wanted(in, status, category)) in->sink(in, status, category, message);
}

void bridge_log(void *ctx, int status, const char *category, const char *message) {
    inst_emit((Inst *)ctx, status, category, message);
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
    if (in->state != ST_FATAL) in->state = ST_ERROR;
    return ST_ERROR_STATUS;
}

int inst_state_ok(Inst *in, const char *fn, unsigned mask) {
    if (mask & BIT(in->state)) return 1;
    char allowed[320];
    size_t n = 0;
    allowed[0] = '\0';
    for (int s = 0; s < ST_COUNT; s++)
        if ((mask & BIT(s)) && in->state_names[s]) {
            int w = snprintf(allowed + n, sizeof allowed - n, "%s%s", n ? ", " : "",
                             in->state_names[s]);
            if (w > 0 && (size_t)w < sizeof allowed - n) n += (size_t)w;
        }
    inst_illegal(in, fn, "allowed only in state(s) %s (%s)", allowed, in->standard);
    return 0;
}

int inst_set_logging(Inst *in, const char *fn, int on, size_t n, const char *const names[]) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    if (n && !names) return inst_illegal(in, fn, "nCategories=%zu but categories is NULL", n);
    unsigned char *flags = calloc(in->t.ncategory ? in->t.ncategory : 1, 1);
    for (size_t i = 0; i < n; i++) {
        size_t k = 0;
        while (k < in->t.ncategory && (!names[i] || strcmp(names[i], in->t.category[k]))) k++;
        if (k == in->t.ncategory) {
            free(flags);
            return inst_illegal(in, fn, "unknown log category %s (see LogCategories in "
                                "modelDescription.xml)", names[i] ? names[i] : "NULL");
        }
        flags[k] = 1;
    }
    free(in->category_on);
    in->category_on = flags;
    in->logging_on = on;
    in->categories_named = n > 0;
    return ST_OK;
}

/* ---------------------------------------------------------------- life cycle */

static void free_tables(QcbTables *t) {
    free(t->type);
    free(t->causality);
    free(t->variability);
    free(t->initial);
    free(t->element);
    free(t->address);
    free(t->group);
    if (t->name) free(t->name[0]);
    free(t->name);
    if (t->category && t->ncategory) free(t->category[0]);
    free(t->category);
    memset(t, 0, sizeof *t);
}

static void free_strings(Inst *in) {
    for (size_t i = 0; i < in->nstrings; i++) free(in->strings[i]);
    free(in->strings);
    in->strings = NULL;
    in->nstrings = 0;
}

int inst_create(Inst *in, const char *resources, const char *model_identifier, int visible,
                char *err, size_t errlen) {
    PythonCfg cfg;
    char module[256];
    if (read_cfg(resources, &cfg, err, errlen) != 0 || python_ready(&cfg, err, errlen) != 0
        || read_module(resources, module, sizeof module, err, errlen) != 0)
        return -1;
    in->handle = api->create(resources, module, model_identifier, in->name, visible, cfg.site,
                             &in->t, bridge_log, in, err, errlen);
    if (!in->handle) return -1;
    in->category_on = calloc(in->t.ncategory ? in->t.ncategory : 1, 1);
    return 0;
}

void inst_free(Inst *in) {
    if (in->handle && api) api->destroy(in->handle);
    free_tables(&in->t);
    free_strings(in);
    free(in->category_on);
    free(in->name);
    free(in);
}

int inst_status(Inst *in, int status) {
    if (status == ST_ERROR_STATUS && in->state != ST_FATAL) in->state = ST_ERROR;
    if (status == ST_FATAL_STATUS) in->state = ST_FATAL;
    return status;
}

int inst_simple_call(Inst *in, const char *fn, unsigned mask, const char *method, State next) {
    if (!inst_state_ok(in, fn, mask)) return ST_ERROR_STATUS;
    int s = api->call(in->handle, method, 0, NULL, bridge_log, in);
    if (s <= ST_WARNING) in->state = next;
    return inst_status(in, s == ST_DISCARD ? ST_ERROR_STATUS : s);
}

int inst_reset(Inst *in, const char *fn) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    int s = api->call(in->handle, "reset", 0, NULL, bridge_log, in);
    if (s > ST_WARNING) return inst_status(in, s == ST_DISCARD ? ST_ERROR_STATUS : s);
    QcbTables t;
    memset(&t, 0, sizeof t);
    if (api->tables(in->handle, &t, bridge_log, in) != 0) return inst_status(in, ST_ERROR_STATUS);
    free_tables(&in->t);
    in->t = t;
    free(in->category_on);
    in->category_on = calloc(t.ncategory ? t.ncategory : 1, 1);
    in->categories_named = 0;
    in->state = ST_INSTANTIATED;
    in->terminated = 0;
    in->last_time = 0.0;
    in->set_up = 0;
    in->stop_time = INFINITY;
    return s;
}

int inst_do_step(Inst *in, const char *fn, double t, double h) {
    if (!inst_state_ok(in, fn, BIT(ST_STEP))) return ST_ERROR_STATUS;
    if (!isfinite(t) || !(h > 0) || !isfinite(h))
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
    int s = api->do_step(in->handle, t, h, bridge_log, in);
    switch (s) {
    case ST_OK:
    case ST_WARNING:
        in->last_time = t + h;
        in->state = ST_STEP;
        in->terminated = 0;
        break;
    case ST_DISCARD:
        in->last_time = t;
        in->terminated = api->terminated(in->handle);
        in->state = ST_STEP_FAILED;
        break;
    default: break;
    }
    return inst_status(in, s);
}

/* ---------------------------------------------------------------- values */

/* NULL if variable k may be set in state st, else the rule */
static const char *set_violation(const Inst *in, State st, const QcbTables *t, size_t k) {
    int causality = t->causality[k], variability = t->variability[k], initial = t->initial[k];
    switch (st) {
    case ST_INSTANTIATED:
        if (variability != VA_CONSTANT && (initial == IN_EXACT || initial == IN_APPROX))
            return NULL;
        if (causality == CA_INPUT && in->inputs_when_instantiated) return NULL;
        if (in->inputs_when_instantiated)
            return "in Instantiated only inputs and variables with variability != constant "
                   "and initial = exact or approx may be set";
        return "in instantiated only variables with variability != constant and initial = "
               "exact or approx may be set (inputs from initializationMode on)";
    case ST_INIT:
        if ((variability != VA_CONSTANT && initial == IN_EXACT) || causality == CA_INPUT)
            return NULL;
        return "in initializationMode only variables with variability != constant and "
               "initial = exact, or with causality = input, may be set";
    case ST_STEP:
        if (causality == CA_INPUT || (causality == CA_PARAMETER && variability == VA_TUNABLE))
            return NULL;
        return "in step mode only variables with causality = input, or causality = "
               "parameter and variability = tunable, may be set";
    default:
        return "no variable may be set in this state";
    }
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
        if (t->type[k] != type) {
            *bad = inst_illegal(in, fn, "%s is of type %s, not %s", t->name[k],
                                TYPE_NAME[t->type[k]], TYPE_NAME[type]);
            return 0;
        }
        if (setting) {
            const char *why = set_violation(in, in->state, t, k);
            if (why) {
                *bad = inst_illegal(in, fn, "%s (causality %s): %s", t->name[k],
                                    CAUSALITY_NAME[t->causality[k]], why);
                return 0;
            }
            if (!t->address[k] || (t->element[k] & SET_ONLY_BY_PYTHON)) direct = 0;
        } else if (!t->address[k]) { /* reads: any variable in every state of MASK_GET, as
                                       * the FMI project's Reference-FMUs answer them */
            direct = 0;
        }
    }
    return direct;
}

/* the bridge passes doubles, int32 (Integer and Boolean) and char* */
static size_t bridge_size(int type) {
    return type == QCB_REAL ? sizeof(double) : type == QCB_STRING ? sizeof(char *) : sizeof(int);
}

static void to_bridge(CType ct, const void *src, void *dst, size_t n) {
    for (size_t i = 0; i < n; i++) switch (ct) {
        case CT_I64: ((int *)dst)[i] = (int)((const int64_t *)src)[i]; break;
        case CT_BOOL_BYTE: ((int *)dst)[i] = ((const uint8_t *)src)[i] != 0; break;
        default: break;
        }
}

static void from_bridge(CType ct, const void *src, void *dst, size_t n) {
    for (size_t i = 0; i < n; i++) switch (ct) {
        case CT_I64: ((int64_t *)dst)[i] = ((const int *)src)[i]; break;
        case CT_BOOL_BYTE: ((uint8_t *)dst)[i] = ((const int *)src)[i] != 0; break;
        default: break;
        }
}

/* the host's C type differs from the bridge's (FMI 3.0 Int64 and bool) */
static int converted(CType ct) { return ct == CT_I64 || ct == CT_BOOL_BYTE; }

int inst_get(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             void *values) {
    if (!inst_state_ok(in, fn, MASK_GET)) return ST_ERROR_STATUS;
    int bad;
    int direct = check_refs(in, fn, type, idx, n, values, 0, &bad);
    if (bad != ST_OK) return bad;
    if (!direct) {
        if (type == QCB_STRING) free_strings(in);
        void *buf = converted(ct) ? calloc(n ? n : 1, bridge_size(type)) : values;
        int s = api->get(in->handle, type, idx, n, buf, bridge_log, in);
        if (buf != values) {
            from_bridge(ct, buf, values, n);
            free(buf);
        }
        if (type == QCB_STRING && s == ST_OK) { /* kept until the next string get */
            in->strings = calloc(n ? n : 1, sizeof(char *));
            in->nstrings = n;
            for (size_t i = 0; i < n; i++) in->strings[i] = ((char **)values)[i];
        }
        return inst_status(in, s);
    }
    void *const *addr = in->t.address;
    const uint8_t *elem = in->t.element;
    for (size_t i = 0; i < n; i++) {
        const void *p = addr[idx[i]];
        int64_t iv = 0;
        double dv = 0.0;
        switch (elem[idx[i]] & 0x7f) {
        case QCB_ELEM_F64: dv = *(const double *)p; break;
        case QCB_ELEM_I64: iv = *(const int64_t *)p; break;
        case QCB_ELEM_I32: iv = *(const int32_t *)p; break;
        case QCB_ELEM_BOOL: iv = *(const uint8_t *)p != 0; break;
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

int inst_set(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             const void *values) {
    if (!inst_state_ok(in, fn, MASK_SET)) return ST_ERROR_STATUS;
    int bad;
    int direct = check_refs(in, fn, type, idx, n, values, 1, &bad);
    if (bad != ST_OK) return bad;
    if (ct == CT_F64)  /* NaN never; an infinity only for a parameter (ground.mu = inf) */
        for (size_t i = 0; i < n; i++) {
            double v = ((const double *)values)[i];
            if (isnan(v) || (isinf(v) && in->t.causality[idx[i]] != CA_PARAMETER))
                return inst_illegal(in, fn, "%s = %g: not a finite number%s",
                                    in->t.name[idx[i]], v,
                                    isnan(v) ? "" : " (only a parameter may be infinite)");
        }
    if (!direct) {
        void *buf = converted(ct) ? calloc(n ? n : 1, bridge_size(type)) : NULL;
        if (buf) to_bridge(ct, values, buf, n);
        int s = api->set(in->handle, type, idx, n, buf ? buf : values, bridge_log, in);
        free(buf);
        return inst_status(in, s);
    }
    void *const *addr = in->t.address;
    const uint8_t *elem = in->t.element;
    for (size_t i = 0; i < n; i++) {
        void *p = addr[idx[i]];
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
        switch (elem[idx[i]] & 0x7f) {
        case QCB_ELEM_F64: *(double *)p = dv; break;
        case QCB_ELEM_I64: *(int64_t *)p = iv; break;
        case QCB_ELEM_I32: *(int32_t *)p = (int32_t)iv; break;
        case QCB_ELEM_BOOL: *(uint8_t *)p = iv != 0; break;
        }
    }
    return ST_OK;
}

/* ---------------------------------------------------------------- FMU state */

static Snapshot *checked(Inst *in, const char *fn, void *state) {
    Snapshot *s = state;
    if (!s) {
        inst_illegal(in, fn, "the FMU state is NULL");
        return NULL;
    }
    if (s->magic != SNAPSHOT_MAGIC) {
        inst_illegal(in, fn, "the FMU state was not made by this FMU's get or deserialize");
        return NULL;
    }
    return s;
}

int inst_state_get(Inst *in, const char *fn, void **state) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    if (!state) return inst_illegal(in, fn, "the FMU state pointer is NULL");
    Snapshot *s = NULL;
    if (*state) { /* "returned by a previous call": overwritten */
        if (!(s = checked(in, fn, *state))) return ST_ERROR_STATUS;
    }
    void *py = api->state_get(in->handle, bridge_log, in);
    if (!py) return inst_status(in, ST_ERROR_STATUS);
    if (!s) s = calloc(1, sizeof *s);
    else api->state_free(s->py);
    s->magic = SNAPSHOT_MAGIC;
    s->py = py;
    s->state = in->state;
    s->terminated = in->terminated;
    s->last_time = in->last_time;
    *state = s;
    return ST_OK;
}

int inst_state_set(Inst *in, const char *fn, void *state) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    Snapshot *s = checked(in, fn, state);
    if (!s) return ST_ERROR_STATUS;
    int r = api->state_set(in->handle, s->py, bridge_log, in);
    if (r > ST_WARNING) return inst_status(in, r == ST_DISCARD ? ST_ERROR_STATUS : r);
    in->state = s->state;
    in->terminated = s->terminated;
    in->last_time = s->last_time;
    return r;
}

int inst_state_free(Inst *in, const char *fn, void **state) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    if (!state) return inst_illegal(in, fn, "the FMU state pointer is NULL");
    if (!*state) return ST_OK; /* "If *FMUstate is NULL, the call is ignored" */
    Snapshot *s = checked(in, fn, *state);
    if (!s) return ST_ERROR_STATUS;
    api->state_free(s->py);
    s->magic = 0;
    free(s);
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

static int serialize(Inst *in, const char *fn, void *state, unsigned char **out, size_t *size) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    Snapshot *s = checked(in, fn, state);
    if (!s) return ST_ERROR_STATUS;
    size_t n = 0;
    unsigned char *payload = api->state_serialize(in->handle, s->py, &n, bridge_log, in);
    if (!payload) return inst_status(in, ST_ERROR_STATUS);
    Header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, "QCFS", 4);
    h.version = STATE_FORMAT_VERSION;
    snprintf(h.guid, sizeof h.guid, "%s", FMU_GUID);
    h.payload = (uint64_t)n;
    h.state = (int32_t)s->state;
    h.terminated = s->terminated;
    h.last_time = s->last_time;
    *size = sizeof h + n;
    *out = malloc(*size);
    memcpy(*out, &h, sizeof h);
    memcpy(*out + sizeof h, payload, n);
    free(payload);
    return ST_OK;
}

int inst_serialized_size(Inst *in, const char *fn, void *state, size_t *size) {
    if (!size) return inst_illegal(in, fn, "size is NULL");
    unsigned char *bytes = NULL;
    int r = serialize(in, fn, state, &bytes, size);
    free(bytes);
    return r;
}

int inst_serialize_into(Inst *in, const char *fn, const char *size_fn, void *state,
                        unsigned char *data, size_t size) {
    if (!data) return inst_illegal(in, fn, "serializedState is NULL");
    unsigned char *bytes = NULL;
    size_t n = 0;
    int r = serialize(in, fn, state, &bytes, &n);
    if (r != ST_OK) return r;
    if (size < n) {
        free(bytes);
        return inst_illegal(in, fn, "size %zu is less than %s's %zu", size, size_fn, n);
    }
    memcpy(data, bytes, n);
    free(bytes);
    return ST_OK;
}

int inst_deserialize(Inst *in, const char *fn, const unsigned char *data, size_t size,
                     void **state) {
    if (!inst_state_ok(in, fn, MASK_ALL_BUT_FATAL)) return ST_ERROR_STATUS;
    if (!data || !state) return inst_illegal(in, fn, "the serialized state or the FMU state "
                                             "pointer is NULL");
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
    if (h.state < 0 || h.state >= ST_COUNT || h.state == ST_FATAL)
        return inst_illegal(in, fn, "serialized machine state %d is not valid", (int)h.state);
    void *py = api->state_deserialize(in->handle, data + sizeof h, size - sizeof h, bridge_log,
                                      in);
    if (!py) return inst_status(in, ST_ERROR_STATUS);
    Snapshot *s = calloc(1, sizeof *s);
    s->magic = SNAPSHOT_MAGIC;
    s->py = py;
    s->state = (State)h.state;
    s->terminated = h.terminated;
    s->last_time = h.last_time;
    *state = s;
    return ST_OK;
}
