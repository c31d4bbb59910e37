/* A bridge without Python (fmu_shell/binary/bridge.h) for the sanitizer tests of the instance
 * layer: linked into MODEL.so built with -DQC_LINKED_BRIDGE, it lets ThreadSanitizer and
 * LeakSanitizer (and ASan/UBSan) drive instance.c, fmi2.c and fmi3.c with nothing
 * uninstrumented in the process.
 *
 * Its unit mirrors tests/fmus/qc_status_py_fmu.py (the same variables and modes), plus an
 * Int64 input `wide` that goes through get/set, an Integer parameter `k32` kept in 32 bits and
 * a Real output array q[1..2]:
 *
 *   0 u  Real input        1 mode Integer input    2 y Real output     3 flag Boolean output
 *   4 label String param   5 gain Real tunable     6 wide Integer input (through get/set)
 *   7 k32 Integer param (int32 element)            8, 9 q[1], q[2] Real outputs
 *
 * do_step: y += gain * u * h (mode 0); mode 1 Warning, 2 Discard, 3 Error, 4 Fatal, 5 Error as
 * an exception would, 6 ends the simulation (Discard), 7 logs a message with '%' signs.
 * Every place where the real bridge calls Python is a fail point (QcbHost.fail_point), and
 * every allocation goes through QcbHost.alloc, so an allocation-failure sweep walks the same
 * kind of paths as with Python.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bridge.h"

#define NS 10
#define ERR QCI_STATUS_ERROR

static const QcbHost *host;

typedef struct {
    double u, y, gain, q[2];
    int64_t mode, wide;
    int32_t k32;
    uint8_t flag;
    int terminated;
    char label[64];
} Values;

typedef struct {
    Values v;
} Handle;

static int fails(void) { return host->fail_point && host->fail_point(); }

static int failed(const char *fn, const char *what, QcbLog log, void *ctx) {
    char msg[256];
    snprintf(msg, sizeof msg, "%s: %s: MemoryError (stub bridge)", fn, what);
    if (log) log(ctx, ERR, "logStatusError", msg);
    return ERR;
}

static int init(const QcbHost *h, char *err, size_t errlen) {
    if (!h || h->version != QCI_VERSION || h->size != sizeof(QcbHost)) {
        snprintf(err, errlen, "stub bridge: host of another interface version");
        return -1;
    }
    host = h;
    return 0;
}

static int running(void) { return 1; }

static int start(const QcbPython *py, char *err, size_t errlen) {
    (void)py;
    snprintf(err, errlen, "stub bridge: no Python to start");
    return -1;
}

static const char *const NAMES[NS] = {"u", "mode", "y", "flag", "label", "gain", "wide", "k32",
                                      "q[1]", "q[2]"};
static const char CATEGORIES[] = "logAll\0logStatusWarning\0logStatusError";

static int fill_tables(Handle *h, QcbTables *t) {
    memset(t, 0, sizeof *t);
    Values *v = &h->v;
    const QciScalar S[NS] = {
        {(uintptr_t)&v->u, QCI_TYPE_REAL, QCI_CAUSALITY_INPUT, QCI_VARIABILITY_CONTINUOUS,
         QCI_INITIAL_NONE, QCI_ELEM_F64, 0, {0, 0}},
        {(uintptr_t)&v->mode, QCI_TYPE_INTEGER, QCI_CAUSALITY_INPUT, QCI_VARIABILITY_DISCRETE,
         QCI_INITIAL_NONE, QCI_ELEM_I64, 0, {0, 0}},
        {(uintptr_t)&v->y, QCI_TYPE_REAL, QCI_CAUSALITY_OUTPUT, QCI_VARIABILITY_CONTINUOUS,
         QCI_INITIAL_CALCULATED, QCI_ELEM_F64, 0, {0, 0}},
        {(uintptr_t)&v->flag, QCI_TYPE_BOOLEAN, QCI_CAUSALITY_OUTPUT, QCI_VARIABILITY_DISCRETE,
         QCI_INITIAL_CALCULATED, QCI_ELEM_BOOL, 0, {0, 0}},
        {0, QCI_TYPE_STRING, QCI_CAUSALITY_PARAMETER, QCI_VARIABILITY_FIXED, QCI_INITIAL_EXACT,
         QCI_ELEM_NONE, 0, {0, 0}},
        {0, QCI_TYPE_REAL, QCI_CAUSALITY_PARAMETER, QCI_VARIABILITY_TUNABLE, QCI_INITIAL_EXACT,
         QCI_ELEM_NONE, 0, {0, 0}},
        {0, QCI_TYPE_INTEGER, QCI_CAUSALITY_INPUT, QCI_VARIABILITY_DISCRETE, QCI_INITIAL_NONE,
         QCI_ELEM_NONE, 0, {0, 0}},
        {(uintptr_t)&v->k32, QCI_TYPE_INTEGER, QCI_CAUSALITY_PARAMETER, QCI_VARIABILITY_FIXED,
         QCI_INITIAL_EXACT, QCI_ELEM_I32, 0, {0, 0}},
        {(uintptr_t)&v->q[0], QCI_TYPE_REAL, QCI_CAUSALITY_OUTPUT, QCI_VARIABILITY_CONTINUOUS,
         QCI_INITIAL_CALCULATED, QCI_ELEM_F64, 0, {0, 0}},
        {(uintptr_t)&v->q[1], QCI_TYPE_REAL, QCI_CAUSALITY_OUTPUT, QCI_VARIABILITY_CONTINUOUS,
         QCI_INITIAL_CALCULATED, QCI_ELEM_F64, 0, {0, 0}},
    };
    size_t namelen = 0;
    for (int i = 0; i < NS; i++) namelen += strlen(NAMES[i]) + 1;
    if (fails()) return -1; /* the real bridge's call of SlaveHost.tables() */
    if (!(t->scalar = host->alloc(sizeof S)) || !(t->name = host->alloc(NS * sizeof(char *)))
        || !(t->name_block = host->alloc(namelen))
        || !(t->category = host->alloc(3 * sizeof(char *)))
        || !(t->category_block = host->alloc(sizeof CATEGORIES))
        || !(t->group = host->alloc(9 * sizeof(QciGroup))))
        goto fail;
    memcpy(t->scalar, S, sizeof S);
    char *p = t->name_block;
    for (int i = 0; i < NS; i++) {
        t->name[i] = p;
        memcpy(p, NAMES[i], strlen(NAMES[i]) + 1);
        p += strlen(NAMES[i]) + 1;
    }
    memcpy(t->category_block, CATEGORIES, sizeof CATEGORIES);
    t->category[0] = t->category_block;
    t->category[1] = t->category_block + 7;
    t->category[2] = t->category_block + 24;
    for (uint32_t j = 0; j < 8; j++) t->group[j] = (QciGroup){j, 1};
    t->group[8] = (QciGroup){8, 2};
    t->n = NS;
    t->ncategory = 3;
    t->ngroup = 9;
    return 0;
fail:
    host->release(t->scalar);
    host->release(t->name);
    host->release(t->name_block);
    host->release(t->category);
    host->release(t->category_block);
    host->release(t->group);
    memset(t, 0, sizeof *t);
    return -1;
}

static void fresh(Values *v) {
    memset(v, 0, sizeof *v);
    v->u = 1.0;
    v->gain = 1.0;
    v->k32 = 7;
    snprintf(v->label, sizeof v->label, "start");
}

static void *create(const char *resources, const char *module, const char *cls,
                    const char *instance, int visible, const char *site, QcbTables *t,
                    char *err, size_t errlen) {
    (void)resources, (void)module, (void)cls, (void)instance, (void)visible, (void)site;
    memset(t, 0, sizeof *t);
    const char *steps[] = {"adding the site directories", "import fmu_shell.host",
                           "creating the FMU's unit"};
    for (int i = 0; i < 3; i++)
        if (fails()) {
            snprintf(err, errlen, "%s: MemoryError (stub bridge)", steps[i]);
            return NULL;
        }
    Handle *h = host->alloc(sizeof *h);
    if (!h) {
        snprintf(err, errlen, "creating the FMU's unit: MemoryError (stub bridge)");
        return NULL;
    }
    memset(h, 0, sizeof *h);
    fresh(&h->v);
    if (fill_tables(h, t) != 0) {
        snprintf(err, errlen, "reading the FMU's variables: MemoryError (stub bridge)");
        host->release(h);
        return NULL;
    }
    return h;
}

static int tables(void *vh, QcbTables *t, const char *fn, QcbLog log, void *ctx) {
    if (fill_tables(vh, t) != 0) return failed(fn, "reading the FMU's variables", log, ctx);
    return QCI_STATUS_OK;
}

static int call(void *vh, int op, int nargs, const double *args, const char *fn, QcbLog log,
                void *ctx) {
    Handle *h = vh;
    if (op < 0 || op >= QCI_OP_COUNT || nargs < 0 || nargs > QCI_OP_MAX_ARGS) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: operation %d with %d arguments is none of the "
                 "interface's", fn, op, nargs);
        log(ctx, ERR, "logStatusError", msg);
        return ERR;
    }
    if (fails()) return failed(fn, "the unit's operation", log, ctx);
    if (op == QCI_OP_RESET) fresh(&h->v);
    if (op == QCI_OP_SETUP_EXPERIMENT && (nargs != 5 || !isfinite(args[0]))) return ERR;
    return QCI_STATUS_OK;
}

static int do_step(void *vh, double t, double step, int *terminated, const char *fn,
                   QcbLog log, void *ctx) {
    Handle *h = vh;
    Values *v = &h->v;
    *terminated = 0;
    if (fails() || fails()) return failed(fn, "the step's arguments", log, ctx);
    switch (v->mode) {
    case 1: log(ctx, QCI_STATUS_WARNING, "logStatusWarning", "mode 1: a warning"); return 1;
    case 2: return QCI_STATUS_DISCARD;
    case 3: log(ctx, ERR, "logStatusError", "mode 3: an error"); return ERR;
    case 4: log(ctx, QCI_STATUS_FATAL, "logStatusFatal", "mode 4: fatal"); return 4;
    case 5: log(ctx, ERR, "logStatusError", "do_step: ZeroDivisionError (stub)"); return ERR;
    case 6: *terminated = 1; return QCI_STATUS_DISCARD;
    case 7: log(ctx, QCI_STATUS_OK, "logAll", "100% of start at %d %s"); break;
    default: break;
    }
    v->y += v->gain * v->u * step;
    v->q[0] = v->y;
    v->q[1] = t + step;
    v->flag = v->y > 0.5;
    return QCI_STATUS_OK;
}

static int get(void *vh, int type, const uint32_t *vr, size_t n, void *values, const char *fn,
               QcbLog log, void *ctx) {
    Handle *h = vh;
    if (fails()) return failed(fn, "the unit's getter", log, ctx);
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 4: {
            char *s = fails() ? NULL : host->alloc(strlen(h->v.label) + 1);
            if (!s) {
                for (size_t k = 0; k < i; k++) host->release(((char **)values)[k]);
                for (size_t k = 0; k < n; k++) ((char **)values)[k] = NULL;
                return failed(fn, "a string", log, ctx);
            }
            memcpy(s, h->v.label, strlen(h->v.label) + 1);
            ((char **)values)[i] = s;
            break;
        }
        case 5: ((double *)values)[i] = h->v.gain; break;
        case 6: ((int64_t *)values)[i] = h->v.wide; break;
        default: /* block variables read through Python, as a unit that overrides get */
            if (type == QCI_TYPE_REAL) ((double *)values)[i] = vr[i] == 0 ? h->v.u : h->v.y;
            break;
        }
    }
    return QCI_STATUS_OK;
}

static int set(void *vh, int type, const uint32_t *vr, size_t n, const void *values,
               const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    (void)type;
    if (fails()) return failed(fn, "the unit's setter", log, ctx);
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 4: snprintf(h->v.label, sizeof h->v.label, "%s", ((const char *const *)values)[i]);
            break;
        case 5: h->v.gain = ((const double *)values)[i]; break;
        case 6: h->v.wide = ((const int64_t *)values)[i]; break;
        default: break;
        }
    }
    return QCI_STATUS_OK;
}

static void *state_get(void *vh, const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    Values *s = fails() ? NULL : host->alloc(sizeof *s);
    if (!s) {
        failed(fn, "the unit's state", log, ctx);
        return NULL;
    }
    *s = h->v;
    return s;
}

static int state_set(void *vh, void *state, const char *fn, QcbLog log, void *ctx) {
    Handle *h = vh;
    if (fails()) return failed(fn, "restoring the unit's state", log, ctx);
    h->v = *(const Values *)state;
    return QCI_STATUS_OK;
}

static void state_free(void *state) {
    if (state) host->release(state);
}

static const char MAGIC[8] = "STUBST1";

static unsigned char *state_serialize(void *vh, void *state, size_t prefix, size_t *size,
                                      const char *fn, QcbLog log, void *ctx) {
    (void)vh;
    unsigned char *out = fails() ? NULL : host->alloc(prefix + sizeof MAGIC + sizeof(Values));
    if (!out) {
        failed(fn, "serializing the unit's state", log, ctx);
        return NULL;
    }
    memcpy(out + prefix, MAGIC, sizeof MAGIC);
    memcpy(out + prefix + sizeof MAGIC, state, sizeof(Values));
    *size = prefix + sizeof MAGIC + sizeof(Values);
    return out;
}

static void *state_deserialize(void *vh, const unsigned char *data, size_t size, const char *fn,
                               QcbLog log, void *ctx) {
    (void)vh;
    if (fails()) {
        failed(fn, "deserializing the unit's state", log, ctx);
        return NULL;
    }
    if (size != sizeof MAGIC + sizeof(Values) || memcmp(data, MAGIC, sizeof MAGIC) != 0) {
        log(ctx, ERR, "logStatusError", "StateFormatError: not a state of the stub unit");
        return NULL;
    }
    Values *s = host->alloc(sizeof *s);
    if (!s) {
        failed(fn, "the unit's state", log, ctx);
        return NULL;
    }
    memcpy(s, data + sizeof MAGIC, sizeof *s);
    s->label[sizeof s->label - 1] = '\0';
    return s;
}

static void destroy(void *vh) { host->release(vh); }

static const QcbApi API = {
    QCI_VERSION, sizeof(QcbApi), sizeof(QcbTables), sizeof(QcbHost),
    init, running, start, create, tables, call, do_step, get, set,
    state_get, state_set, state_free, state_serialize, state_deserialize, destroy,
};

const QcbApi *qcb_api(void) { return &API; }
