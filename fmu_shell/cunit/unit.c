/* The version-independent core of our C-law FMUs (unit.h).
 *
 * FMU state image (qcu_state_get, qcu_serialize, qcu_deserialize: one format): a fixed number
 * of bytes per FMU, all integers and doubles little-endian except the law's state block, which
 * is the law's struct as it lies in memory (plain doubles and int32, so a byte-order mark
 * guards it):
 *
 *   offset  bytes  field
 *        0      8  magic "QCUNITFS"
 *        8      4  format version (IMAGE_FORMAT)
 *       12      4  byte-order mark 0x01020304, written in this machine's byte order
 *       16     64  law name, NUL-padded
 *       80      4  law api_version
 *       84      4  law state_version
 *       88     64  model GUID, NUL-padded
 *      152      4  number of doubles     (layout.h: the value arrays)
 *      156      4  number of int32
 *      160      4  law params_size
 *      164      4  law state_size
 *      168      8  total size of the image
 *      176      4  machine state (permissions.h)
 *      180      4  flags: 1 terminated, 2 law initialized, 4 experiment set up
 *      184     48  last time, stop time, t0, h (doubles); steps per sample, steps done (u64)
 *      232         the doubles, the int32, then the law's state block
 *
 * Reading one refuses anything truncated, oversized, of another format version, byte order,
 * law, state_version, model GUID or size, with both values named; then every value is checked
 * (finite, Booleans 0 or 1, choices in range), the parameters as at the end of initialization
 * (bounds, law->init) and the law's block by law->check_state, in scratch blocks of the
 * instance, before anything of the instance changes.
 */
#include "unit.h"

#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layout.h"
#include "permissions.h"
#include "qc_utf8.h"
#include "unit_config.h"

#define SNAPSHOT_MAGIC 0x51435553u /* "QCUS" */
#define IMAGE_MAGIC "QCUNITFS"
#define IMAGE_FORMAT 1u
#define BYTE_ORDER_MARK 0x01020304u
#define IMAGE_NAME_LEN 64u
#define IMAGE_HEADER 176u
#define IMAGE_SHELL 56u
#define FLAG_TERMINATED 1u
#define FLAG_LAW_READY 2u
#define FLAG_SET_UP 4u
/* relative tolerance on the communication step and on the grid (docs/controllers-in-c.md) */
#define STEP_RTOL 1e-9

static const char *const CATEGORY[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                       "logStatusFatal", "logAll"};
#define N_CATEGORY (sizeof CATEGORY / sizeof CATEGORY[0])

static const char *const TYPE_NAME2[] = {"Real", "Integer", "Boolean", "String"};
static const char *const TYPE_NAME3[] = {"Float64", "Int64", "Boolean", "String"};

struct QcUnit {
    char *name;
    int fmi3;
    const char *const *state_names;
    const char *rules;
    QcuSink sink;
    void (*logger)(void);
    void *env;
    int logging_on, categories_named;
    unsigned char category_on[N_CATEGORY];
    int state;
    const QcLaw *law;
    QclCounts c;
    QclVar *vars;
    QclGroup *groups;
    size_t n_groups;
    double *reals;
    int32_t *ints;
    void *params, *law_state;
    /* scratch: an FMU state is checked here before it is accepted; a step's results */
    double *s_reals;
    int32_t *s_ints;
    void *s_params, *s_state;
    double *torque_new, *diag_new;
    /* the shell's state */
    int terminated, law_ready, set_up;
    double last_time, stop_time, t0, h;
    uint64_t every, n;
    size_t image_size;
    unsigned char *s_image; /* scratch: the instance's own image, checked before it is kept */
    int own_check;          /* checking its own image: a refusal is a failed save, not illegal */
    struct Snapshot *snapshots; /* every FMU state this instance made and did not free */
};

/* an FMU state: one image; on its instance's list until freed (freed with the instance) */
typedef struct Snapshot {
    uint32_t magic;
    size_t size;
    struct Snapshot *next;
    unsigned char bytes[];
} Snapshot;

/* ---------------------------------------------------------------- logging */

static const char *status_category(int s) {
    switch (s) {
    case QCU_WARNING: return "logStatusWarning";
    case QCU_DISCARD: return "logStatusDiscard";
    case QCU_ERROR: return "logStatusError";
    case QCU_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

static int wanted(const QcUnit *u, int status, const char *category) {
    if (status >= QCU_ERROR) return 1; /* errors always reach the host */
    if (!u->logging_on) return 0;
    if (!u->categories_named) return 1;
    for (size_t i = 0; i < N_CATEGORY; i++)
        if (u->category_on[i] && (!strcmp(CATEGORY[i], category) || !strcmp(CATEGORY[i], "logAll")))
            return 1;
    return 0;
}

static void emit(const QcUnit *u, int status, const char *message) {
    const char *category = status_category(status);
    if (u->logger && u->sink && wanted(u, status, category))
        u->sink(u, u->logger, u->env, status, category, message);
}

static void vlogf(const QcUnit *u, int status, const char *fmt, va_list ap) {
    char msg[1536];
    vsnprintf(msg, sizeof msg, fmt, ap);
    emit(u, status, msg);
}

void qcu_logf(QcUnit *u, int status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlogf(u, status, fmt, ap);
    va_end(ap);
}

static void to_error(QcUnit *u) {
    if (u->state != QCP_FATAL) u->state = QCP_ERROR;
}

int qcu_illegal(QcUnit *u, const char *fn, const char *fmt, ...) {
    char why[1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    if (u->own_check) { /* qcu_state_get: the host asked nothing illegal */
        qcu_logf(u, QCU_ERROR, "%s: the instance's state cannot be saved as one it could be "
                 "restored from: %s", fn, why);
        to_error(u);
        return QCU_ERROR;
    }
    qcu_logf(u, QCU_ERROR, "illegal call: %s in state %s: %s", fn, u->state_names[u->state],
             why);
    to_error(u);
    return QCU_ERROR;
}

/* a call that was legal but failed (a parameter the law refuses, a failed sample) */
static int failed(QcUnit *u, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static int failed(QcUnit *u, const char *fn, const char *fmt, ...) {
    char why[1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    qcu_logf(u, QCU_ERROR, "%s: %s", fn, why);
    to_error(u);
    return QCU_ERROR;
}

int qcu_allowed(QcUnit *u, const char *fn, int call) {
    if (qcp_allowed(call, u->state)) return 1;
    char allowed[320];
    size_t n = 0;
    allowed[0] = '\0';
    for (int s = 0; s < QCP_N_STATES; s++)
        if (qcp_allowed(call, s) && u->state_names[s]) {
            int w = snprintf(allowed + n, sizeof allowed - n, "%s%s", n ? ", " : "",
                             u->state_names[s]);
            if (w > 0 && (size_t)w < sizeof allowed - n) n += (size_t)w;
        }
    if (n == 0)
        qcu_illegal(u, fn, "allowed in no state of this FMU (%s)", u->rules);
    else
        qcu_illegal(u, fn, "allowed only in state(s) %s (%s)", allowed, u->rules);
    return 0;
}

int qcu_set_logging(QcUnit *u, const char *fn, int on, size_t n, const char *const names[]) {
    if (!qcu_allowed(u, fn, QCP_SET_DEBUG_LOGGING)) return QCU_ERROR;
    if (n && !names) return qcu_illegal(u, fn, "nCategories = %lu but categories is NULL",
                                        (unsigned long)n);
    unsigned char flags[N_CATEGORY];
    memset(flags, 0, sizeof flags);
    for (size_t i = 0; i < n; i++) {
        size_t k = 0;
        while (k < N_CATEGORY && (!names[i] || strcmp(names[i], CATEGORY[k]) != 0)) k++;
        char why[64];
        if (k == N_CATEGORY && names[i] && qc_utf8_problem(names[i], why, sizeof why))
            return qcu_illegal(u, fn, "log category %lu is not UTF-8 (%s)", (unsigned long)i,
                               why);
        if (k == N_CATEGORY)
            return qcu_illegal(u, fn, "unknown log category %.200s (see LogCategories in "
                               "modelDescription.xml)", names[i] ? names[i] : "NULL");
        flags[k] = 1;
    }
    memcpy(u->category_on, flags, sizeof flags);
    u->logging_on = on;
    u->categories_named = n > 0;
    return QCU_OK;
}

/* ---------------------------------------------------------------- values of one scalar */

static double real_of(const QcUnit *u, const double *reals, const int32_t *ints, size_t k) {
    const QclVar *v = &u->vars[k];
    return v->store == QCL_IN_REALS ? reals[v->slot] : (double)ints[v->slot];
}

/* the start value of scalar k into reals/ints: 0, or -1 with why */
static int load_start(QcUnit *u, size_t k, char *why, size_t n) {
    const QclVar *v = &u->vars[k];
    const QcuStart *s = &qcu_start[k];
    if (v->type == QCL_STRING) {
        const QcParam *p = &u->law->params[v->index];
        for (int32_t i = 0; s->string && i < p->n_choices; i++)
            if (!strcmp(s->string, p->choices[i])) {
                u->ints[v->slot] = i;
                return 0;
            }
        snprintf(why, n, "the start value %s of %s is none of the law's choices",
                 s->string ? s->string : "NULL", v->name);
        return -1;
    }
    if (v->store == QCL_IN_REALS) {
        u->reals[v->slot] = s->start;
        return 0;
    }
    if (!(s->start >= -2147483648.0 && s->start <= 2147483647.0) || s->start != floor(s->start)) {
        snprintf(why, n, "the start value %.17g of %s is not a 32-bit integer", s->start,
                 v->name);
        return -1;
    }
    u->ints[v->slot] = v->type == QCL_BOOLEAN ? (s->start != 0.0) : (int32_t)s->start;
    return 0;
}

static int load_starts(QcUnit *u, char *why, size_t n) {
    for (size_t k = 0; k < u->c.n_vars; k++)
        if (load_start(u, k, why, n) != 0) return -1;
    return 0;
}

/* the parameters of reals/ints checked against the description's bounds, written into the
 * law's block `params` and given to law->init (a fresh state into `state`): 0, or -1 with
 * why naming the parameter */
static int check_params(QcUnit *u, const double *reals, const int32_t *ints, void *params,
                        void *state, char *why, size_t n) {
    memset(params, 0, u->law->params_size);
    for (size_t k = 0; k < u->c.n_vars; k++) {
        const QclVar *v = &u->vars[k];
        if (v->role != QCL_PARAM) continue;
        const QcuStart *b = &qcu_start[k];
        const QcParam *p = &u->law->params[v->index];
        double x = real_of(u, reals, ints, k);
        if (isnan(x) || (isinf(x) && !(x > 0 && b->infinite_ok))) {
            snprintf(why, n, "parameter %s = %g: not a finite number", v->name, x);
            return -1;
        }
        if (b->has_min && x < b->min) {
            snprintf(why, n, "parameter %s = %.17g: below its minimum %.17g "
                     "(modelDescription.xml)", v->name, x, b->min);
            return -1;
        }
        if (b->has_max && x > b->max) {
            snprintf(why, n, "parameter %s = %.17g: above its maximum %.17g "
                     "(modelDescription.xml)", v->name, x, b->max);
            return -1;
        }
        if (v->store == QCL_IN_REALS)
            memcpy((unsigned char *)params + p->offset, &reals[v->slot], sizeof(double));
        else
            memcpy((unsigned char *)params + p->offset, &ints[v->slot], sizeof(int32_t));
    }
    char err[1024];
    err[0] = '\0';
    memset(state, 0, u->law->state_size);
    if (u->law->init(state, params, err, sizeof err) != QC_LAW_OK) {
        snprintf(why, n, "control law %s refused its parameters: %s", u->law->name,
                 err[0] ? err : "(no reason given)");
        return -1;
    }
    return 0;
}

/* ---------------------------------------------------------------- life cycle */

static void *zalloc(size_t n, size_t size) { return calloc(n ? n : 1, size); }

const char *qcu_instance_name(const QcUnit *u) { return u->name ? u->name : ""; }

static void fresh(QcUnit *u) {
    u->state = QCP_INSTANTIATED;
    u->terminated = u->law_ready = u->set_up = 0;
    u->last_time = u->t0 = u->h = 0.0;
    u->stop_time = INFINITY;
    u->every = u->n = 0;
    memset(u->params, 0, u->law->params_size);
    memset(u->law_state, 0, u->law->state_size);
}

void qcu_free(QcUnit *u) {
    if (!u) return;
    while (u->snapshots) { /* FMU states the host did not free go with the instance */
        Snapshot *s = u->snapshots;
        u->snapshots = s->next;
        s->magic = 0;
        free(s);
    }
    free(u->name);
    free(u->vars);
    free(u->groups);
    free(u->reals);
    free(u->ints);
    free(u->params);
    free(u->law_state);
    free(u->s_reals);
    free(u->s_ints);
    free(u->s_params);
    free(u->s_state);
    free(u->torque_new);
    free(u->diag_new);
    free(u->s_image);
    free(u);
}

QcUnit *qcu_new(const char *instance_name, int fmi3, QcuSink sink, void (*logger)(void),
                void *env, int logging_on) {
    const char *fn = fmi3 ? "fmi3InstantiateCoSimulation" : "fmi2Instantiate";
    QcUnit *u = calloc(1, sizeof *u);
    if (!u) return NULL; /* nowhere to say it: the logger needs an instance */
    u->fmi3 = fmi3;
    u->state_names = fmi3 ? QCP_STATE_NAMES_FMI3 : QCP_STATE_NAMES_FMI2;
    u->rules = fmi3 ? QCP_RULES_FMI3 : QCP_RULES_FMI2;
    u->sink = sink;
    u->logger = logger;
    u->env = env;
    u->logging_on = logging_on;
    u->state = QCP_INSTANTIATED;
    const char *name = instance_name ? instance_name : "";
    size_t len = strlen(name);
    char err[512];
    err[0] = '\0';
    if (qc_utf8_problem(name, err, sizeof err)) { /* the name goes into every log line */
        u->name = NULL;
        qcu_logf(u, QCU_ERROR, "%s: instanceName is not UTF-8 (%s)", fn, err);
        goto fail;
    }
    if (!(u->name = malloc(len + 1))) goto oom;
    memcpy(u->name, name, len + 1);
    u->law = qcu_law();
    if (qcl_count(u->law, &u->c, err, sizeof err) != 0) {
        qcu_logf(u, QCU_ERROR, "%s: %s", fn, err);
        goto fail;
    }
    const QcLaw *law = u->law;
    if (strlen(law->name) >= IMAGE_NAME_LEN || strlen(qcu_guid) >= IMAGE_NAME_LEN) {
        qcu_logf(u, QCU_ERROR, "%s: the law name %s or the GUID %s has %u or more characters",
                 fn, law->name, qcu_guid, IMAGE_NAME_LEN);
        goto fail;
    }
    if (strcmp(law->name, qcu_model_identifier) != 0) {
        qcu_logf(u, QCU_ERROR, "%s: this FMU (%s) was generated for another control law (%s)",
                 fn, qcu_model_identifier, law->name);
        goto fail;
    }
    size_t nv = u->c.n_vars;
    if (!(u->vars = zalloc(nv, sizeof *u->vars)) || !(u->groups = zalloc(nv, sizeof *u->groups))
        || !(u->reals = zalloc(u->c.n_reals, sizeof(double)))
        || !(u->ints = zalloc(u->c.n_ints, sizeof(int32_t)))
        || !(u->s_reals = zalloc(u->c.n_reals, sizeof(double)))
        || !(u->s_ints = zalloc(u->c.n_ints, sizeof(int32_t)))
        || !(u->params = zalloc(1, law->params_size))
        || !(u->s_params = zalloc(1, law->params_size))
        || !(u->law_state = zalloc(1, law->state_size))
        || !(u->s_state = zalloc(1, law->state_size))
        || !(u->torque_new = zalloc((size_t)law->n_torque, sizeof(double)))
        || !(u->diag_new = zalloc((size_t)law->n_diag, sizeof(double))))
        goto oom;
    if (qcl_layout(law, &u->c, u->vars, u->groups, &u->n_groups, err, sizeof err) != 0) {
        qcu_logf(u, QCU_ERROR, "%s: %s", fn, err);
        goto fail;
    }
    if (qcu_n_start != nv) {
        qcu_logf(u, QCU_ERROR, "%s: the generated start values list %lu variables, the law "
                 "%s has %lu (qc_unit_config.c of another build?)", fn,
                 (unsigned long)qcu_n_start, law->name, (unsigned long)nv);
        goto fail;
    }
    for (size_t k = 0; k < nv; k++)
        if (!qcu_start[k].name || strcmp(qcu_start[k].name, u->vars[k].name) != 0) {
            qcu_logf(u, QCU_ERROR, "%s: value reference %lu is %s in the generated start "
                     "values but %s for the law %s (qc_unit_config.c of another build?)", fn,
                     (unsigned long)k, qcu_start[k].name ? qcu_start[k].name : "NULL",
                     u->vars[k].name, law->name);
            goto fail;
        }
    u->image_size = IMAGE_HEADER + IMAGE_SHELL + 8 * u->c.n_reals + 4 * u->c.n_ints
                    + law->state_size;
    if (!(u->s_image = zalloc(1, u->image_size))) goto oom;
    fresh(u);
    if (load_starts(u, err, sizeof err) != 0) {
        qcu_logf(u, QCU_ERROR, "%s: %s", fn, err);
        goto fail;
    }
    return u;
oom:
    qcu_logf(u, QCU_ERROR, "%s: out of memory", fn);
fail:
    qcu_free(u);
    return NULL;
}

int qcu_setup(QcUnit *u, const char *fn, double start, int stop_defined, double stop) {
    if (!qcu_allowed(u, fn, u->fmi3 ? QCP_ENTER_INITIALIZATION : QCP_SETUP_EXPERIMENT))
        return QCU_ERROR;
    if (!isfinite(start)) return qcu_illegal(u, fn, "startTime %g is not finite", start);
    if (stop_defined && !(stop >= start))
        return qcu_illegal(u, fn, "stopTime %g before startTime %g", stop, start);
    u->t0 = u->last_time = start;
    u->stop_time = stop_defined ? stop : INFINITY;
    u->set_up = 1;
    return QCU_OK;
}

int qcu_enter_init(QcUnit *u, const char *fn) {
    if (!qcu_allowed(u, fn, QCP_ENTER_INITIALIZATION)) return QCU_ERROR;
    if (!u->set_up)
        return qcu_illegal(u, fn, "fmi2SetupExperiment must be called before (%s)", u->rules);
    u->state = QCP_INIT;
    return QCU_OK;
}

int qcu_exit_init(QcUnit *u, const char *fn) {
    if (!qcu_allowed(u, fn, QCP_EXIT_INITIALIZATION)) return QCU_ERROR;
    char why[1200], err[1024];
    if (check_params(u, u->reals, u->ints, u->params, u->law_state, why, sizeof why) != 0)
        return failed(u, fn, "%s", why);
    err[0] = '\0';
    if (u->law->reset(u->law_state, u->t0, u->reals + u->c.q_at, u->reals + u->c.dq_at, err,
                      sizeof err) != QC_LAW_OK)
        return failed(u, fn, "control law %s could not start at t0 = %.17g s: %s", u->law->name,
                      u->t0, err[0] ? err : "(no reason given)");
    u->law_ready = 1;
    u->every = u->n = 0;
    u->h = 0.0;
    u->state = QCP_STEP;
    qcu_logf(u, QCU_OK, "control law %s (C, state_version %lu) started at t0 = %.17g s",
             u->law->name, (unsigned long)u->law->state_version, u->t0);
    return QCU_OK;
}

int qcu_terminate(QcUnit *u, const char *fn) {
    if (!qcu_allowed(u, fn, QCP_TERMINATE)) return QCU_ERROR;
    u->state = QCP_TERMINATED;
    return QCU_OK;
}

int qcu_reset(QcUnit *u, const char *fn) {
    if (!qcu_allowed(u, fn, QCP_RESET)) return QCU_ERROR;
    char why[512];
    fresh(u);
    memset(u->category_on, 0, sizeof u->category_on);
    u->categories_named = 0;
    if (load_starts(u, why, sizeof why) != 0) return failed(u, fn, "%s", why);
    return QCU_OK;
}

double qcu_last_time(const QcUnit *u) { return u->last_time; }
int qcu_terminated(const QcUnit *u) { return u->terminated; }
int qcu_state(const QcUnit *u) { return u->state; }

/* the number of steps per sample: Ts / h, an integer n >= 1 within STEP_RTOL
 * (controller.params.check_sample_period): 0, or -1 with why */
static int steps_per_sample(double ts, double h, uint64_t *every, char *why, size_t n) {
    if (!(isfinite(ts) && ts > 0.0)) {
        snprintf(why, n, "sample period Ts = %.17g s: expected a number > 0", ts);
        return -1;
    }
    double ratio = ts / h;
    double k = floor(ratio + 0.5);
    if (!(k >= 1.0 && k < 9.0e15) || fabs(ratio - k) > STEP_RTOL * fmax(1.0, ratio)) {
        snprintf(why, n, "controller sample period Ts = %.17g s is not an integer multiple of "
                 "the communication step %.17g s (ratio %.9g)", ts, h, ratio);
        return -1;
    }
    *every = (uint64_t)k;
    return 0;
}

int qcu_do_step(QcUnit *u, const char *fn, double t, double h) {
    if (!qcu_allowed(u, fn, QCP_DO_STEP)) return QCU_ERROR;
    if (!isfinite(t) || !(h > 0) || !isfinite(h))
        return qcu_illegal(u, fn, "currentCommunicationPoint %g, communicationStepSize %g: the "
                           "step must be finite and > 0", t, h);
    double tol = STEP_RTOL * fmax(1.0, fabs(t));
    if (fabs(t - u->last_time) > tol)
        return qcu_illegal(u, fn, "currentCommunicationPoint %.17g differs from the FMU's time "
                           "%.17g (the end of the last step, or where a restored FMU state "
                           "was)", t, u->last_time);
    if (t + h > u->stop_time + tol)
        return qcu_illegal(u, fn, "a step to %.17g goes beyond the stopTime %.17g of the "
                           "experiment", t + h, u->stop_time);
    const QcLaw *law = u->law;
    char why[600];
    if (u->every == 0) {
        if (steps_per_sample(law->sample_period(u->params), h, &u->every, why, sizeof why) != 0)
            return failed(u, fn, "t = %.17g s: %s", t, why);
        u->h = h;
    } else if (fabs(h - u->h) > STEP_RTOL * u->h) {
        return failed(u, fn, "t = %.17g s: communication step changed from %.17g s to %.17g s; "
                      "the sample grid needs a fixed step", t, u->h, h);
    }
    double expected = u->t0 + (double)u->n * u->h;
    if (fabs(t - expected) > STEP_RTOL * fmax(1.0, fabs(expected)))
        return failed(u, fn, "do_step at t = %.17g s, expected t = %.17g s (fixed-step grid t0 "
                      "+ n h)", t, expected);
    if (u->n % u->every == 0) {
        char err[1024];
        err[0] = '\0';
        double *r = u->reals;
        if (law->step(u->law_state, t, r + u->c.q_at, r + u->c.dq_at, u->ints + u->c.contact_at,
                      r + u->c.command_at, u->torque_new, u->diag_new, err, sizeof err)
            != QC_LAW_OK)
            return failed(u, fn, "control law %s failed at t = %.6f s: %s", law->name, t,
                          err[0] ? err : "(no reason given)");
        for (int32_t i = 0; i < law->n_torque; i++)
            if (!isfinite(u->torque_new[i]))
                return failed(u, fn, "control law %s returned T[%ld] = %g at t = %.6f s: "
                              "torques must be finite", law->name, (long)i + 1,
                              u->torque_new[i], t);
        for (int32_t i = 0; i < law->n_diag; i++) {
            double d = u->diag_new[i];
            if (law->diag[i].kind == QC_INTEGER
                && !(d >= -2147483648.0 && d <= 2147483647.0 && d == floor(d)))
                return failed(u, fn, "control law %s returned %s = %g at t = %.6f s: not a "
                              "32-bit integer", law->name, law->diag[i].name, d, t);
        }
        memcpy(r + u->c.torque_at, u->torque_new, (size_t)law->n_torque * sizeof(double));
        if (law->n_diag > 0)
            memcpy(r + u->c.diag_at, u->diag_new, (size_t)law->n_diag * sizeof(double));
    }
    u->n++;
    u->last_time = t + h;
    u->terminated = 0;
    return QCU_OK;
}

/* ---------------------------------------------------------------- get and set */

static const char *type_name(const QcUnit *u, int type) {
    return (u->fmi3 ? TYPE_NAME3 : TYPE_NAME2)[type];
}

/* whether the host's value i (of C type ct) is legal for scalar k: NULL, or why not */
static const char *bad_value(const QcUnit *u, size_t k, int ct, const void *values, size_t i,
                             char *buf, size_t n) {
    const QclVar *v = &u->vars[k];
    switch (ct) {
    case QCU_CT_F64: {
        double x = ((const double *)values)[i];
        if (isnan(x)) return "not a number (NaN)";
        if (isinf(x) && !(v->role == QCL_PARAM && x > 0 && qcu_start[k].infinite_ok))
            return v->role == QCL_PARAM ? "infinite (this parameter must be finite)"
                                        : "infinite (an input must be finite)";
        return NULL;
    }
    case QCU_CT_I64: {
        int64_t x = ((const int64_t *)values)[i];
        if (x < INT32_MIN || x > INT32_MAX) {
            snprintf(buf, n, "%lld is outside the range of this FMU's integers (32 bits)",
                     (long long)x);
            return buf;
        }
        return NULL;
    }
    case QCU_CT_STRING: {
        const char *s = ((const char *const *)values)[i];
        if (!s) return "the string is NULL";
        char why[64];
        if (qc_utf8_problem(s, why, sizeof why)) {
            snprintf(buf, n, "the string is not UTF-8 (%s)", why);
            return buf;
        }
        const QcParam *p = &u->law->params[v->index];
        size_t w = 0;
        for (int32_t c = 0; c < p->n_choices; c++) {
            if (!strcmp(s, p->choices[c])) return NULL;
        }
        int m = snprintf(buf, n, "\"%.200s\" is none of the choices", s);
        w = m > 0 ? (size_t)m : 0;
        for (int32_t c = 0; c < p->n_choices && w < n; c++) {
            m = snprintf(buf + w, n - w, "%s%s", c ? ", " : " ", p->choices[c]);
            if (m > 0) w += (size_t)m;
        }
        return buf;
    }
    default: return NULL;
    }
}

static void get_scalar(const QcUnit *u, size_t k, int ct, void *values, size_t i) {
    const QclVar *v = &u->vars[k];
    double x = real_of(u, u->reals, u->ints, k);
    switch (ct) {
    case QCU_CT_F64: ((double *)values)[i] = x; break;
    case QCU_CT_INT: ((int *)values)[i] = (int)x; break;
    case QCU_CT_I64: ((int64_t *)values)[i] = (int64_t)x; break;
    case QCU_CT_BOOL_INT: ((int *)values)[i] = x != 0.0; break;
    case QCU_CT_BOOL_BYTE: ((bool *)values)[i] = x != 0.0; break;
    case QCU_CT_STRING:
        ((const char **)values)[i] = u->law->params[v->index].choices[u->ints[v->slot]];
        break;
    default: break;
    }
}

static void set_scalar(QcUnit *u, size_t k, int ct, const void *values, size_t i) {
    const QclVar *v = &u->vars[k];
    int32_t iv = 0;
    switch (ct) {
    case QCU_CT_F64: u->reals[v->slot] = ((const double *)values)[i]; return;
    case QCU_CT_INT: iv = (int32_t)((const int *)values)[i]; break;
    case QCU_CT_I64: iv = (int32_t)((const int64_t *)values)[i]; break;
    case QCU_CT_BOOL_INT: iv = ((const int *)values)[i] != 0; break;
    case QCU_CT_BOOL_BYTE: iv = ((const bool *)values)[i] ? 1 : 0; break;
    case QCU_CT_STRING: {
        const char *s = ((const char *const *)values)[i];
        const QcParam *p = &u->law->params[v->index];
        for (int32_t c = 0; c < p->n_choices; c++)
            if (!strcmp(s, p->choices[c])) iv = c;
        break;
    }
    default: break;
    }
    u->ints[v->slot] = iv;
}

/* FMI 3.0: value reference r is the independent variable time */
static int is_time(const QcUnit *u, uint32_t r) { return u->fmi3 && (size_t)r == u->n_groups; }

/* every check of a get or set, before any value moves: 0, or an illegal call's status.
 * `in`: the host's values of a set (NULL for a get) */
static int check_access(QcUnit *u, const char *fn, int type, int ct, const uint32_t vr[],
                        size_t nvr, const void *in, int values_null, size_t n_values,
                        int setting) {
    if (nvr > 0 && !vr)
        return qcu_illegal(u, fn, "%lu value references but valueReferences is NULL",
                           (unsigned long)nvr);
    size_t total = 0, limit = u->fmi3 ? u->n_groups : u->c.n_vars;
    for (size_t i = 0; i < nvr; i++) { /* value references and types */
        size_t r = vr[i];
        if (is_time(u, vr[i])) {
            if (setting || type != QCL_REAL)
                return qcu_illegal(u, fn, "time (value reference %lu) is the independent "
                                   "variable: a Float64 that can only be read",
                                   (unsigned long)r);
            total++;
            continue;
        }
        if (r >= limit)
            return qcu_illegal(u, fn, "value reference %lu is none of this FMU's (0..%lu)",
                               (unsigned long)r, (unsigned long)(limit - 1 + (size_t)u->fmi3));
        size_t first = u->fmi3 ? u->groups[r].first : r;
        const QclVar *v = &u->vars[first];
        if (v->type != type)
            return qcu_illegal(u, fn, "%s is of type %s, not %s",
                               u->fmi3 ? u->groups[r].name : v->name, type_name(u, v->type),
                               type_name(u, type));
        total += u->fmi3 ? u->groups[r].count : 1;
    }
    if (total != n_values)
        return qcu_illegal(u, fn, "nValues = %lu, but the %lu value references have %lu "
                           "values", (unsigned long)n_values, (unsigned long)nvr,
                           (unsigned long)total);
    if (n_values > 0 && values_null)
        return qcu_illegal(u, fn, "%lu values but the values array is NULL",
                           (unsigned long)n_values);
    if (!setting) return 0;
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) { /* what may be set, and the values */
        size_t first = u->fmi3 ? u->groups[vr[i]].first : vr[i];
        size_t count = u->fmi3 ? u->groups[vr[i]].count : 1;
        for (size_t j = 0; j < count; j++, at++) {
            const QclVar *v = &u->vars[first + j];
            const char *why = qcp_set_violation(u->state, v->causality, v->variability,
                                                v->initial, u->fmi3);
            if (why)
                return qcu_illegal(u, fn, "%s (causality %s): %s", v->name,
                                   QCP_CAUSALITY_NAMES[v->causality], why);
            char buf[400];
            why = bad_value(u, first + j, ct, in, at, buf, sizeof buf);
            if (why)
                return qcu_illegal(u, fn, "%s = value %lu of the call: %s", v->name,
                                   (unsigned long)at, why);
        }
    }
    return 0;
}

int qcu_get(QcUnit *u, const char *fn, int type, int ctype, const uint32_t vr[], size_t nvr,
            void *values, size_t n_values) {
    if (!qcu_allowed(u, fn, QCP_GET)) return QCU_ERROR;
    int s = check_access(u, fn, type, ctype, vr, nvr, NULL, values == NULL, n_values, 0);
    if (s) return s;
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (is_time(u, vr[i])) {
            ((double *)values)[at++] = u->last_time;
            continue;
        }
        size_t first = u->fmi3 ? u->groups[vr[i]].first : vr[i];
        size_t count = u->fmi3 ? u->groups[vr[i]].count : 1;
        for (size_t j = 0; j < count; j++, at++) get_scalar(u, first + j, ctype, values, at);
    }
    return QCU_OK;
}

int qcu_set(QcUnit *u, const char *fn, int type, int ctype, const uint32_t vr[], size_t nvr,
            const void *values, size_t n_values) {
    if (!qcu_allowed(u, fn, QCP_SET)) return QCU_ERROR;
    int s = check_access(u, fn, type, ctype, vr, nvr, values, values == NULL, n_values, 1);
    if (s) return s;
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t first = u->fmi3 ? u->groups[vr[i]].first : vr[i];
        size_t count = u->fmi3 ? u->groups[vr[i]].count : 1;
        for (size_t j = 0; j < count; j++, at++) set_scalar(u, first + j, ctype, values, at);
    }
    return QCU_OK;
}

int qcu_no_such_type(QcUnit *u, const char *fn, int setting, const char *type, size_t nvr,
                     const uint32_t vr[]) {
    if (!qcu_allowed(u, fn, setting ? QCP_SET : QCP_GET)) return QCU_ERROR;
    if (nvr == 0) return QCU_OK;
    if (!vr) return qcu_illegal(u, fn, "%lu value references but valueReferences is NULL",
                                (unsigned long)nvr);
    return qcu_illegal(u, fn, "this FMU has no %s variables (value reference %lu)", type,
                       (unsigned long)vr[0]);
}

/* ---------------------------------------------------------------- FMU state image */

static void put_u32(unsigned char *p, uint32_t x) {
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(x >> (8 * i));
}
static void put_u64(unsigned char *p, uint64_t x) {
    for (int i = 0; i < 8; i++) p[i] = (unsigned char)(x >> (8 * i));
}
static void put_f64(unsigned char *p, double x) {
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    put_u64(p, bits);
}
static uint32_t get_u32(const unsigned char *p) {
    uint32_t x = 0;
    for (int i = 3; i >= 0; i--) x = (x << 8) | p[i];
    return x;
}
static uint64_t get_u64(const unsigned char *p) {
    uint64_t x = 0;
    for (int i = 7; i >= 0; i--) x = (x << 8) | p[i];
    return x;
}
static double get_f64(const unsigned char *p) {
    uint64_t bits = get_u64(p);
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}
static void put_text(unsigned char *p, const char *s) {
    memset(p, 0, IMAGE_NAME_LEN);
    memcpy(p, s, strlen(s)); /* shorter than IMAGE_NAME_LEN: checked in qcu_new */
}
/* a NUL-padded text field into out (IMAGE_NAME_LEN + 1 bytes), printable or '?' */
static void get_text(const unsigned char *p, char *out) {
    size_t i = 0;
    for (; i < IMAGE_NAME_LEN && p[i]; i++) out[i] = (p[i] >= 32 && p[i] < 127) ? (char)p[i] : '?';
    out[i] = '\0';
}

static void encode(const QcUnit *u, unsigned char *b) {
    const QcLaw *law = u->law;
    memset(b, 0, u->image_size);
    memcpy(b, IMAGE_MAGIC, 8);
    put_u32(b + 8, IMAGE_FORMAT);
    uint32_t mark = BYTE_ORDER_MARK;
    memcpy(b + 12, &mark, 4);
    put_text(b + 16, law->name);
    put_u32(b + 80, law->api_version);
    put_u32(b + 84, law->state_version);
    put_text(b + 88, qcu_guid);
    put_u32(b + 152, (uint32_t)u->c.n_reals);
    put_u32(b + 156, (uint32_t)u->c.n_ints);
    put_u32(b + 160, (uint32_t)law->params_size);
    put_u32(b + 164, (uint32_t)law->state_size);
    put_u64(b + 168, (uint64_t)u->image_size);
    unsigned char *s = b + IMAGE_HEADER;
    put_u32(s, (uint32_t)u->state);
    put_u32(s + 4, (u->terminated ? FLAG_TERMINATED : 0u) | (u->law_ready ? FLAG_LAW_READY : 0u)
                       | (u->set_up ? FLAG_SET_UP : 0u));
    put_f64(s + 8, u->last_time);
    put_f64(s + 16, u->stop_time);
    put_f64(s + 24, u->t0);
    put_f64(s + 32, u->h);
    put_u64(s + 40, u->every);
    put_u64(s + 48, u->n);
    unsigned char *v = s + IMAGE_SHELL;
    for (size_t i = 0; i < u->c.n_reals; i++, v += 8) put_f64(v, u->reals[i]);
    for (size_t i = 0; i < u->c.n_ints; i++, v += 4) put_u32(v, (uint32_t)u->ints[i]);
    memcpy(v, u->law_state, law->state_size);
}

/* the image data[size] checked in the scratch blocks and, when apply, made the instance's
 * state: QCU_OK, or an illegal call's status (logged) */
static int decode(QcUnit *u, const char *fn, const unsigned char *b, size_t size, int apply) {
    const QcLaw *law = u->law;
    const size_t expected = u->image_size;
    if (size < IMAGE_HEADER)
        return qcu_illegal(u, fn, "%lu bytes: truncated (an FMU state of %s has %lu bytes, its "
                           "header alone %u)", (unsigned long)size, law->name,
                           (unsigned long)expected, IMAGE_HEADER);
    if (memcmp(b, IMAGE_MAGIC, 8) != 0)
        return qcu_illegal(u, fn, "the bytes are no FMU state of a quadcosim C-law FMU (they "
                           "do not start with %s)", IMAGE_MAGIC);
    uint32_t format = get_u32(b + 8);
    if (format != IMAGE_FORMAT)
        return qcu_illegal(u, fn, "FMU state format version %lu; this FMU reads version %u",
                           (unsigned long)format, IMAGE_FORMAT);
    uint32_t mark;
    memcpy(&mark, b + 12, 4);
    if (mark != BYTE_ORDER_MARK)
        return qcu_illegal(u, fn, "the FMU state was made on a machine of another byte order");
    char text[IMAGE_NAME_LEN + 1];
    get_text(b + 16, text);
    if (strcmp(text, law->name) != 0)
        return qcu_illegal(u, fn, "the FMU state is of control law %s; this FMU's law is %s",
                           text, law->name);
    uint32_t api = get_u32(b + 80), version = get_u32(b + 84);
    if (api != law->api_version || version != law->state_version)
        return qcu_illegal(u, fn, "the FMU state is of control law %s with api_version %lu, "
                           "state_version %lu; this FMU's law has api_version %lu, "
                           "state_version %lu", text, (unsigned long)api,
                           (unsigned long)version, (unsigned long)law->api_version,
                           (unsigned long)law->state_version);
    get_text(b + 88, text);
    if (strcmp(text, qcu_guid) != 0)
        return qcu_illegal(u, fn, "the FMU state is of the model with GUID %s; this FMU's GUID "
                           "is %s", text, qcu_guid);
    uint32_t nr = get_u32(b + 152), ni = get_u32(b + 156), ps = get_u32(b + 160),
             ss = get_u32(b + 164);
    if (nr != u->c.n_reals || ni != u->c.n_ints || ps != law->params_size
        || ss != law->state_size)
        return qcu_illegal(u, fn, "the FMU state holds %lu doubles, %lu integers, %lu "
                           "parameter and %lu state bytes; this FMU has %lu, %lu, %lu and %lu",
                           (unsigned long)nr, (unsigned long)ni, (unsigned long)ps,
                           (unsigned long)ss, (unsigned long)u->c.n_reals,
                           (unsigned long)u->c.n_ints, (unsigned long)law->params_size,
                           (unsigned long)law->state_size);
    uint64_t declared = get_u64(b + 168);
    if (declared != expected)
        return qcu_illegal(u, fn, "the FMU state declares %llu bytes; this FMU's have %lu",
                           (unsigned long long)declared, (unsigned long)expected);
    if (size != expected)
        return qcu_illegal(u, fn, "%lu bytes: %s (an FMU state of %s has %lu bytes)",
                           (unsigned long)size, size < expected ? "truncated" : "oversized",
                           law->name, (unsigned long)expected);
    /* the shell's state */
    const unsigned char *s = b + IMAGE_HEADER;
    uint32_t mode = get_u32(s), flags = get_u32(s + 4);
    double last = get_f64(s + 8), stop = get_f64(s + 16), t0 = get_f64(s + 24),
           h = get_f64(s + 32);
    uint64_t every = get_u64(s + 40), n = get_u64(s + 48);
    int ready = (flags & FLAG_LAW_READY) != 0;
    if (mode >= QCP_N_STATES || mode == QCP_FATAL || mode == QCP_CONFIGURATION
        || mode == QCP_STEP_CANCELED)
        return qcu_illegal(u, fn, "FMU state: machine state %lu is none this FMU can be in",
                           (unsigned long)mode);
    if (flags & ~(FLAG_TERMINATED | FLAG_LAW_READY | FLAG_SET_UP))
        return qcu_illegal(u, fn, "FMU state: unknown flags 0x%lx", (unsigned long)flags);
    if ((mode == QCP_STEP || mode == QCP_STEP_FAILED || mode == QCP_TERMINATED) && !ready)
        return qcu_illegal(u, fn, "FMU state: in state %s but the law was never initialized",
                           u->state_names[mode]);
    if (!isfinite(last) || !isfinite(t0) || isnan(stop) || !(h >= 0.0) || !isfinite(h)
        || (every > 0) != (h > 0.0) || every > 9000000000000000ull)
        return qcu_illegal(u, fn, "FMU state: inconsistent time grid (time %g, stop %g, t0 %g, "
                           "h %g, %llu steps per sample)", last, stop, t0, h,
                           (unsigned long long)every);
    /* the values, into the scratch arrays */
    const unsigned char *v = s + IMAGE_SHELL;
    for (size_t i = 0; i < u->c.n_reals; i++, v += 8) u->s_reals[i] = get_f64(v);
    for (size_t i = 0; i < u->c.n_ints; i++, v += 4) u->s_ints[i] = (int32_t)get_u32(v);
    for (size_t k = 0; k < u->c.n_vars; k++) {
        const QclVar *var = &u->vars[k];
        double x = real_of(u, u->s_reals, u->s_ints, k);
        int bad = 0;
        if (var->type == QCL_BOOLEAN) bad = x != 0.0 && x != 1.0;
        else if (var->type == QCL_STRING)
            bad = x < 0 || x >= (double)u->law->params[var->index].n_choices;
        else if (isnan(x)) bad = 1;
        else if (isinf(x)) bad = !(var->role == QCL_PARAM && x > 0 && qcu_start[k].infinite_ok);
        if (!bad && var->type == QCL_INTEGER && var->store == QCL_IN_REALS)
            bad = !(x >= -2147483648.0 && x <= 2147483647.0 && x == floor(x));
        if (bad) return qcu_illegal(u, fn, "FMU state: %s = %g is not a value it can have",
                                    var->name, x);
    }
    /* the law's block: its parameters as at the end of initialization, then its state */
    if (ready) {
        char why[1200], err[1024];
        if (check_params(u, u->s_reals, u->s_ints, u->s_params, u->s_state, why, sizeof why))
            return qcu_illegal(u, fn, "FMU state: %s", why);
        memcpy(u->s_state, v, law->state_size);
        err[0] = '\0';
        if (law->check_state(u->s_state, u->s_params, err, sizeof err) != QC_LAW_OK)
            return qcu_illegal(u, fn, "FMU state: control law %s cannot continue from it: %s",
                               law->name, err[0] ? err : "(no reason given)");
    }
    if (!apply) return QCU_OK;
    memcpy(u->reals, u->s_reals, u->c.n_reals * sizeof(double));
    memcpy(u->ints, u->s_ints, u->c.n_ints * sizeof(int32_t));
    if (ready) {
        memcpy(u->params, u->s_params, law->params_size);
        memcpy(u->law_state, u->s_state, law->state_size);
    } else {
        memset(u->params, 0, law->params_size);
        memset(u->law_state, 0, law->state_size);
    }
    u->state = (int)mode;
    u->terminated = (flags & FLAG_TERMINATED) != 0;
    u->law_ready = ready;
    u->set_up = (flags & FLAG_SET_UP) != 0;
    u->last_time = last;
    u->stop_time = stop;
    u->t0 = t0;
    u->h = h;
    u->every = every;
    u->n = n;
    return QCU_OK;
}

/* ---------------------------------------------------------------- FMU state objects */

/* the instance's own FMU state `state` (found on its list: never read through a pointer it
 * did not make), or NULL after an illegal call */
static Snapshot *ours(QcUnit *u, const char *fn, void *state) {
    if (!state) {
        qcu_illegal(u, fn, "the FMU state is NULL");
        return NULL;
    }
    for (Snapshot *s = u->snapshots; s; s = s->next)
        if ((void *)s == state) return s;
    qcu_illegal(u, fn, "the FMU state was not made by this instance's get or deserialize "
                "function (or is freed)");
    return NULL;
}

static Snapshot *new_snapshot(QcUnit *u, const char *fn) {
    Snapshot *s = malloc(sizeof *s + u->image_size);
    if (!s) {
        failed(u, fn, "out of memory for an FMU state of %lu bytes",
               (unsigned long)u->image_size);
        return NULL;
    }
    s->magic = SNAPSHOT_MAGIC;
    s->size = u->image_size;
    s->next = u->snapshots;
    u->snapshots = s;
    return s;
}

int qcu_state_get(QcUnit *u, const char *fn, void **state) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    if (!state) return qcu_illegal(u, fn, "the FMU state pointer is NULL");
    Snapshot *s = NULL;
    if (*state && !(s = ours(u, fn, *state))) return QCU_ERROR; /* an earlier call's: reused */
    /* only a state it can be restored from is kept: its image is held to every rule of
     * qcu_state_set first (a law's state made non-finite by extreme inputs is refused here,
     * with Error, and the host's earlier state stays as it was) */
    encode(u, u->s_image);
    u->own_check = 1;
    int r = decode(u, fn, u->s_image, u->image_size, 0);
    u->own_check = 0;
    if (r != QCU_OK) return r;
    if (!s && !(s = new_snapshot(u, fn))) return QCU_ERROR;
    memcpy(s->bytes, u->s_image, u->image_size);
    *state = s;
    return QCU_OK;
}

int qcu_state_set(QcUnit *u, const char *fn, void *state) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    Snapshot *s = ours(u, fn, state);
    if (!s) return QCU_ERROR;
    return decode(u, fn, s->bytes, s->size, 1);
}

int qcu_state_free(QcUnit *u, const char *fn, void **state) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    if (!state) return qcu_illegal(u, fn, "the FMU state pointer is NULL");
    if (!*state) return QCU_OK; /* "if *FMUstate is NULL, the call is ignored" */
    Snapshot *s = ours(u, fn, *state);
    if (!s) return QCU_ERROR;
    for (Snapshot **p = &u->snapshots; *p; p = &(*p)->next)
        if (*p == s) {
            *p = s->next;
            break;
        }
    s->magic = 0;
    free(s);
    *state = NULL;
    return QCU_OK;
}

int qcu_serialized_size(QcUnit *u, const char *fn, void *state, size_t *size) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    if (!size) return qcu_illegal(u, fn, "size is NULL");
    if (!ours(u, fn, state)) return QCU_ERROR;
    *size = u->image_size;
    return QCU_OK;
}

int qcu_serialize(QcUnit *u, const char *fn, const char *size_fn, void *state,
                  unsigned char *data, size_t size) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    Snapshot *s = ours(u, fn, state);
    if (!s) return QCU_ERROR;
    if (!data) return qcu_illegal(u, fn, "serializedState is NULL");
    if (size < s->size)
        return qcu_illegal(u, fn, "size %lu is less than the %lu bytes %s gives",
                           (unsigned long)size, (unsigned long)s->size, size_fn);
    memcpy(data, s->bytes, s->size);
    return QCU_OK;
}

int qcu_deserialize(QcUnit *u, const char *fn, const unsigned char *data, size_t size,
                    void **state) {
    if (!qcu_allowed(u, fn, QCP_FMU_STATE)) return QCU_ERROR;
    if (!data || !state)
        return qcu_illegal(u, fn, "the serialized state or the FMU state pointer is NULL");
    Snapshot *s = NULL;
    if (*state && !(s = ours(u, fn, *state))) return QCU_ERROR; /* reused: no allocation */
    int r = decode(u, fn, data, size, 0);
    if (r != QCU_OK) return r;
    if (!s && !(s = new_snapshot(u, fn))) return QCU_ERROR;
    memcpy(s->bytes, data, size);
    *state = s;
    return QCU_OK;
}
