/* QcStrict: a strict FMI 2.0 Co-Simulation test FMU.
 *
 * Like the FMUs exported by Simulink, Dymola or OpenModelica it returns fmi2Error for every call
 * that the FMI 2.0 standard forbids in the instance's current state (co-simulation state
 * machine, FMI 2.0.x section 4.2.4, its table and footnotes), moves the instance to the error
 * state, logs "illegal call: ..." (category logStatusError, only when logging is on) and, if
 * the environment variable QC_STRICT_TRACE named a file at fmi2Instantiate, appends to that
 * file one line per FMI call and one "ILLEGAL ..." line per illegal call. The tests of our
 * master count those lines (tests/fmus/qc_strict.py: read_trace, illegal_calls).
 *
 * One source, three FMUs (tests/fmus/qc_strict.py compiles it with -D flags):
 *   QC_GUID               the guid of the modelDescription.xml (required)
 *   QC_MODEL_IDENTIFIER   QcStrict | QcStrictDelayed | QcStrictFixed (for messages)
 *   QC_FEEDTHROUGH        1: y, yi, yb, ys, ye follow their inputs at once (direct feedthrough)
 *                         0: they are latched at the end of each fmi2DoStep from the inputs at
 *                            the start of that step (and computed in initialization mode)
 *   QC_VARIABLE_STEP      0: canHandleVariableCommunicationStepSize="false": a step size other
 *                            than the first one is an illegal call
 *   QC_VARIANT_ID         small integer stored in (serialized) FMU states
 *
 * Variables (value reference, name, type, causality/variability/initial):
 *    0 u            Real     input     continuous          start 0
 *    1 y            Real     output    continuous calc.    y = gain*u
 *    2 x            Real     output    continuous exact    start 0; fmi2DoStep(t, h): x += h*(u + k)
 *    3 yd           Real     output    continuous calc.    u at the start of the last step
 *    4 gain         Real     parameter fixed      exact    start 1
 *    5 k            Real     parameter tunable    exact    start 0
 *    6 terminate_at Real     parameter fixed      exact    start -1 (s; < 0: never)
 *    7 energy       Real     local     continuous calc.    integral of u^2 (u at each step start)
 *   10 ui           Integer  input     discrete            start 0
 *   11 yi           Integer  output    discrete   calc.    yi = 2*ui
 *   12 steps        Integer  output    discrete   exact    start 0; completed fmi2DoStep calls
 *   20 ub           Boolean  input     discrete            start false
 *   21 yb           Boolean  output    discrete   calc.    yb = !ub
 *   30 us           String   input     discrete            start ""
 *   31 ys           String   output    discrete   calc.    ys = prefix + us
 *   32 prefix       String   parameter fixed      exact    start "qc:"
 *   40 ue           Mode     input     discrete            start 1 (off=1, on=2, auto=3)
 *   41 ye           Mode     output    discrete   calc.    ye = ue
 * Strings hold at most QC_STRLEN bytes (longer ones: fmi2Error, a limit of this FMU, traced as
 * "ERROR ..." not "ILLEGAL ..."). fmi2GetString returns pointers into the instance.
 *
 * No global mutable state: every instance owns its values, its trace path and its callbacks.
 */
#define _POSIX_C_SOURCE 200809L

#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef QC_GUID
#error "QC_GUID must be defined, e.g. -DQC_GUID=\"{...}\""
#endif
#ifndef QC_MODEL_IDENTIFIER
#define QC_MODEL_IDENTIFIER "QcStrict"
#endif
#ifndef QC_FEEDTHROUGH
#define QC_FEEDTHROUGH 1
#endif
#ifndef QC_VARIABLE_STEP
#define QC_VARIABLE_STEP 1
#endif
#ifndef QC_VARIANT_ID
#define QC_VARIANT_ID 1
#endif

#define QC_STRLEN 255          /* bytes of a String variable, without the terminating NUL */
#define QC_MAGIC 0x51435354u   /* "QCST": first word of every FMU state and serialized image */
#define QC_LAYOUT 2u           /* version of the Snapshot layout */
#define TRACE_MAX 4096         /* longest trace line (longer ones are cut and end in "...") */
#define MSG_MAX 1024

/* ---------------------------------------------------------------- states and masks */

typedef enum {
    ST_INSTANTIATED,
    ST_INIT,            /* initializationMode */
    ST_STEP_COMPLETE,   /* slaveInitialized: stepComplete */
    ST_STEP_FAILED,     /* fmi2DoStep returned fmi2Discard */
    ST_STEP_CANCELED,   /* never reached: fmi2DoStep never returns fmi2Pending */
    ST_TERMINATED,
    ST_ERROR,
    ST_FATAL,           /* never reached */
    ST_COUNT
} State;

static const char *const STATE_NAME[ST_COUNT] = {
    "instantiated", "initializationMode", "stepComplete", "stepFailed",
    "stepCanceled", "terminated", "error", "fatal",
};

#define BIT(s) (1u << (s))
/* FMI 2.0 section 4.2.4 (stepInProgress is never entered, so it is not listed) */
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
#define MASK_STATUS (BIT(ST_STEP_COMPLETE) | BIT(ST_STEP_FAILED) | BIT(ST_TERMINATED))

/* ---------------------------------------------------------------- values and instance */

typedef struct {
    fmi2Real u, y, x, yd, gain, k, terminate_at, energy;
    fmi2Integer ui, yi, steps, ue, ye;
    fmi2Boolean ub, yb;
    char us[QC_STRLEN + 1];
    char prefix[QC_STRLEN + 1];
    char ys[2 * QC_STRLEN + 1];
} Values;

/* Everything an FMU state holds: the live model state of an instance is one of these, so
 * fmi2GetFMUstate / fmi2SetFMUstate are copies and the serialized image is its bytes. */
typedef struct {
    uint32_t magic, layout, variant, size, guid_hash;
    int32_t state;
    int32_t setup_done, tolerance_defined, stop_time_defined, terminated, have_first_h;
    fmi2Real tolerance, start_time, stop_time, time, last_successful_time, first_h;
    Values v;
} Snapshot;

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    fmi2ComponentEnvironment env;
    char *name;
    char *trace;                /* NULL: no trace */
    int log_error, log_discard; /* enabled log categories */
    Snapshot s;
} Instance;

/* ---------------------------------------------------------------- variables */

typedef enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING } VType;
typedef enum { CA_INPUT, CA_OUTPUT, CA_PARAMETER, CA_LOCAL } Causality;
typedef enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS } Variability;
typedef enum { IN_NONE, IN_EXACT, IN_APPROX, IN_CALCULATED } Initial;

static const char *const TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};
static const char *const CAUSALITY_NAME[] = {"input", "output", "parameter", "local"};
static const char *const VARIABILITY_NAME[] = {"constant", "fixed", "tunable", "discrete",
                                               "continuous"};

typedef struct {
    fmi2ValueReference vr;
    const char *name;
    VType type;
    Causality causality;
    Variability variability;
    Initial initial;
    int is_enum;     /* Enumeration Mode: Integer API, values 1..3 */
    size_t offset;   /* into Values */
} Var;

#define VAR(vr, name, type, ca, va, in, en) \
    {vr, #name, type, ca, va, in, en, offsetof(Values, name)}

static const Var VARS[] = {
    VAR(0, u, T_REAL, CA_INPUT, VA_CONTINUOUS, IN_NONE, 0),
    VAR(1, y, T_REAL, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 0),
    VAR(2, x, T_REAL, CA_OUTPUT, VA_CONTINUOUS, IN_EXACT, 0),
    VAR(3, yd, T_REAL, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 0),
    VAR(4, gain, T_REAL, CA_PARAMETER, VA_FIXED, IN_EXACT, 0),
    VAR(5, k, T_REAL, CA_PARAMETER, VA_TUNABLE, IN_EXACT, 0),
    VAR(6, terminate_at, T_REAL, CA_PARAMETER, VA_FIXED, IN_EXACT, 0),
    VAR(7, energy, T_REAL, CA_LOCAL, VA_CONTINUOUS, IN_CALCULATED, 0),
    VAR(10, ui, T_INTEGER, CA_INPUT, VA_DISCRETE, IN_NONE, 0),
    VAR(11, yi, T_INTEGER, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 0),
    VAR(12, steps, T_INTEGER, CA_OUTPUT, VA_DISCRETE, IN_EXACT, 0),
    VAR(20, ub, T_BOOLEAN, CA_INPUT, VA_DISCRETE, IN_NONE, 0),
    VAR(21, yb, T_BOOLEAN, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 0),
    VAR(30, us, T_STRING, CA_INPUT, VA_DISCRETE, IN_NONE, 0),
    VAR(31, ys, T_STRING, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 0),
    VAR(32, prefix, T_STRING, CA_PARAMETER, VA_FIXED, IN_EXACT, 0),
    VAR(40, ue, T_INTEGER, CA_INPUT, VA_DISCRETE, IN_NONE, 1),
    VAR(41, ye, T_INTEGER, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 1),
};
#define N_VARS (sizeof VARS / sizeof VARS[0])
#define MODE_MIN 1
#define MODE_MAX 3

static const Var *var_by_vr(fmi2ValueReference vr) {
    for (size_t i = 0; i < N_VARS; i++)
        if (VARS[i].vr == vr) return &VARS[i];
    return NULL;
}

static void *field(Values *v, const Var *var) { return (char *)v + var->offset; }

/* ---------------------------------------------------------------- formatting helpers */

static uint32_t guid_hash(void) {
    uint32_t h = 2166136261u; /* FNV-1a */
    for (const char *p = QC_GUID; *p; p++) h = (h ^ (uint32_t)(unsigned char)*p) * 16777619u;
    return h;
}

/* shortest of %.15g / %.17g that reads back as the same double */
static void fmt_real(char *buf, size_t n, double v) {
    snprintf(buf, n, "%.15g", v);
    if (strtod(buf, NULL) != v) snprintf(buf, n, "%.17g", v);
}

typedef struct {
    char buf[TRACE_MAX + 8];
    size_t len;
    int cut;
} Line;

static void line_add(Line *l, const char *fmt, ...) {
    if (l->cut) return;
    size_t room = TRACE_MAX - l->len;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(l->buf + l->len, room, fmt, ap);
    va_end(ap);
    if (n < 0 || (size_t)n >= room) {
        l->cut = 1;
        l->len = TRACE_MAX - 1;
    } else {
        l->len += (size_t)n;
    }
}

static void line_real(Line *l, double v) {
    char b[40];
    fmt_real(b, sizeof b, v);
    line_add(l, "%s", b);
}

/* a string in double quotes with \\ \" \n \r \t \xHH escapes (trace lines stay one line) */
static void line_quoted(Line *l, const char *s) {
    line_add(l, "\"");
    for (; s && *s && !l->cut; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') line_add(l, "\\%c", ch);
        else if (ch == '\n') line_add(l, "\\n");
        else if (ch == '\r') line_add(l, "\\r");
        else if (ch == '\t') line_add(l, "\\t");
        else if (ch < 0x20 || ch == 0x7f) line_add(l, "\\x%02x", ch);
        else line_add(l, "%c", ch);
    }
    line_add(l, "\"");
}

static void write_line(const char *path, Line *l) {
    if (!path) return;
    if (l->cut) memcpy(l->buf + TRACE_MAX - 4, "...", 3), l->len = TRACE_MAX - 1;
    l->buf[l->len++] = '\n';
    /* one write() per line with O_APPEND: lines of several instances/processes do not mix */
    int fd = open(path, O_WRONLY | O_APPEND | O_CREAT, 0644);
    if (fd < 0) return;
    ssize_t w = write(fd, l->buf, l->len);
    (void)w;
    close(fd);
}

static void line_start(Line *l, const Instance *inst, const char *fn) {
    l->len = 0;
    l->cut = 0;
    l->buf[0] = '\0';
    line_add(l, "%s %s %s", inst->name, fn, STATE_NAME[inst->s.state]);
}

static void line_vrs(Line *l, const fmi2ValueReference vr[], size_t nvr) {
    line_add(l, " nvr=%zu vr=", nvr);
    if (nvr && !vr) {
        line_add(l, "NULL");
        return;
    }
    line_add(l, "[");
    for (size_t i = 0; i < nvr; i++) line_add(l, i ? ",%u" : "%u", (unsigned)vr[i]);
    line_add(l, "]");
}

/* ---------------------------------------------------------------- logging */

/* the logger's message is a printf format: pass the text with '%' doubled, no arguments */
static void log_raw(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name,
                    fmi2Status status, const char *category, const char *msg) {
    char esc[2 * MSG_MAX + 1];
    size_t j = 0;
    for (const char *p = msg; *p && j + 2 < sizeof esc; p++) {
        if (*p == '%') esc[j++] = '%';
        esc[j++] = *p;
    }
    esc[j] = '\0';
    if (logger) logger(env, name, status, category, esc);
}

static void log_msg(const Instance *inst, fmi2Status status, const char *category,
                    const char *msg) {
    log_raw(inst->logger, inst->env, inst->name, status, category, msg);
}

/* an illegal call: fmi2Error, error state, log (if enabled) and an ILLEGAL trace line */
static fmi2Status illegal(Instance *inst, const char *fn, const char *fmt, ...) {
    char reason[MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(reason, sizeof reason, fmt, ap);
    va_end(ap);
    const char *state = STATE_NAME[inst->s.state];
    Line l = {.len = 0};
    line_add(&l, "ILLEGAL %s %s: in state %s: %s", inst->name, fn, state, reason);
    write_line(inst->trace, &l);
    if (inst->log_error) {
        char msg[MSG_MAX];
        snprintf(msg, sizeof msg, "illegal call: %s in state %s: %.900s", fn, state, reason);
        log_msg(inst, fmi2Error, "logStatusError", msg);
    }
    if (inst->s.state != ST_FATAL) inst->s.state = ST_ERROR;
    return fmi2Error;
}

/* a legal call this FMU cannot serve (string too long, out of memory): fmi2Error as well */
static fmi2Status failed(Instance *inst, const char *fn, const char *fmt, ...) {
    char reason[MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(reason, sizeof reason, fmt, ap);
    va_end(ap);
    Line l = {.len = 0};
    line_add(&l, "ERROR %s %s: in state %s: %s", inst->name, fn, STATE_NAME[inst->s.state],
             reason);
    write_line(inst->trace, &l);
    if (inst->log_error) {
        char msg[MSG_MAX];
        snprintf(msg, sizeof msg, "error: %s: %.900s", fn, reason);
        log_msg(inst, fmi2Error, "logStatusError", msg);
    }
    if (inst->s.state != ST_FATAL) inst->s.state = ST_ERROR;
    return fmi2Error;
}

static int state_ok(Instance *inst, const char *fn, unsigned mask) {
    if (mask & BIT(inst->s.state)) return 1;
    char allowed[256] = "";
    size_t n = 0;
    for (int s = 0; s < ST_COUNT; s++) {
        if (!(mask & BIT(s))) continue;
        int w = snprintf(allowed + n, sizeof allowed - n, "%s%s", n ? ", " : "", STATE_NAME[s]);
        if (w > 0 && (size_t)w < sizeof allowed - n) n += (size_t)w;
    }
    illegal(inst, fn, "%s is allowed only in state(s) %s (FMI 2.0 section 4.2.4)", fn,
            n ? allowed : "(none)");
    return 0;
}

/* fmi2Component == NULL: no instance, trace through the environment variable */
static fmi2Status null_component(const char *fn) {
    const char *path = getenv("QC_STRICT_TRACE");
    if (path && *path) {
        Line l = {.len = 0};
        line_add(&l, "ILLEGAL (null) %s: fmi2Component is NULL", fn);
        write_line(path, &l);
    }
    return fmi2Error;
}

/* ---------------------------------------------------------------- model */

static int close_to(double a, double b) { return fabs(a - b) <= 1e-9 * fmax(1.0, fabs(b)); }

static void compute_feedthrough(Values *v) {
    v->y = v->gain * v->u;
    v->yi = (fmi2Integer)(2u * (uint32_t)v->ui);
    v->yb = v->ub ? fmi2False : fmi2True;
    size_t np = strlen(v->prefix), nu = strlen(v->us);
    memcpy(v->ys, v->prefix, np);
    memcpy(v->ys + np, v->us, nu);
    v->ys[np + nu] = '\0';
    v->ye = v->ue;
}

/* the initial unknowns from the current inputs and parameters (instantiated, init mode) */
static void compute_initial(Values *v) {
    compute_feedthrough(v);
    v->yd = v->u;
}

static void snapshot_init(Snapshot *s) {
    memset(s, 0, sizeof *s);
    s->magic = QC_MAGIC;
    s->layout = QC_LAYOUT;
    s->variant = QC_VARIANT_ID;
    s->size = (uint32_t)sizeof *s;
    s->guid_hash = guid_hash();
    s->state = ST_INSTANTIATED;
    s->v.gain = 1.0;
    s->v.terminate_at = -1.0;
    s->v.ue = 1;
    memcpy(s->v.prefix, "qc:", 4);
    compute_initial(&s->v);
}

static int snapshot_valid(const Snapshot *s) {
    return s->magic == QC_MAGIC && s->layout == QC_LAYOUT && s->variant == QC_VARIANT_ID
           && s->size == sizeof *s && s->guid_hash == guid_hash() && s->state >= 0
           && s->state < ST_COUNT;
}

/* ---------------------------------------------------------------- FMI: common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    static const char *const fn = "fmi2SetDebugLogging";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_add(&l, " loggingOn=%d nCategories=%zu categories=[", (int)loggingOn, nCategories);
    for (size_t i = 0; categories && i < nCategories; i++) {
        if (i) line_add(&l, ",");
        line_quoted(&l, categories[i]);
    }
    line_add(&l, "]");
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (nCategories > 0 && !categories)
        return illegal(inst, fn, "nCategories=%zu but categories is NULL", nCategories);
    int err = 0, dis = 0;
    for (size_t i = 0; i < nCategories; i++) {
        if (categories[i] && strcmp(categories[i], "logStatusError") == 0) err = 1;
        else if (categories[i] && strcmp(categories[i], "logStatusDiscard") == 0) dis = 1;
        else
            return illegal(inst, fn, "unknown log category \"%.200s\" (modelDescription.xml "
                           "LogCategories: logStatusError, logStatusDiscard)",
                           categories[i] ? categories[i] : "(NULL)");
    }
    if (!loggingOn) err = dis = 0;
    else if (nCategories == 0) err = dis = 1;
    inst->log_error = err;
    inst->log_discard = dis;
    return fmi2OK;
}

static char *copy_string(const fmi2CallbackFunctions *cb, const char *s) {
    size_t n = strlen(s) + 1;
    char *p = (char *)cb->allocateMemory(n, 1);
    if (p) memcpy(p, s, n);
    return p;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    static const char *const fn = "fmi2Instantiate";
    const char *trace = getenv("QC_STRICT_TRACE");
    if (trace && !*trace) trace = NULL;
    const char *name = instanceName && *instanceName ? instanceName : "(unnamed)";
    Line l = {.len = 0};
    line_add(&l, "%s %s startAndEnd fmuType=%d guid=%s resourceLocation=%s visible=%d "
             "loggingOn=%d", name, fn, (int)fmuType, fmuGUID ? fmuGUID : "NULL",
             fmuResourceLocation ? fmuResourceLocation : "NULL", (int)visible, (int)loggingOn);
    write_line(trace, &l);

    char why[MSG_MAX] = "";
    if (!functions)
        snprintf(why, sizeof why, "functions (the callback struct) is NULL");
    else if (!functions->allocateMemory || !functions->freeMemory)
        snprintf(why, sizeof why, "the callbacks allocateMemory and freeMemory must be given "
                 "(canNotUseMemoryManagementFunctions=\"false\")");
    else if (!instanceName || !*instanceName)
        snprintf(why, sizeof why, "instanceName is NULL or empty");
    else if (fmuType != fmi2CoSimulation)
        snprintf(why, sizeof why, "fmuType=%d is not fmi2CoSimulation: " QC_MODEL_IDENTIFIER
                 " provides Co-Simulation only", (int)fmuType);
    else if (!fmuGUID || strcmp(fmuGUID, QC_GUID) != 0)
        snprintf(why, sizeof why, "fmuGUID %.200s differs from the guid %s of the "
                 "modelDescription.xml", fmuGUID ? fmuGUID : "NULL", QC_GUID);
    if (*why) {
        l.len = 0;
        l.cut = 0;
        line_add(&l, "ILLEGAL %s %s: in state startAndEnd: %s", name, fn, why);
        write_line(trace, &l);
        if (functions && functions->logger) {
            char msg[MSG_MAX + 64];
            snprintf(msg, sizeof msg, "illegal call: %s in state startAndEnd: %s", fn, why);
            log_raw(functions->logger, functions->componentEnvironment, name, fmi2Error,
                    "logStatusError", msg);
        }
        return NULL;
    }

    Instance *inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    char *name_copy = inst ? copy_string(functions, instanceName) : NULL;
    char *trace_copy = name_copy && trace ? copy_string(functions, trace) : NULL;
    if (!inst || !name_copy || (trace && !trace_copy)) {
        if (trace_copy) functions->freeMemory(trace_copy);
        if (name_copy) functions->freeMemory(name_copy);
        if (inst) functions->freeMemory(inst);
        log_raw(functions->logger, functions->componentEnvironment, name, fmi2Error,
                "logStatusError", "error: fmi2Instantiate: out of memory");
        return NULL;
    }
    inst->logger = functions->logger;
    inst->allocate = functions->allocateMemory;
    inst->release = functions->freeMemory;
    inst->env = functions->componentEnvironment;
    inst->name = name_copy;
    inst->trace = trace_copy;
    inst->log_error = inst->log_discard = loggingOn ? 1 : 0;
    snapshot_init(&inst->s);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    static const char *const fn = "fmi2FreeInstance";
    Instance *inst = (Instance *)c;
    if (!inst) return;
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    if (inst->s.state == ST_FATAL) state_ok(inst, fn, MASK_ALL_BUT_FATAL); /* freed anyway */
    fmi2CallbackFreeMemory release = inst->release;
    if (inst->trace) release(inst->trace);
    release(inst->name);
    release(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    static const char *const fn = "fmi2SetupExperiment";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_add(&l, " setup toleranceDefined=%d tolerance=", (int)toleranceDefined);
    line_real(&l, tolerance);
    line_add(&l, " startTime=");
    line_real(&l, startTime);
    line_add(&l, " stopTimeDefined=%d stopTime=", (int)stopTimeDefined);
    line_real(&l, stopTime);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_SETUP)) return fmi2Error;
    if (!isfinite(startTime)) return illegal(inst, fn, "startTime is not finite");
    if (stopTimeDefined && !(stopTime >= startTime))
        return illegal(inst, fn, "stopTimeDefined and stopTime=%g < startTime=%g", stopTime,
                       startTime);
    if (toleranceDefined && !(tolerance > 0))
        return illegal(inst, fn, "toleranceDefined and tolerance=%g is not > 0", tolerance);
    Snapshot *s = &inst->s;
    s->setup_done = 1;
    s->tolerance_defined = toleranceDefined ? 1 : 0;
    s->tolerance = tolerance;
    s->start_time = startTime;
    s->stop_time_defined = stopTimeDefined ? 1 : 0;
    s->stop_time = stopTime;
    s->time = s->last_successful_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    static const char *const fn = "fmi2EnterInitializationMode";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ENTER_INIT)) return fmi2Error;
    if (!inst->s.setup_done)
        return illegal(inst, fn, "fmi2SetupExperiment must be called after fmi2Instantiate and "
                       "before fmi2EnterInitializationMode (FMI 2.0 section 2.1.6)");
    inst->s.state = ST_INIT;
    compute_initial(&inst->s.v);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    static const char *const fn = "fmi2ExitInitializationMode";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_EXIT_INIT)) return fmi2Error;
    compute_initial(&inst->s.v);
    inst->s.time = inst->s.last_successful_time = inst->s.start_time;
    inst->s.state = ST_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    static const char *const fn = "fmi2Terminate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_TERMINATE)) return fmi2Error;
    inst->s.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    static const char *const fn = "fmi2Reset";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    snapshot_init(&inst->s);
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: get / set */

static const Var *lookup(Instance *inst, const char *fn, fmi2ValueReference vr, VType type) {
    const Var *var = var_by_vr(vr);
    if (!var) {
        illegal(inst, fn, "value reference %u does not exist", (unsigned)vr);
        return NULL;
    }
    if (var->type != type) {
        illegal(inst, fn, "value reference %u (%s) is a %s%s variable, not %s", (unsigned)vr,
                var->name, var->is_enum ? "Enumeration " : "", TYPE_NAME[var->type],
                TYPE_NAME[type]);
        return NULL;
    }
    return var;
}

/* NULL if var may be set in state st, else the rule (FMI 2.0 section 4.2.4 footnotes) */
static const char *set_violation(State st, const Var *v) {
    switch (st) {
    case ST_INSTANTIATED:
        if (v->variability != VA_CONSTANT && (v->initial == IN_EXACT || v->initial == IN_APPROX))
            return NULL;
        if (v->causality == CA_INPUT)
            return "inputs may be set only from initializationMode on (in instantiated only "
                   "variables with variability != constant and initial = exact or approx)";
        return "in instantiated only variables with variability != constant and initial = "
               "exact or approx may be set";
    case ST_INIT:
        if ((v->variability != VA_CONSTANT && v->initial == IN_EXACT)
            || v->causality == CA_INPUT)
            return NULL;
        return "in initializationMode only variables with variability != constant and "
               "initial = exact, or with causality = input, may be set";
    case ST_STEP_COMPLETE:
        if (v->causality == CA_INPUT
            || (v->causality == CA_PARAMETER && v->variability == VA_TUNABLE))
            return NULL;
        return "in stepComplete only variables with causality = input, or causality = "
               "parameter and variability = tunable, may be set";
    default:
        return "no variable may be set in this state";
    }
}

static fmi2Status set_values(Instance *inst, const char *fn, VType type,
                             const fmi2ValueReference vr[], size_t nvr, const void *value) {
    Line l;
    line_start(&l, inst, fn);
    line_vrs(&l, vr, nvr);
    line_add(&l, " value=");
    if (nvr && !value) {
        line_add(&l, "NULL");
    } else {
        line_add(&l, "[");
        for (size_t i = 0; i < nvr; i++) {
            if (i) line_add(&l, ",");
            switch (type) {
            case T_REAL: line_real(&l, ((const fmi2Real *)value)[i]); break;
            case T_INTEGER: line_add(&l, "%d", (int)((const fmi2Integer *)value)[i]); break;
            case T_BOOLEAN: line_add(&l, "%d", (int)((const fmi2Boolean *)value)[i]); break;
            case T_STRING: {
                fmi2String s = ((const fmi2String *)value)[i];
                if (s) line_quoted(&l, s);
                else line_add(&l, "NULL");
                break;
            }
            }
        }
        line_add(&l, "]");
    }
    write_line(inst->trace, &l);

    if (!state_ok(inst, fn, MASK_SET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value))
        return illegal(inst, fn, "nvr=%zu but vr or value is NULL", nvr);
    State st = (State)inst->s.state;
    for (size_t i = 0; i < nvr; i++) {
        const Var *var = lookup(inst, fn, vr[i], type);
        if (!var) return fmi2Error;
        const char *rule = set_violation(st, var);
        if (rule)
            return illegal(inst, fn, "%s (vr %u, %s, %s): %s", var->name, (unsigned)vr[i],
                           CAUSALITY_NAME[var->causality],
                           VARIABILITY_NAME[var->variability], rule);
        if (var->is_enum) {
            fmi2Integer e = ((const fmi2Integer *)value)[i];
            if (e < MODE_MIN || e > MODE_MAX)
                return illegal(inst, fn, "%s (vr %u): %d is not an item of the enumeration "
                               "Mode (off=1, on=2, auto=3)", var->name, (unsigned)vr[i], (int)e);
        }
        if (type == T_STRING) {
            fmi2String s = ((const fmi2String *)value)[i];
            if (!s) return illegal(inst, fn, "%s (vr %u): value is NULL", var->name,
                                   (unsigned)vr[i]);
            if (strlen(s) > QC_STRLEN)
                return failed(inst, fn, "%s (vr %u): %zu bytes, more than the %d bytes "
                              QC_MODEL_IDENTIFIER " stores", var->name, (unsigned)vr[i],
                              strlen(s), QC_STRLEN);
        }
    }
    Values *v = &inst->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const Var *var = var_by_vr(vr[i]);
        void *p = field(v, var);
        switch (type) {
        case T_REAL: *(fmi2Real *)p = ((const fmi2Real *)value)[i]; break;
        case T_INTEGER: *(fmi2Integer *)p = ((const fmi2Integer *)value)[i]; break;
        case T_BOOLEAN:
            *(fmi2Boolean *)p = ((const fmi2Boolean *)value)[i] ? fmi2True : fmi2False;
            break;
        case T_STRING: {
            fmi2String s = ((const fmi2String *)value)[i];
            memcpy(p, s, strlen(s) + 1);
            break;
        }
        }
    }
    if (st == ST_INSTANTIATED || st == ST_INIT) compute_initial(v);
    else if (QC_FEEDTHROUGH) compute_feedthrough(v);
    return fmi2OK;
}

static fmi2Status get_values(Instance *inst, const char *fn, VType type,
                             const fmi2ValueReference vr[], size_t nvr, void *value) {
    Line l;
    line_start(&l, inst, fn);
    line_vrs(&l, vr, nvr);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value))
        return illegal(inst, fn, "nvr=%zu but vr or value is NULL", nvr);
    for (size_t i = 0; i < nvr; i++) {
        const Var *var = lookup(inst, fn, vr[i], type);
        if (!var) return fmi2Error;
        if (inst->s.state == ST_INIT && var->causality != CA_OUTPUT)
            return illegal(inst, fn, "%s (vr %u, %s): in initializationMode only variables "
                           "with causality = output may be read", var->name, (unsigned)vr[i],
                           CAUSALITY_NAME[var->causality]);
    }
    Values *v = &inst->s.v;
    for (size_t i = 0; i < nvr; i++) {
        const Var *var = var_by_vr(vr[i]);
        void *p = field(v, var);
        switch (type) {
        case T_REAL: ((fmi2Real *)value)[i] = *(fmi2Real *)p; break;
        case T_INTEGER: ((fmi2Integer *)value)[i] = *(fmi2Integer *)p; break;
        case T_BOOLEAN: ((fmi2Boolean *)value)[i] = *(fmi2Boolean *)p; break;
        case T_STRING: ((fmi2String *)value)[i] = (const char *)p; break;
        }
    }
    return fmi2OK;
}

#define GETTER(Name, T, ctype)                                                                 \
    fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                             ctype value[]) {                                                  \
        if (!c) return null_component("fmi2Get" #Name);                                      \
        return get_values((Instance *)c, "fmi2Get" #Name, T, vr, nvr, (void *)value);          \
    }
#define SETTER(Name, T, ctype)                                                                 \
    fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                             const ctype value[]) {                                            \
        if (!c) return null_component("fmi2Set" #Name);                                      \
        return set_values((Instance *)c, "fmi2Set" #Name, T, vr, nvr, (const void *)value);    \
    }

GETTER(Real, T_REAL, fmi2Real)
GETTER(Integer, T_INTEGER, fmi2Integer)
GETTER(Boolean, T_BOOLEAN, fmi2Boolean)
GETTER(String, T_STRING, fmi2String)
SETTER(Real, T_REAL, fmi2Real)
SETTER(Integer, T_INTEGER, fmi2Integer)
SETTER(Boolean, T_BOOLEAN, fmi2Boolean)
SETTER(String, T_STRING, fmi2String)

/* ---------------------------------------------------------------- FMI: FMU state */

static Snapshot *checked_state(Instance *inst, const char *fn, fmi2FMUstate state) {
    Snapshot *s = (Snapshot *)state;
    if (!s) {
        illegal(inst, fn, "FMUstate is NULL");
        return NULL;
    }
    if (!snapshot_valid(s)) {
        illegal(inst, fn, "FMUstate was not made by fmi2GetFMUstate / fmi2DeSerializeFMUstate "
                "of " QC_MODEL_IDENTIFIER " (or was freed)");
        return NULL;
    }
    return s;
}

static void line_state(Line *l, const void *p) { line_add(l, " FMUstate=%p", p); }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2GetFMUstate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_state(&l, FMUstate ? *FMUstate : NULL);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!FMUstate) return illegal(inst, fn, "FMUstate (the fmi2FMUstate*) is NULL");
    Snapshot *s;
    if (*FMUstate) {
        /* "If on entry *FMUstate is not NULL, it was returned by a previous call" */
        if (!(s = checked_state(inst, fn, *FMUstate))) return fmi2Error;
    } else {
        s = (Snapshot *)inst->allocate(1, sizeof(Snapshot));
        if (!s) return failed(inst, fn, "out of memory");
    }
    memcpy(s, &inst->s, sizeof *s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    static const char *const fn = "fmi2SetFMUstate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_state(&l, FMUstate);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    Snapshot *s = checked_state(inst, fn, FMUstate);
    if (!s) return fmi2Error;
    memcpy(&inst->s, s, sizeof *s);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2FreeFMUstate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_state(&l, FMUstate ? *FMUstate : NULL);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!FMUstate) return illegal(inst, fn, "FMUstate (the fmi2FMUstate*) is NULL");
    if (!*FMUstate) return fmi2OK; /* "If *FMUstate is NULL, the call is ignored" */
    Snapshot *s = checked_state(inst, fn, *FMUstate);
    if (!s) return fmi2Error;
    s->magic = 0;
    inst->release(s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    static const char *const fn = "fmi2SerializedFMUstateSize";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_state(&l, FMUstate);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!checked_state(inst, fn, FMUstate)) return fmi2Error;
    if (!size) return illegal(inst, fn, "size is NULL");
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    static const char *const fn = "fmi2SerializeFMUstate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_state(&l, FMUstate);
    line_add(&l, " size=%zu", size);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    Snapshot *s = checked_state(inst, fn, FMUstate);
    if (!s) return fmi2Error;
    if (!serializedState) return illegal(inst, fn, "serializedState is NULL");
    if (size < sizeof(Snapshot))
        return illegal(inst, fn, "size=%zu is less than fmi2SerializedFMUstateSize = %zu", size,
                       sizeof(Snapshot));
    memcpy(serializedState, s, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    static const char *const fn = "fmi2DeSerializeFMUstate";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_add(&l, " size=%zu", size);
    line_state(&l, FMUstate ? *FMUstate : NULL);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_ALL_BUT_FATAL)) return fmi2Error;
    if (!serializedState || !FMUstate)
        return illegal(inst, fn, "serializedState or FMUstate is NULL");
    if (size != sizeof(Snapshot))
        return illegal(inst, fn, "size=%zu is not the serialized size %zu of a "
                       QC_MODEL_IDENTIFIER " state", size, sizeof(Snapshot));
    Snapshot tmp;
    memcpy(&tmp, serializedState, sizeof tmp);
    if (!snapshot_valid(&tmp))
        return illegal(inst, fn, "the bytes are not a serialized state of this FMU (magic, "
                       "layout, variant or guid differ)");
    tmp.v.us[QC_STRLEN] = tmp.v.prefix[QC_STRLEN] = tmp.v.ys[2 * QC_STRLEN] = '\0';
    Snapshot *s;
    if (*FMUstate) {
        if (!(s = checked_state(inst, fn, *FMUstate))) return fmi2Error;
    } else {
        s = (Snapshot *)inst->allocate(1, sizeof(Snapshot));
        if (!s) return failed(inst, fn, "out of memory");
    }
    memcpy(s, &tmp, sizeof tmp);
    *FMUstate = s;
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: not provided */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    static const char *const fn = "fmi2GetDirectionalDerivative";
    Instance *inst = (Instance *)c;
    (void)vUnknown_ref, (void)vKnown_ref, (void)dvKnown, (void)dvUnknown;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_add(&l, " nUnknown=%zu nKnown=%zu", nUnknown, nKnown);
    write_line(inst->trace, &l);
    return illegal(inst, fn, "not provided: providesDirectionalDerivative=\"false\"");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    static const char *const fn = "fmi2SetRealInputDerivatives";
    Instance *inst = (Instance *)c;
    (void)order, (void)value;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_vrs(&l, vr, nvr);
    write_line(inst->trace, &l);
    return illegal(inst, fn, "not provided: canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    static const char *const fn = "fmi2GetRealOutputDerivatives";
    Instance *inst = (Instance *)c;
    (void)order, (void)value;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    line_vrs(&l, vr, nvr);
    write_line(inst->trace, &l);
    return illegal(inst, fn, "not provided: maxOutputDerivativeOrder=\"0\"");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    static const char *const fn = "fmi2CancelStep";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    Line l;
    line_start(&l, inst, fn);
    write_line(inst->trace, &l);
    return illegal(inst, fn, "fmi2CancelStep is allowed only in stepInProgress, which "
                   QC_MODEL_IDENTIFIER " never enters (fmi2DoStep never returns fmi2Pending)");
}

/* ---------------------------------------------------------------- FMI: stepping */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    static const char *const fn = "fmi2DoStep";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    const double t = currentCommunicationPoint, h = communicationStepSize;
    Line l;
    line_start(&l, inst, fn);
    line_add(&l, " t=");
    line_real(&l, t);
    line_add(&l, " h=");
    line_real(&l, h);
    line_add(&l, " noSetFMUStatePriorToCurrentPoint=%d", (int)noSetFMUStatePriorToCurrentPoint);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_DO_STEP)) return fmi2Error;

    Snapshot *s = &inst->s;
    char a[40], b[40];
    if (!isfinite(t)) return illegal(inst, fn, "currentCommunicationPoint is not finite");
    if (!(h > 0) || !isfinite(h)) {
        fmt_real(a, sizeof a, h);
        return illegal(inst, fn, "communicationStepSize=%s is not > 0", a);
    }
    if (!close_to(t, s->time)) {
        fmt_real(a, sizeof a, t);
        fmt_real(b, sizeof b, s->time);
        return illegal(inst, fn, "currentCommunicationPoint=%s differs from the FMU's time %s "
                       "(it must be the previous currentCommunicationPoint + "
                       "communicationStepSize, or startTime for the first step)", a, b);
    }
    if (s->stop_time_defined && t + h > s->stop_time + 1e-9 * fmax(1.0, fabs(s->stop_time))) {
        fmt_real(a, sizeof a, t + h);
        fmt_real(b, sizeof b, s->stop_time);
        return illegal(inst, fn, "currentCommunicationPoint + communicationStepSize = %s is "
                       "beyond the stopTime %s of fmi2SetupExperiment", a, b);
    }
    if (!QC_VARIABLE_STEP && s->have_first_h && fabs(h - s->first_h) > 1e-9 * s->first_h) {
        fmt_real(a, sizeof a, h);
        fmt_real(b, sizeof b, s->first_h);
        return illegal(inst, fn, "canHandleVariableCommunicationStepSize=\"false\": "
                       "communicationStepSize=%s differs from the first step size %s", a, b);
    }
    if (!s->have_first_h) {
        s->have_first_h = 1;
        s->first_h = h;
    }

    Values *v = &s->v;
    const double u0 = v->u, ta = v->terminate_at;
    if (ta >= 0 && t + h >= ta - 1e-9 * fmax(1.0, fabs(ta))) {
        /* the FMU asks to terminate: integrate up to terminate_at only, then Discard */
        const double t_end = fmax(t, fmin(ta, t + h));
        v->x += (t_end - t) * (u0 + v->k);
        v->energy += (t_end - t) * (u0 * u0);
        v->yd = u0;
        if (!QC_FEEDTHROUGH) compute_feedthrough(v);
        s->time = s->last_successful_time = t_end;
        s->terminated = 1;
        s->state = ST_STEP_FAILED;
        fmt_real(a, sizeof a, ta);
        fmt_real(b, sizeof b, t_end);
        Line d = {.len = 0};
        line_add(&d, "DISCARD %s %s: terminate_at=%s reached, integrated up to t=%s, "
                 "fmi2Terminated=true", inst->name, fn, a, b);
        write_line(inst->trace, &d);
        if (inst->log_discard) {
            char msg[MSG_MAX];
            snprintf(msg, sizeof msg, "terminate_at = %s s reached: integrated up to t = %s s; "
                     "fmi2GetBooleanStatus(fmi2Terminated) is true, fmi2DoStep returns "
                     "fmi2Discard", a, b);
            log_msg(inst, fmi2Discard, "logStatusDiscard", msg);
        }
        return fmi2Discard;
    }
    v->x += h * (u0 + v->k);
    v->energy += h * (u0 * u0);
    v->yd = u0;
    v->steps++;
    if (!QC_FEEDTHROUGH) compute_feedthrough(v);
    s->time = s->last_successful_time = t + h;
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: status */

static int status_ok(Instance *inst, const char *fn, fmi2StatusKind kind, const void *value) {
    static const char *const KIND[] = {"fmi2DoStepStatus", "fmi2PendingStatus",
                                       "fmi2LastSuccessfulTime", "fmi2Terminated"};
    Line l;
    line_start(&l, inst, fn);
    if ((int)kind >= 0 && (int)kind <= 3) line_add(&l, " kind=%s", KIND[kind]);
    else line_add(&l, " kind=%d", (int)kind);
    write_line(inst->trace, &l);
    if (!state_ok(inst, fn, MASK_STATUS)) return 0;
    if ((int)kind < 0 || (int)kind > 3) {
        illegal(inst, fn, "%d is not an fmi2StatusKind", (int)kind);
        return 0;
    }
    if (!value) {
        illegal(inst, fn, "value is NULL");
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    static const char *const fn = "fmi2GetStatus";
    if (!c) return null_component(fn);
    if (!status_ok((Instance *)c, fn, s, value)) return fmi2Error;
    return fmi2Discard; /* fmi2DoStepStatus: only after fmi2Pending, which never happens */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    static const char *const fn = "fmi2GetRealStatus";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    if (!status_ok(inst, fn, s, value)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = inst->s.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    static const char *const fn = "fmi2GetIntegerStatus";
    if (!c) return null_component(fn);
    if (!status_ok((Instance *)c, fn, s, value)) return fmi2Error;
    return fmi2Discard; /* FMI 2.0 defines no Integer status */
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    static const char *const fn = "fmi2GetBooleanStatus";
    Instance *inst = (Instance *)c;
    if (!inst) return null_component(fn);
    if (!status_ok(inst, fn, s, value)) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = inst->s.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    static const char *const fn = "fmi2GetStringStatus";
    if (!c) return null_component(fn);
    if (!status_ok((Instance *)c, fn, s, value)) return fmi2Error;
    return fmi2Discard; /* fmi2PendingStatus: only while fmi2Pending */
}
