/* Our FMU binary: the FMI 2.0 co-simulation API of a unit written in Python.
 *
 * This library (with python_start.c) has no Python symbols: a plain
 * dlopen(path, RTLD_NOW | RTLD_LOCAL) loads it in any process. It keeps each instance's FMI 2.0 state machine (section 4.2.4 of the standard:
 * an illegal call returns fmi2Error, puts the instance in its error state and is logged),
 * checks every value reference, type and the get/set rules by causality, variability and
 * initial, and copies values between the host's arrays and the unit's numpy arrays directly
 * (no Python object per value, no GIL). For everything the unit itself does it calls its
 * Python side through the bridge library (bridge.h), loaded at the first fmi2Instantiate
 * (python_start.h: the host's Python, or the one the FMU was built with).
 *
 * Compiled per FMU with -DMODEL_IDENTIFIER="..." -DFMU_GUID="..." (cosim/export/binary.py).
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "bridge.h"
#include "python_start.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif
#ifndef FMU_GUID
#error "compile with -DFMU_GUID=\"{...}\""
#endif

#define EXPORT __attribute__((visibility("default")))

/* ---------------------------------------------------------------- state machine */

typedef enum {
    ST_INSTANTIATED,
    ST_INIT,          /* initializationMode */
    ST_STEP_COMPLETE, /* slaveInitialized: stepComplete */
    ST_STEP_FAILED,   /* fmi2DoStep returned fmi2Discard */
    ST_STEP_CANCELED, /* never reached: fmi2DoStep never returns fmi2Pending */
    ST_TERMINATED,
    ST_ERROR,
    ST_FATAL,
    ST_COUNT
} State;

static const char *const STATE_NAME[ST_COUNT] = {
    "instantiated", "initializationMode", "stepComplete", "stepFailed",
    "stepCanceled", "terminated", "error", "fatal",
};

#define BIT(s) (1u << (s))
#define MASK_ALL_BUT_FATAL (BIT(ST_INSTANTIATED) | BIT(ST_INIT) | BIT(ST_STEP_COMPLETE) \
                            | BIT(ST_STEP_FAILED) | BIT(ST_STEP_CANCELED) | BIT(ST_TERMINATED) \
                            | BIT(ST_ERROR))
#define MASK_SETUP BIT(ST_INSTANTIATED)
#define MASK_ENTER_INIT BIT(ST_INSTANTIATED)
#define MASK_EXIT_INIT BIT(ST_INIT)
#define MASK_TERMINATE (BIT(ST_STEP_COMPLETE) | BIT(ST_STEP_FAILED))
#define MASK_GET (BIT(ST_INIT) | BIT(ST_STEP_COMPLETE) | BIT(ST_STEP_FAILED) \
                  | BIT(ST_STEP_CANCELED) | BIT(ST_TERMINATED) | BIT(ST_ERROR))
#define MASK_SET (BIT(ST_INSTANTIATED) | BIT(ST_INIT) | BIT(ST_STEP_COMPLETE))
#define MASK_DO_STEP BIT(ST_STEP_COMPLETE)
#define MASK_STATUS (BIT(ST_STEP_COMPLETE) | BIT(ST_STEP_FAILED) | BIT(ST_STEP_CANCELED) \
                     | BIT(ST_TERMINATED))

/* causality, variability, initial codes (fmu_shell/host.py) */
enum { CA_PARAMETER, CA_CALCULATED_PARAMETER, CA_INPUT, CA_OUTPUT, CA_LOCAL, CA_INDEPENDENT };
enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS };
enum { IN_NONE, IN_EXACT, IN_APPROX, IN_CALCULATED };
static const char *const CAUSALITY_NAME[] = {"parameter", "calculatedParameter", "input",
                                             "output", "local", "independent"};
static const char *const TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};
#define SET_ONLY_BY_PYTHON 0x80 /* element flag: the unit's setter has side effects */

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    unsigned char *category_on; /* per category of the tables, when categories were named */
    int categories_named;
    State state;
    void *handle; /* bridge handle */
    QcbTables t;
    double last_time; /* where the next fmi2DoStep must start */
    double stop_time; /* fmi2SetupExperiment's, or INFINITY */
    int set_up;       /* fmi2SetupExperiment was called */
    int terminated;
    char **strings; /* results of the last fmi2GetString */
    size_t nstrings;
} Instance;

typedef struct {
    unsigned magic;
    void *py;
    State state;
    int terminated;
    double last_time;
} Snapshot;
#define SNAPSHOT_MAGIC 0x51434653u /* "QCFS" */

/* ---------------------------------------------------------------- logging */

static const char *status_category(fmi2Status s) {
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int wanted(const Instance *in, int status, const char *category) {
    if (status >= fmi2Error) return 1; /* errors always reach the host */
    if (!in->logging_on) return 0;
    if (!in->categories_named) return 1;
    for (size_t i = 0; i < in->t.ncategory; i++)
        if (in->category_on[i]
            && (!strcmp(in->t.category[i], category) || !strcmp(in->t.category[i], "logAll")))
            return 1;
    return 0;
}

/* the logger's message is a printf format: every '%' goes as "%%" */
static void emit(Instance *in, int status, const char *category, const char *msg) {
    if (!in->cb.logger || !wanted(in, status, category)) return;
    size_t n = strlen(msg), extra = 0;
    for (size_t i = 0; i < n; i++) extra += msg[i] == '%';
    char stack[1024];
    char *buf = n + extra + 1 <= sizeof stack ? stack : malloc(n + extra + 1);
    if (!buf) return;
    char *o = buf;
    for (size_t i = 0; i < n; i++) {
        *o++ = msg[i];
        if (msg[i] == '%') *o++ = '%';
    }
    *o = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, (fmi2Status)status, category, buf);
    if (buf != stack) free(buf);
}

static void bridge_log(void *ctx, int status, const char *category, const char *message) {
    emit((Instance *)ctx, status, category, message);
}

static void logf_(Instance *in, fmi2Status status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void logf_(Instance *in, fmi2Status status, const char *fmt, ...) {
    char msg[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(in, status, status_category(status), msg);
}

/* an illegal call: fmi2Error, error state, logged */
static fmi2Status illegal(Instance *in, const char *fn, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static fmi2Status illegal(Instance *in, const char *fn, const char *fmt, ...) {
    char why[1536];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    logf_(in, fmi2Error, "illegal call: %s in state %s: %s", fn, STATE_NAME[in->state], why);
    if (in->state != ST_FATAL) in->state = ST_ERROR;
    return fmi2Error;
}

static int state_ok(Instance *in, const char *fn, unsigned mask) {
    if (mask & BIT(in->state)) return 1;
    char allowed[256];
    size_t n = 0;
    allowed[0] = '\0';
    for (int s = 0; s < ST_COUNT; s++)
        if (mask & BIT(s)) {
            int w = snprintf(allowed + n, sizeof allowed - n, "%s%s", n ? ", " : "",
                             STATE_NAME[s]);
            if (w > 0 && (size_t)w < sizeof allowed - n) n += (size_t)w;
        }
    illegal(in, fn, "allowed only in state(s) %s (FMI 2.0 section 4.2.4)", allowed);
    return 0;
}

/* ---------------------------------------------------------------- instances */

static void free_tables(QcbTables *t) {
    free(t->type);
    free(t->causality);
    free(t->variability);
    free(t->initial);
    free(t->element);
    free(t->address);
    if (t->name) free(t->name[0]);
    free(t->name);
    if (t->category && t->ncategory) free(t->category[0]);
    free(t->category);
    memset(t, 0, sizeof *t);
}

static void free_strings(Instance *in) {
    for (size_t i = 0; i < in->nstrings; i++) free(in->strings[i]);
    free(in->strings);
    in->strings = NULL;
    in->nstrings = 0;
}

static void free_instance(Instance *in) {
    if (in->handle && api) api->destroy(in->handle);
    free_tables(&in->t);
    free_strings(in);
    free(in->category_on);
    free(in->name);
    free(in);
}

static fmi2Status from_python(Instance *in, int status) {
    if (status == fmi2Error && in->state != ST_FATAL) in->state = ST_ERROR;
    if (status == fmi2Fatal) in->state = ST_FATAL;
    return (fmi2Status)status;
}

static int new_tables(Instance *in) {
    QcbTables t;
    memset(&t, 0, sizeof t);
    if (api->tables(in->handle, &t, bridge_log, in) != 0) return -1;
    free_tables(&in->t);
    in->t = t;
    free(in->category_on);
    in->category_on = calloc(t.ncategory ? t.ncategory : 1, 1);
    in->categories_named = 0;
    return 0;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->name = strdup(instanceName ? instanceName : "");
    if (functions) in->cb = *functions;
    in->logging_on = loggingOn != fmi2False;
    in->state = ST_INSTANTIATED;
    in->stop_time = INFINITY;
    char err[2048], resources[4096];
    PythonCfg cfg;
    if (!instanceName || !*instanceName) {
        logf_(in, fmi2Error, "fmi2Instantiate: instanceName is empty");
        goto fail;
    }
    if (!functions || !functions->logger) {
        /* nobody to tell: FMI 2.0 requires a logger */
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        logf_(in, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU; Model Exchange is not "
              "supported", MODEL_IDENTIFIER);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        logf_(in, fmi2Error, "fmi2Instantiate: GUID %s does not match this binary's %s (a "
              "modelDescription.xml of another build?)", fmuGUID ? fmuGUID : "NULL", FMU_GUID);
        goto fail;
    }
    if (resources_dir(fmuResourceLocation, resources, sizeof resources) != 0) {
        logf_(in, fmi2Error, "fmi2Instantiate: fmuResourceLocation %s is no local file URI",
              fmuResourceLocation ? fmuResourceLocation : "NULL");
        goto fail;
    }
    if (read_cfg(resources, &cfg, err, sizeof err) != 0
        || python_ready(&cfg, err, sizeof err) != 0) {
        logf_(in, fmi2Error, "fmi2Instantiate: %s", err);
        goto fail;
    }
    char module[256];
    if (read_module(resources, module, sizeof module, err, sizeof err) != 0) {
        logf_(in, fmi2Error, "fmi2Instantiate: %s", err);
        goto fail;
    }
    in->handle = api->create(resources, module, MODEL_IDENTIFIER, in->name, visible != fmi2False,
                             cfg.site, &in->t, bridge_log, in, err, sizeof err);
    if (!in->handle) {
        logf_(in, fmi2Error, "fmi2Instantiate: %s", err);
        goto fail;
    }
    in->category_on = calloc(in->t.ncategory ? in->t.ncategory : 1, 1);
    return in;
fail:
    free_instance(in);
    return NULL;
}

static fmi2Status null_component(const char *fn) {
    (void)fn;
    return fmi2Error;
}

#define INSTANCE(fn)                           \
    Instance *in = (Instance *)c;              \
    if (!in) return null_component(fn);

EXPORT void fmi2FreeInstance(fmi2Component c) {
    if (c) free_instance((Instance *)c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                      size_t nCategories, const fmi2String categories[]) {
    static const char *const fn = "fmi2SetDebugLogging";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (nCategories && !categories) return illegal(in, fn, "nCategories=%zu but categories is "
                                                   "NULL", nCategories);
    unsigned char *on = calloc(in->t.ncategory ? in->t.ncategory : 1, 1);
    for (size_t i = 0; i < nCategories; i++) {
        size_t k = 0;
        while (k < in->t.ncategory && (!categories[i] || strcmp(categories[i], in->t.category[k])))
            k++;
        if (k == in->t.ncategory) {
            free(on);
            return illegal(in, fn, "unknown log category %s (see LogCategories in "
                           "modelDescription.xml)", categories[i] ? categories[i] : "NULL");
        }
        on[k] = 1;
    }
    free(in->category_on);
    in->category_on = on;
    in->logging_on = loggingOn != fmi2False;
    in->categories_named = nCategories > 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    static const char *const fn = "fmi2SetupExperiment";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_SETUP)) return fmi2Error;
    if (!isfinite(startTime)) return illegal(in, fn, "startTime %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return illegal(in, fn, "stopTime %g before startTime %g", stopTime, startTime);
    double args[5] = {startTime, stopTime, stopTimeDefined ? 1 : 0, tolerance,
                      toleranceDefined ? 1 : 0};
    in->last_time = startTime;
    in->stop_time = stopTimeDefined ? stopTime : INFINITY;
    in->set_up = 1;
    return from_python(in, api->call(in->handle, "setup_experiment", 5, args, bridge_log, in));
}

static fmi2Status simple_call(Instance *in, const char *fn, unsigned mask, const char *method,
                              State next) {
    if (!state_ok(in, fn, mask)) return fmi2Error;
    int s = api->call(in->handle, method, 0, NULL, bridge_log, in);
    if (s <= fmi2Warning) in->state = next;
    return from_python(in, s == fmi2Discard ? fmi2Error : s);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE("fmi2EnterInitializationMode");
    if (in->state == ST_INSTANTIATED && !in->set_up)
        return illegal(in, "fmi2EnterInitializationMode", "fmi2SetupExperiment must be called "
                       "before (FMI 2.0 section 4.2.4)");
    return simple_call(in, "fmi2EnterInitializationMode", MASK_ENTER_INIT,
                       "enter_initialization_mode", ST_INIT);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INSTANCE("fmi2ExitInitializationMode");
    return simple_call(in, "fmi2ExitInitializationMode", MASK_EXIT_INIT,
                       "exit_initialization_mode", ST_STEP_COMPLETE);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE("fmi2Terminate");
    return simple_call(in, "fmi2Terminate", MASK_TERMINATE, "terminate", ST_TERMINATED);
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    static const char *const fn = "fmi2Reset";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    int s = api->call(in->handle, "reset", 0, NULL, bridge_log, in);
    if (s > fmi2Warning) return from_python(in, s == fmi2Discard ? fmi2Error : s);
    if (new_tables(in) != 0) return from_python(in, fmi2Error);
    in->state = ST_INSTANTIATED;
    in->terminated = 0;
    in->last_time = 0.0;
    in->set_up = 0;
    in->stop_time = INFINITY;
    return (fmi2Status)s;
}

/* ---------------------------------------------------------------- get and set */

/* NULL if variable k may be set in state st, else the rule (FMI 2.0 section 4.2.4) */
static const char *set_violation(State st, const QcbTables *t, size_t k) {
    int causality = t->causality[k], variability = t->variability[k], initial = t->initial[k];
    switch (st) {
    case ST_INSTANTIATED:
        if (variability != VA_CONSTANT && (initial == IN_EXACT || initial == IN_APPROX))
            return NULL;
        return "in instantiated only variables with variability != constant and initial = "
               "exact or approx may be set (inputs from initializationMode on)";
    case ST_INIT:
        if ((variability != VA_CONSTANT && initial == IN_EXACT) || causality == CA_INPUT)
            return NULL;
        return "in initializationMode only variables with variability != constant and "
               "initial = exact, or with causality = input, may be set";
    case ST_STEP_COMPLETE:
        if (causality == CA_INPUT || (causality == CA_PARAMETER && variability == VA_TUNABLE))
            return NULL;
        return "in stepComplete only variables with causality = input, or causality = "
               "parameter and variability = tunable, may be set";
    default:
        return "no variable may be set in this state";
    }
}

/* checks common to get and set: 1 if every value is in memory (no Python call needed) */
static int check_refs(Instance *in, const char *fn, int type, const fmi2ValueReference vr[],
                      size_t nvr, const void *value, int setting, fmi2Status *bad) {
    *bad = fmi2OK;
    if (nvr > 0 && (!vr || !value)) {
        *bad = illegal(in, fn, "nvr=%zu but vr or value is NULL", nvr);
        return 0;
    }
    int direct = 1;
    const QcbTables *t = &in->t;
    for (size_t i = 0; i < nvr; i++) {
        size_t k = vr[i];
        if (k >= t->n) {
            *bad = illegal(in, fn, "value reference %u is none of this FMU's (0..%zu)",
                           (unsigned)vr[i], t->n ? t->n - 1 : 0);
            return 0;
        }
        if (t->type[k] != type) {
            *bad = illegal(in, fn, "%s (vr %zu) is of type %s, not %s", t->name[k], k,
                           TYPE_NAME[t->type[k]], TYPE_NAME[type]);
            return 0;
        }
        if (setting) {
            const char *why = set_violation(in->state, t, k);
            if (why) {
                *bad = illegal(in, fn, "%s (vr %zu, causality %s): %s", t->name[k], k,
                               CAUSALITY_NAME[t->causality[k]], why);
                return 0;
            }
            if (!t->address[k] || (t->element[k] & SET_ONLY_BY_PYTHON)) direct = 0;
        } else {
            if (in->state == ST_INIT && t->causality[k] != CA_OUTPUT) {
                *bad = illegal(in, fn, "%s (vr %zu, %s): in initializationMode only variables "
                               "with causality = output may be read", t->name[k], k,
                               CAUSALITY_NAME[t->causality[k]]);
                return 0;
            }
            if (!t->address[k]) direct = 0;
        }
    }
    return direct;
}

static fmi2Status get_values(Instance *in, const char *fn, int type,
                             const fmi2ValueReference vr[], size_t nvr, void *value) {
    if (!state_ok(in, fn, MASK_GET)) return fmi2Error;
    fmi2Status bad;
    int direct = check_refs(in, fn, type, vr, nvr, value, 0, &bad);
    if (bad != fmi2OK) return bad;
    if (!direct) {
        if (type == QCB_STRING) free_strings(in);
        int s = api->get(in->handle, type, vr, nvr, value, bridge_log, in);
        if (type == QCB_STRING && s == fmi2OK) { /* kept until the next fmi2GetString */
            in->strings = calloc(nvr ? nvr : 1, sizeof(char *));
            in->nstrings = nvr;
            for (size_t i = 0; i < nvr; i++) in->strings[i] = ((char **)value)[i];
        }
        return from_python(in, s);
    }
    void *const *addr = in->t.address;
    const uint8_t *elem = in->t.element;
    for (size_t i = 0; i < nvr; i++) {
        const void *p = addr[vr[i]];
        switch (elem[vr[i]] & 0x7f) {
        case QCB_ELEM_F64:
            if (type == QCB_REAL) ((fmi2Real *)value)[i] = *(const double *)p;
            else ((fmi2Integer *)value)[i] = (fmi2Integer) * (const double *)p;
            break;
        case QCB_ELEM_I64: ((fmi2Integer *)value)[i] = (fmi2Integer) * (const int64_t *)p; break;
        case QCB_ELEM_I32: ((fmi2Integer *)value)[i] = *(const int32_t *)p; break;
        case QCB_ELEM_BOOL: ((fmi2Boolean *)value)[i] = *(const uint8_t *)p != 0; break;
        }
    }
    return fmi2OK;
}

static fmi2Status set_values(Instance *in, const char *fn, int type,
                             const fmi2ValueReference vr[], size_t nvr, const void *value) {
    if (!state_ok(in, fn, MASK_SET)) return fmi2Error;
    fmi2Status bad;
    int direct = check_refs(in, fn, type, vr, nvr, value, 1, &bad);
    if (bad != fmi2OK) return bad;
    if (type == QCB_REAL)
        for (size_t i = 0; i < nvr; i++)
            if (!isfinite(((const fmi2Real *)value)[i]))
                return illegal(in, fn, "%s (vr %u) = %g: not a finite number",
                               in->t.name[vr[i]], (unsigned)vr[i], ((const fmi2Real *)value)[i]);
    if (!direct) return from_python(in, api->set(in->handle, type, vr, nvr, value, bridge_log, in));
    void *const *addr = in->t.address;
    const uint8_t *elem = in->t.element;
    for (size_t i = 0; i < nvr; i++) {
        void *p = addr[vr[i]];
        switch (elem[vr[i]] & 0x7f) {
        case QCB_ELEM_F64: *(double *)p = ((const fmi2Real *)value)[i]; break;
        case QCB_ELEM_I64: *(int64_t *)p = ((const fmi2Integer *)value)[i]; break;
        case QCB_ELEM_I32: *(int32_t *)p = ((const fmi2Integer *)value)[i]; break;
        case QCB_ELEM_BOOL: *(uint8_t *)p = ((const fmi2Boolean *)value)[i] != fmi2False; break;
        }
    }
    return fmi2OK;
}

#define GETTER(Name, T, ctype)                                                               \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[],          \
                                    size_t nvr, ctype value[]) {                             \
        INSTANCE("fmi2Get" #Name);                                                           \
        return get_values(in, "fmi2Get" #Name, T, vr, nvr, (void *)value);                   \
    }
#define SETTER(Name, T, ctype)                                                               \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[],          \
                                    size_t nvr, const ctype value[]) {                       \
        INSTANCE("fmi2Set" #Name);                                                           \
        return set_values(in, "fmi2Set" #Name, T, vr, nvr, (const void *)value);             \
    }

GETTER(Real, QCB_REAL, fmi2Real)
GETTER(Integer, QCB_INTEGER, fmi2Integer)
GETTER(Boolean, QCB_BOOLEAN, fmi2Boolean)
GETTER(String, QCB_STRING, fmi2String)
SETTER(Real, QCB_REAL, fmi2Real)
SETTER(Integer, QCB_INTEGER, fmi2Integer)
SETTER(Boolean, QCB_BOOLEAN, fmi2Boolean)
SETTER(String, QCB_STRING, fmi2String)

/* ---------------------------------------------------------------- stepping */

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    static const char *const fn = "fmi2DoStep";
    (void)noSetFMUStatePriorToCurrentPoint;
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_DO_STEP)) return fmi2Error;
    if (!isfinite(currentCommunicationPoint) || !(communicationStepSize > 0)
        || !isfinite(communicationStepSize))
        return illegal(in, fn, "currentCommunicationPoint %g, communicationStepSize %g: the "
                       "step must be finite and > 0", currentCommunicationPoint,
                       communicationStepSize);
    /* the same tolerance as the units' own check: hosts that count time in integers
     * (libcosim: ns) pass t_{n+1} - t_n, which varies in the last bits */
    double tol = 1e-9 * fmax(1.0, fabs(currentCommunicationPoint));
    if (fabs(currentCommunicationPoint - in->last_time) > tol)
        return illegal(in, fn, "currentCommunicationPoint %.17g differs from the FMU's time "
                       "%.17g (the end of the last step, or where a restored FMU state was)",
                       currentCommunicationPoint, in->last_time);
    if (currentCommunicationPoint + communicationStepSize > in->stop_time + tol)
        return illegal(in, fn, "a step to %.17g goes beyond the stopTime %.17g of "
                       "fmi2SetupExperiment", currentCommunicationPoint + communicationStepSize,
                       in->stop_time);
    int s = api->do_step(in->handle, currentCommunicationPoint, communicationStepSize,
                         bridge_log, in);
    switch (s) {
    case fmi2OK:
    case fmi2Warning:
        in->last_time = currentCommunicationPoint + communicationStepSize;
        in->state = ST_STEP_COMPLETE;
        break;
    case fmi2Discard:
        in->last_time = currentCommunicationPoint;
        in->terminated = api->terminated(in->handle);
        in->state = ST_STEP_FAILED;
        break;
    default: break;
    }
    return from_python(in, s);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE("fmi2CancelStep");
    /* allowed only in stepInProgress, which fmi2DoStep (never fmi2Pending) never enters */
    return illegal(in, "fmi2CancelStep", "no step is in progress (fmi2DoStep never returns "
                   "fmi2Pending)");
}

static fmi2Status status_query(Instance *in, const char *fn, fmi2StatusKind s, int supported) {
    if (!state_ok(in, fn, MASK_STATUS)) return fmi2Error;
    if (!supported) {
        logf_(in, fmi2Discard, "%s: status kind %d is not provided (only fmi2LastSuccessfulTime "
              "and fmi2Terminated are)", fn, (int)s);
        return fmi2Discard;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE("fmi2GetStatus");
    (void)value;
    return status_query(in, "fmi2GetStatus", s, 0);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE("fmi2GetRealStatus");
    fmi2Status r = status_query(in, "fmi2GetRealStatus", s, s == fmi2LastSuccessfulTime);
    if (r == fmi2OK) {
        if (!value) return illegal(in, "fmi2GetRealStatus", "value is NULL");
        *value = in->last_time;
    }
    return r;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Integer *value) {
    INSTANCE("fmi2GetIntegerStatus");
    (void)value;
    return status_query(in, "fmi2GetIntegerStatus", s, 0);
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Boolean *value) {
    INSTANCE("fmi2GetBooleanStatus");
    fmi2Status r = status_query(in, "fmi2GetBooleanStatus", s, s == fmi2Terminated);
    if (r == fmi2OK) {
        if (!value) return illegal(in, "fmi2GetBooleanStatus", "value is NULL");
        *value = in->terminated ? fmi2True : fmi2False;
    }
    return r;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                      fmi2String *value) {
    INSTANCE("fmi2GetStringStatus");
    (void)value;
    return status_query(in, "fmi2GetStringStatus", s, 0);
}

/* capabilities this FMU declares false (modelDescription.xml): calling them is illegal */
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t nvr, const fmi2Integer order[],
                                              const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE("fmi2SetRealInputDerivatives");
    return illegal(in, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t nvr, const fmi2Integer order[],
                                               fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE("fmi2GetRealOutputDerivatives");
    return illegal(in, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                               const fmi2ValueReference vUnknown_ref[],
                                               size_t nUnknown,
                                               const fmi2ValueReference vKnown_ref[],
                                               size_t nKnown, const fmi2Real dvKnown[],
                                               fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    INSTANCE("fmi2GetDirectionalDerivative");
    return illegal(in, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- FMU state */

static Snapshot *checked(Instance *in, const char *fn, fmi2FMUstate state) {
    Snapshot *s = (Snapshot *)state;
    if (!s) {
        illegal(in, fn, "FMUstate is NULL");
        return NULL;
    }
    if (s->magic != SNAPSHOT_MAGIC) {
        illegal(in, fn, "FMUstate was not made by fmi2GetFMUstate / fmi2DeSerializeFMUstate "
                "of this FMU");
        return NULL;
    }
    return s;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2GetFMUstate";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!FMUstate) return illegal(in, fn, "FMUstate (the fmi2FMUstate*) is NULL");
    Snapshot *s = NULL;
    if (*FMUstate) { /* "returned by a previous call": overwritten */
        if (!(s = checked(in, fn, *FMUstate))) return fmi2Error;
    }
    void *py = api->state_get(in->handle, bridge_log, in);
    if (!py) return from_python(in, fmi2Error);
    if (!s) s = calloc(1, sizeof *s);
    else api->state_free(s->py);
    s->magic = SNAPSHOT_MAGIC;
    s->py = py;
    s->state = in->state;
    s->terminated = in->terminated;
    s->last_time = in->last_time;
    *FMUstate = s;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    static const char *const fn = "fmi2SetFMUstate";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    Snapshot *s = checked(in, fn, FMUstate);
    if (!s) return fmi2Error;
    int r = api->state_set(in->handle, s->py, bridge_log, in);
    if (r > fmi2Warning) return from_python(in, r == fmi2Discard ? fmi2Error : r);
    in->state = s->state;
    in->terminated = s->terminated;
    in->last_time = s->last_time;
    return (fmi2Status)r;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2FreeFMUstate";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!FMUstate) return illegal(in, fn, "FMUstate (the fmi2FMUstate*) is NULL");
    if (!*FMUstate) return fmi2OK; /* "If *FMUstate is NULL, the call is ignored" */
    Snapshot *s = checked(in, fn, *FMUstate);
    if (!s) return fmi2Error;
    api->state_free(s->py);
    s->magic = 0;
    free(s);
    *FMUstate = NULL;
    return fmi2OK;
}

/* serialized image: "QCFS", the GUID (NUL-terminated), machine state, terminated, last time,
 * then the unit's pickled state */
typedef struct {
    char magic[4];
    char guid[64];
    int32_t state, terminated;
    double last_time;
} Header;

static fmi2Status serialize(Instance *in, const char *fn, fmi2FMUstate FMUstate,
                            unsigned char **out, size_t *size) {
    Snapshot *s = checked(in, fn, FMUstate);
    if (!s) return fmi2Error;
    size_t n = 0;
    unsigned char *payload = api->state_serialize(in->handle, s->py, &n, bridge_log, in);
    if (!payload) return from_python(in, fmi2Error);
    Header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, "QCFS", 4);
    snprintf(h.guid, sizeof h.guid, "%s", FMU_GUID);
    h.state = (int32_t)s->state;
    h.terminated = s->terminated;
    h.last_time = s->last_time;
    *size = sizeof h + n;
    *out = malloc(*size);
    memcpy(*out, &h, sizeof h);
    memcpy(*out + sizeof h, payload, n);
    free(payload);
    return fmi2OK;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                             size_t *size) {
    static const char *const fn = "fmi2SerializedFMUstateSize";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!size) return illegal(in, fn, "size is NULL");
    unsigned char *bytes;
    fmi2Status r = serialize(in, fn, FMUstate, &bytes, size);
    if (r == fmi2OK) free(bytes);
    return r;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                        fmi2Byte serializedState[], size_t size) {
    static const char *const fn = "fmi2SerializeFMUstate";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!serializedState) return illegal(in, fn, "serializedState is NULL");
    unsigned char *bytes;
    size_t n;
    fmi2Status r = serialize(in, fn, FMUstate, &bytes, &n);
    if (r != fmi2OK) return r;
    if (size < n) {
        free(bytes);
        return illegal(in, fn, "size %zu is less than fmi2SerializedFMUstateSize's %zu", size, n);
    }
    memcpy(serializedState, bytes, n);
    free(bytes);
    return fmi2OK;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                          size_t size, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2DeSerializeFMUstate";
    INSTANCE(fn);
    if (!state_ok(in, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!serializedState || !FMUstate)
        return illegal(in, fn, "serializedState or FMUstate is NULL");
    Header h;
    if (size < sizeof h) return illegal(in, fn, "%zu bytes: too short for an FMU state", size);
    memcpy(&h, serializedState, sizeof h);
    h.guid[sizeof h.guid - 1] = '\0';
    if (memcmp(h.magic, "QCFS", 4) != 0 || strcmp(h.guid, FMU_GUID) != 0)
        return illegal(in, fn, "the bytes are no FMU state serialized by this FMU (GUID %s)",
                       FMU_GUID);
    if (h.state < 0 || h.state >= ST_COUNT || h.state == ST_FATAL)
        return illegal(in, fn, "serialized machine state %d is not valid", (int)h.state);
    void *py = api->state_deserialize(in->handle, (const unsigned char *)serializedState
                                      + sizeof h, size - sizeof h, bridge_log, in);
    if (!py) return from_python(in, fmi2Error);
    Snapshot *s = calloc(1, sizeof *s);
    s->magic = SNAPSHOT_MAGIC;
    s->py = py;
    s->state = (State)h.state;
    s->terminated = h.terminated;
    s->last_time = h.last_time;
    *FMUstate = s;
    return fmi2OK;
}
