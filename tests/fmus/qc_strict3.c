/* QcStrict3: a strict FMI 3.0 co-simulation test FMU, written from the FMI 3.0 standard
 * (section 4: the co-simulation state machine; section 2.2.10: the get/set rules; section 2.4.7:
 * causality, variability, initial).
 *
 * Every call the standard forbids returns fmi3Error, puts the instance in its Error state and
 * is logged ("illegal call: ...", category logStatusError) and, if the environment variable
 * QC_STRICT_TRACE names a file at instantiation, every call is appended to it as one line
 * "<instance> <function> <state before>" and every illegal one as
 * "ILLEGAL <instance> <function>: in state <state>: <rule>".
 *
 * Variables (value reference, name, type; see tests/fmus/qc_strict3.py for the description):
 *   0 time (independent), 1 u -> 2 y = gain * u (direct feedthrough), 3 x (output, initial
 *   exact: x += u h per step), 4 gain (fixed parameter), 5 k (tunable parameter: y += k),
 *   then pairs "u<T>" -> "y<T>" for Float32, Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64,
 *   UInt64, Boolean, String, Binary (outputs latched at the end of each step from the inputs at
 *   its start: y = 2 u for Float32, u + 1 for integers, !u, "qc:" + u, the bytes reversed),
 *   an array a Float64[3] -> ya = 2 a (latched), steps (Int32, output: steps taken), then
 *   direct feedthrough pairs "in<T>" -> "out<T>" (out = in, read back exactly, whenever read)
 *   for every type: Float32, Float64, Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64,
 *   UInt64, Boolean, String, Binary and Enumeration (type Mode; Enumerations are accessed
 *   with fmi3GetInt64/fmi3SetInt64, any other access is illegal).
 * A String set must be valid UTF-8 (FMI 3.0: an fmi3String is UTF-8 encoded);
 * anything else is an illegal call.
 * No global mutable state: every instance owns its values, its trace path and its callbacks.
 */
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi3Functions.h"

#define QC_GUID_STR "{qc-strict3}"
#ifndef QC_GUID
#define QC_GUID QC_GUID_STR
#endif
#define QC_STRLEN 255
#define QC_BINLEN 64
#define QC_MAGIC 0x51433353u /* "QC3S" */

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR, ST_FATAL, ST_COUNT } State;
static const char *const STATE_NAME[ST_COUNT] = {"Instantiated", "InitializationMode",
                                                 "StepMode", "Terminated", "Error", "Fatal"};
#define BIT(s) (1u << (s))
#define MASK_ANY_BUT_FATAL (BIT(ST_INSTANTIATED) | BIT(ST_INIT) | BIT(ST_STEP) | \
                            BIT(ST_TERMINATED) | BIT(ST_ERROR))
#define MASK_GET (BIT(ST_INIT) | BIT(ST_STEP) | BIT(ST_TERMINATED) | BIT(ST_ERROR))
#define MASK_SET (BIT(ST_INSTANTIATED) | BIT(ST_INIT) | BIT(ST_STEP))

typedef enum { T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL,
               T_STR, T_BIN, T_ENUM } VType;
static const char *const TYPE_NAME[] = {"Float64", "Float32", "Int8", "UInt8", "Int16",
                                        "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                                        "Boolean", "String", "Binary", "Enumeration"};
typedef enum { CA_PARAMETER, CA_INPUT, CA_OUTPUT, CA_INDEPENDENT } Causality;
static const char *const CAUSALITY_NAME[] = {"parameter", "input", "output", "independent"};
typedef enum { VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS } Variability;
typedef enum { IN_NONE, IN_EXACT, IN_CALCULATED } Initial;

/* one numeric scalar, whatever its type */
typedef union {
    double d;
    int64_t i;
    uint64_t u;
} Num;

#define N_NUM 64
typedef struct {
    const char *name;
    VType type;
    Causality causality;
    Variability variability;
    Initial initial;
    int slot; /* first Num (numeric), or string/binary index */
    int size; /* elements */
} Var;

/* slots: 0 time, 1 u, 2 y, 3 x, 4 gain, 5 k, 6.. the typed pairs, 30..32 a, 33..35 ya, 36 steps,
 * 37..48 the feedthrough inputs (an output "out<T>" reads its input's slot); strings and
 * binaries: 0 u, 1 y, 2 the feedthrough input */
static const Var VARS[] = {
    {"time", T_F64, CA_INDEPENDENT, VA_CONTINUOUS, IN_NONE, 0, 1},
    {"u", T_F64, CA_INPUT, VA_CONTINUOUS, IN_NONE, 1, 1},
    {"y", T_F64, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 2, 1},
    {"x", T_F64, CA_OUTPUT, VA_CONTINUOUS, IN_EXACT, 3, 1},
    {"gain", T_F64, CA_PARAMETER, VA_FIXED, IN_EXACT, 4, 1},
    {"k", T_F64, CA_PARAMETER, VA_TUNABLE, IN_EXACT, 5, 1},
    {"uFloat32", T_F32, CA_INPUT, VA_CONTINUOUS, IN_NONE, 6, 1},
    {"yFloat32", T_F32, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 7, 1},
    {"uInt8", T_I8, CA_INPUT, VA_DISCRETE, IN_NONE, 8, 1},
    {"yInt8", T_I8, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 9, 1},
    {"uUInt8", T_U8, CA_INPUT, VA_DISCRETE, IN_NONE, 10, 1},
    {"yUInt8", T_U8, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 11, 1},
    {"uInt16", T_I16, CA_INPUT, VA_DISCRETE, IN_NONE, 12, 1},
    {"yInt16", T_I16, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 13, 1},
    {"uUInt16", T_U16, CA_INPUT, VA_DISCRETE, IN_NONE, 14, 1},
    {"yUInt16", T_U16, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 15, 1},
    {"uInt32", T_I32, CA_INPUT, VA_DISCRETE, IN_NONE, 16, 1},
    {"yInt32", T_I32, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 17, 1},
    {"uUInt32", T_U32, CA_INPUT, VA_DISCRETE, IN_NONE, 18, 1},
    {"yUInt32", T_U32, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 19, 1},
    {"uInt64", T_I64, CA_INPUT, VA_DISCRETE, IN_NONE, 20, 1},
    {"yInt64", T_I64, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 21, 1},
    {"uUInt64", T_U64, CA_INPUT, VA_DISCRETE, IN_NONE, 22, 1},
    {"yUInt64", T_U64, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 23, 1},
    {"uBoolean", T_BOOL, CA_INPUT, VA_DISCRETE, IN_NONE, 24, 1},
    {"yBoolean", T_BOOL, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 25, 1},
    {"uString", T_STR, CA_INPUT, VA_DISCRETE, IN_NONE, 0, 1},
    {"yString", T_STR, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 1, 1},
    {"uBinary", T_BIN, CA_INPUT, VA_DISCRETE, IN_NONE, 0, 1},
    {"yBinary", T_BIN, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 1, 1},
    {"a", T_F64, CA_INPUT, VA_CONTINUOUS, IN_NONE, 30, 3},
    {"ya", T_F64, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 33, 3},
    {"steps", T_I32, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 36, 1},
    {"inFloat32", T_F32, CA_INPUT, VA_CONTINUOUS, IN_NONE, 37, 1},
    {"outFloat32", T_F32, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 37, 1},
    {"inFloat64", T_F64, CA_INPUT, VA_CONTINUOUS, IN_NONE, 38, 1},
    {"outFloat64", T_F64, CA_OUTPUT, VA_CONTINUOUS, IN_CALCULATED, 38, 1},
    {"inInt8", T_I8, CA_INPUT, VA_DISCRETE, IN_NONE, 39, 1},
    {"outInt8", T_I8, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 39, 1},
    {"inUInt8", T_U8, CA_INPUT, VA_DISCRETE, IN_NONE, 40, 1},
    {"outUInt8", T_U8, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 40, 1},
    {"inInt16", T_I16, CA_INPUT, VA_DISCRETE, IN_NONE, 41, 1},
    {"outInt16", T_I16, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 41, 1},
    {"inUInt16", T_U16, CA_INPUT, VA_DISCRETE, IN_NONE, 42, 1},
    {"outUInt16", T_U16, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 42, 1},
    {"inInt32", T_I32, CA_INPUT, VA_DISCRETE, IN_NONE, 43, 1},
    {"outInt32", T_I32, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 43, 1},
    {"inUInt32", T_U32, CA_INPUT, VA_DISCRETE, IN_NONE, 44, 1},
    {"outUInt32", T_U32, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 44, 1},
    {"inInt64", T_I64, CA_INPUT, VA_DISCRETE, IN_NONE, 45, 1},
    {"outInt64", T_I64, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 45, 1},
    {"inUInt64", T_U64, CA_INPUT, VA_DISCRETE, IN_NONE, 46, 1},
    {"outUInt64", T_U64, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 46, 1},
    {"inBoolean", T_BOOL, CA_INPUT, VA_DISCRETE, IN_NONE, 47, 1},
    {"outBoolean", T_BOOL, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 47, 1},
    {"inString", T_STR, CA_INPUT, VA_DISCRETE, IN_NONE, 2, 1},
    {"outString", T_STR, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 2, 1},
    {"inBinary", T_BIN, CA_INPUT, VA_DISCRETE, IN_NONE, 2, 1},
    {"outBinary", T_BIN, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 2, 1},
    {"inEnumeration", T_ENUM, CA_INPUT, VA_DISCRETE, IN_NONE, 48, 1},
    {"outEnumeration", T_ENUM, CA_OUTPUT, VA_DISCRETE, IN_CALCULATED, 48, 1},
};
#define N_VARS ((int)(sizeof VARS / sizeof VARS[0]))
enum { V_TIME, V_U, V_Y, V_X, V_GAIN, V_K };
#define FIRST_PAIR 6 /* uFloat32 */
#define V_A 30

/* an FMU state is a copy of this */
typedef struct {
    unsigned magic;
    int32_t state;
    double stop_time;
    int32_t stop_defined;
    Num num[N_NUM];
    char str[3][QC_STRLEN + 1];
    unsigned char bin[3][QC_BINLEN];
    size_t bin_size[3];
} Snapshot;

typedef struct {
    char name[128];
    char trace[1024];
    void *env;
    fmi3LogMessageCallback log;
    int logging_on;
    Snapshot s;
} Instance;

/* ---------------------------------------------------------------- trace and logging */

static void trace_line(const Instance *in, const char *fmt, ...) {
    if (!in->trace[0]) return;
    char line[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line - 1, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if (n > (int)sizeof line - 2) n = (int)sizeof line - 2;
    line[n++] = '\n';
    int fd = open(in->trace, O_WRONLY | O_APPEND | O_CREAT, 0644);
    if (fd < 0) return;
    ssize_t w = write(fd, line, (size_t)n); /* one write: lines of instances never mix */
    (void)w;
    close(fd);
}

static void logmsg(Instance *in, fmi3Status st, const char *cat, const char *msg) {
    if (in->log && (in->logging_on || st >= fmi3Error)) in->log(in->env, st, cat, msg);
}

static fmi3Status illegal(Instance *in, const char *fn, const char *fmt, ...) {
    char why[1024], msg[1400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    const char *st = STATE_NAME[in->s.state];
    trace_line(in, "ILLEGAL %s %s: in state %s: %s", in->name, fn, st, why);
    snprintf(msg, sizeof msg, "illegal call: %s in state %s: %s", fn, st, why);
    logmsg(in, fmi3Error, "logStatusError", msg);
    if (in->s.state != ST_FATAL) in->s.state = ST_ERROR;
    return fmi3Error;
}

static int state_ok(Instance *in, const char *fn, unsigned mask) {
    trace_line(in, "%s %s %s", in->name, fn, STATE_NAME[in->s.state]);
    if (mask & BIT(in->s.state)) return 1;
    char allowed[160] = "";
    for (int s = 0; s < ST_COUNT; s++)
        if (mask & BIT(s)) {
            if (allowed[0]) strcat(allowed, ", ");
            strcat(allowed, STATE_NAME[s]);
        }
    illegal(in, fn, "allowed only in state(s) %s (FMI 3.0 section 4.2)", allowed);
    return 0;
}

/* ---------------------------------------------------------------- the model */

static int is_float(VType t) { return t == T_F64 || t == T_F32; }

static void set_defaults(Snapshot *s) {
    memset(s, 0, sizeof *s);
    s->magic = QC_MAGIC;
    s->state = ST_INSTANTIATED;
    s->num[V_GAIN + 0].d = 1.0; /* gain */
    s->stop_time = INFINITY;
}

/* direct feedthrough, evaluated when read */
static double y_now(const Snapshot *s) { return s->num[4].d * s->num[1].d + s->num[5].d; }

/* the latched outputs from the current inputs */
static void latch(Snapshot *s) {
    Num *n = s->num;
    n[7].d = (double)(float)(2.0 * n[6].d);
    for (int k = 8; k <= 22; k += 2) n[k + 1].i = n[k].i + 1;
    n[23].u = n[22].u + 1;
    n[25].i = !n[24].i;
    snprintf(s->str[1], sizeof s->str[1], "qc:%.250s", s->str[0]);
    for (size_t i = 0; i < s->bin_size[0]; i++) s->bin[1][i] = s->bin[0][s->bin_size[0] - 1 - i];
    s->bin_size[1] = s->bin_size[0];
    for (int i = 0; i < 3; i++) n[33 + i].d = 2.0 * n[30 + i].d;
}

/* wrap an integer to its type's range (as the C conversion would) */
static int64_t wrap(VType t, int64_t v) {
    switch (t) {
    case T_I8: return (int8_t)v;
    case T_U8: return (uint8_t)v;
    case T_I16: return (int16_t)v;
    case T_U16: return (uint16_t)v;
    case T_I32: return (int32_t)v;
    case T_U32: return (uint32_t)v;
    default: return v;
    }
}

/* ---------------------------------------------------------------- get / set */

static const char *set_violation(State st, const Var *v) {
    if (v->causality == CA_INDEPENDENT) return "the independent variable cannot be set";
    switch (st) {
    case ST_INSTANTIATED: /* FMI 3.0: inputs too (their start values), as FMPy sets them */
        if (v->initial == IN_EXACT || v->causality == CA_INPUT) return NULL;
        return "in Instantiated only inputs and variables with initial = exact or approx may "
               "be set";
    case ST_INIT:
        if (v->initial == IN_EXACT || v->causality == CA_INPUT) return NULL;
        return "in InitializationMode only variables with initial = exact, or inputs, may be set";
    case ST_STEP:
        if (v->causality == CA_INPUT || (v->causality == CA_PARAMETER && v->variability == VA_TUNABLE))
            return NULL;
        return "in StepMode only inputs and tunable parameters may be set";
    default: return "no variable may be set in this state";
    }
}

/* the variables of vr[] checked against type t, the state and nValues; NULL: illegal */
static int check(Instance *in, const char *fn, VType t, const fmi3ValueReference vr[], size_t nvr,
                 size_t nValues, int setting, const void *values) {
    if (!state_ok(in, fn, setting ? MASK_SET : MASK_GET)) return 0;
    if (nvr && (!vr || !values)) return illegal(in, fn, "nValueReferences=%zu but an array is NULL", nvr), 0;
    size_t total = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi3ValueReference)N_VARS)
            return illegal(in, fn, "value reference %u does not exist", (unsigned)vr[i]), 0;
        const Var *v = &VARS[vr[i]];
        if (v->type != t && !(v->type == T_ENUM && t == T_I64)) /* Enumerations: Int64 */
            return illegal(in, fn, "value reference %u (%s) is a %s variable, not accessed as %s",
                           (unsigned)vr[i], v->name, TYPE_NAME[v->type], TYPE_NAME[t]), 0;
        if (setting) {
            const char *why = set_violation((State)in->s.state, v);
            if (why)
                return illegal(in, fn, "%s (vr %u, %s): %s", v->name, (unsigned)vr[i],
                               CAUSALITY_NAME[v->causality], why), 0;
        } else if (in->s.state == ST_INIT && v->causality != CA_OUTPUT) {
            return illegal(in, fn, "%s (vr %u, %s): in InitializationMode only outputs may be "
                           "read", v->name, (unsigned)vr[i], CAUSALITY_NAME[v->causality]), 0;
        }
        total += (size_t)v->size;
    }
    if (total != nValues)
        return illegal(in, fn, "nValues=%zu, but the value references have %zu values", nValues,
                       total), 0;
    return 1;
}

static fmi3Status get_num(Instance *in, const char *fn, VType t, const fmi3ValueReference vr[],
                          size_t nvr, void *values, size_t nValues) {
    if (!check(in, fn, t, vr, nvr, nValues, 0, values)) return fmi3Error;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const Var *v = &VARS[vr[i]];
        for (int e = 0; e < v->size; e++, k++) {
            Num n = in->s.num[v->slot + e];
            if (vr[i] == V_Y) n.d = y_now(&in->s);
            switch (t) {
            case T_F64: ((double *)values)[k] = n.d; break;
            case T_F32: ((float *)values)[k] = (float)n.d; break;
            case T_I8: ((int8_t *)values)[k] = (int8_t)n.i; break;
            case T_U8: ((uint8_t *)values)[k] = (uint8_t)n.i; break;
            case T_I16: ((int16_t *)values)[k] = (int16_t)n.i; break;
            case T_U16: ((uint16_t *)values)[k] = (uint16_t)n.i; break;
            case T_I32: ((int32_t *)values)[k] = (int32_t)n.i; break;
            case T_U32: ((uint32_t *)values)[k] = (uint32_t)n.i; break;
            case T_I64: ((int64_t *)values)[k] = n.i; break;
            case T_U64: ((uint64_t *)values)[k] = n.u; break;
            case T_BOOL: ((bool *)values)[k] = n.i != 0; break;
            default: break;
            }
        }
    }
    return fmi3OK;
}

static fmi3Status set_num(Instance *in, const char *fn, VType t, const fmi3ValueReference vr[],
                          size_t nvr, const void *values, size_t nValues) {
    if (!check(in, fn, t, vr, nvr, nValues, 1, values)) return fmi3Error;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const Var *v = &VARS[vr[i]];
        for (int e = 0; e < v->size; e++, k++) {
            Num *n = &in->s.num[v->slot + e];
            switch (t) {
            case T_F64:
                if (!isfinite(((const double *)values)[k]))
                    return illegal(in, fn, "%s = %g is not finite", v->name,
                                   ((const double *)values)[k]);
                n->d = ((const double *)values)[k];
                break;
            case T_F32: n->d = ((const float *)values)[k]; break;
            case T_I8: n->i = ((const int8_t *)values)[k]; break;
            case T_U8: n->i = ((const uint8_t *)values)[k]; break;
            case T_I16: n->i = ((const int16_t *)values)[k]; break;
            case T_U16: n->i = ((const uint16_t *)values)[k]; break;
            case T_I32: n->i = ((const int32_t *)values)[k]; break;
            case T_U32: n->i = ((const uint32_t *)values)[k]; break;
            case T_I64: n->i = ((const int64_t *)values)[k]; break;
            case T_U64: n->u = ((const uint64_t *)values)[k]; break;
            case T_BOOL: n->i = ((const bool *)values)[k] != 0; break;
            default: break;
            }
            if (!is_float(t) && t != T_U64 && t != T_BOOL) n->i = wrap(t, n->i);
        }
    }
    return fmi3OK;
}

/* ---------------------------------------------------------------- the API */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)requiredIntermediateVariables,
        (void)intermediateUpdate, (void)earlyReturnAllowed;
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    snprintf(in->name, sizeof in->name, "%s", instanceName ? instanceName : "");
    const char *trace = getenv("QC_STRICT_TRACE");
    if (trace) snprintf(in->trace, sizeof in->trace, "%s", trace);
    in->env = instanceEnvironment;
    in->log = logMessage;
    in->logging_on = loggingOn;
    set_defaults(&in->s);
    trace_line(in, "%s fmi3InstantiateCoSimulation startAndEnd", in->name);
    const char *why = !instanceName || !*instanceName ? "instanceName is empty"
                      : !instantiationToken || strcmp(instantiationToken, QC_GUID) ? "wrong instantiationToken"
                      : eventModeUsed ? "eventModeUsed: this FMU has no event mode"
                      : nRequiredIntermediateVariables ? "no intermediate update" : NULL;
    if (why) {
        trace_line(in, "ILLEGAL %s fmi3InstantiateCoSimulation: in state startAndEnd: %s",
                   in->name, why);
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", why);
        free(in);
        return NULL;
    }
    return in;
}

#define INST(fn)                           \
    Instance *in = (Instance *)instance;   \
    static const char *const fn_ = fn;     \
    if (!in) return fmi3Error;

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *in = instance;
    if (!in) return;
    trace_line(in, "%s fmi3FreeInstance %s", in->name, STATE_NAME[in->s.state]);
    free(in);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n,
                               const fmi3String categories[]) {
    INST("fmi3SetDebugLogging");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    for (size_t i = 0; i < n; i++)
        if (!categories || !categories[i]
            || (strcmp(categories[i], "logStatusError") && strcmp(categories[i], "logCalls")))
            return illegal(in, fn_, "unknown log category %s",
                           categories && categories[i] ? categories[i] : "NULL");
    in->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined, (void)tolerance;
    INST("fmi3EnterInitializationMode");
    if (!state_ok(in, fn_, BIT(ST_INSTANTIATED))) return fmi3Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime)))
        return illegal(in, fn_, "startTime %g, stopTime %g", startTime, stopTime);
    in->s.num[V_TIME].d = startTime;
    in->s.stop_time = stopTimeDefined ? stopTime : INFINITY;
    in->s.state = ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INST("fmi3ExitInitializationMode");
    if (!state_ok(in, fn_, BIT(ST_INIT))) return fmi3Error;
    latch(&in->s);
    in->s.state = ST_STEP;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    INST("fmi3DoStep");
    if (!state_ok(in, fn_, BIT(ST_STEP))) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return illegal(in, fn_, "an output argument is NULL");
    double now = in->s.num[V_TIME].d, tol = 1e-9 * fmax(1.0, fabs(now));
    if (!(h > 0)) return illegal(in, fn_, "communicationStepSize=%g is not > 0", h);
    if (fabs(t - now) > tol)
        return illegal(in, fn_, "currentCommunicationPoint=%.17g differs from the FMU's time %.17g",
                       t, now);
    if (t + h > in->s.stop_time + tol)
        return illegal(in, fn_, "a step to %.17g goes beyond the stopTime %.17g", t + h,
                       in->s.stop_time);
    in->s.num[V_X].d += in->s.num[V_U].d * h;
    latch(&in->s);
    in->s.num[36].i += 1;
    in->s.num[V_TIME].d = t + h;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = t + h;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INST("fmi3Terminate");
    if (!state_ok(in, fn_, BIT(ST_STEP))) return fmi3Error;
    in->s.state = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INST("fmi3Reset");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    set_defaults(&in->s);
    return fmi3OK;
}

#define NUMERIC(Name, T, ctype)                                                              \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             ctype values[], size_t nValues) {                              \
        INST("fmi3Get" #Name);                                                              \
        return get_num(in, fn_, T, vr, nvr, values, nValues);                               \
    }                                                                                       \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const ctype values[], size_t nValues) {                        \
        INST("fmi3Set" #Name);                                                              \
        return set_num(in, fn_, T, vr, nvr, values, nValues);                               \
    }

NUMERIC(Float64, T_F64, fmi3Float64)
NUMERIC(Float32, T_F32, fmi3Float32)
NUMERIC(Int8, T_I8, fmi3Int8)
NUMERIC(UInt8, T_U8, fmi3UInt8)
NUMERIC(Int16, T_I16, fmi3Int16)
NUMERIC(UInt16, T_U16, fmi3UInt16)
NUMERIC(Int32, T_I32, fmi3Int32)
NUMERIC(UInt32, T_U32, fmi3UInt32)
NUMERIC(Int64, T_I64, fmi3Int64)
NUMERIC(UInt64, T_U64, fmi3UInt64)
NUMERIC(Boolean, T_BOOL, fmi3Boolean)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    INST("fmi3GetString");
    if (!check(in, fn_, T_STR, vr, nvr, nValues, 0, values)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = in->s.str[VARS[vr[i]].slot];
    return fmi3OK;
}

/* whether s is well-formed UTF-8 (no overlong forms, no surrogates, nothing beyond
 * U+10FFFF) */
static int utf8_valid(const unsigned char *s) {
    while (*s) {
        unsigned c = *s++;
        int more;
        unsigned lo = 0x80, hi = 0xBF;
        if (c < 0x80) continue;
        if (c >= 0xC2 && c <= 0xDF) more = 1;
        else if (c >= 0xE0 && c <= 0xEF) {
            more = 2;
            if (c == 0xE0) lo = 0xA0;
            if (c == 0xED) hi = 0x9F;
        } else if (c >= 0xF0 && c <= 0xF4) {
            more = 3;
            if (c == 0xF0) lo = 0x90;
            if (c == 0xF4) hi = 0x8F;
        } else
            return 0;
        for (int k = 0; k < more; k++, s++) {
            if (*s < lo || *s > hi) return 0;
            lo = 0x80, hi = 0xBF;
        }
    }
    return 1;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    INST("fmi3SetString");
    if (!check(in, fn_, T_STR, vr, nvr, nValues, 1, values)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!values[i] || strlen(values[i]) > QC_STRLEN)
            return illegal(in, fn_, "a string is NULL or longer than %d bytes", QC_STRLEN);
        if (!utf8_valid((const unsigned char *)values[i]))
            return illegal(in, fn_, "%s: the string is not valid UTF-8 (FMI 3.0 strings are "
                           "UTF-8)", VARS[vr[i]].name);
        snprintf(in->s.str[VARS[vr[i]].slot], QC_STRLEN + 1, "%s", values[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    INST("fmi3GetBinary");
    if (!check(in, fn_, T_BIN, vr, nvr, nValues, 0, values)) return fmi3Error;
    if (nvr && !valueSizes) return illegal(in, fn_, "valueSizes is NULL");
    for (size_t i = 0; i < nvr; i++) {
        int slot = VARS[vr[i]].slot;
        values[i] = in->s.bin[slot];
        valueSizes[i] = in->s.bin_size[slot];
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    INST("fmi3SetBinary");
    if (!check(in, fn_, T_BIN, vr, nvr, nValues, 1, values)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!valueSizes || valueSizes[i] > QC_BINLEN || (valueSizes[i] && !values[i]))
            return illegal(in, fn_, "a binary value is NULL or longer than %d bytes", QC_BINLEN);
        int slot = VARS[vr[i]].slot;
        memcpy(in->s.bin[slot], values[i], valueSizes[i]);
        in->s.bin_size[slot] = valueSizes[i];
    }
    return fmi3OK;
}

/* ---------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INST("fmi3GetFMUState");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    if (!FMUState) return illegal(in, fn_, "FMUState is NULL");
    Snapshot *s = *FMUState ? (Snapshot *)*FMUState : malloc(sizeof *s);
    if (*FMUState && s->magic != QC_MAGIC) return illegal(in, fn_, "not an FMU state of QcStrict3");
    *s = in->s;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INST("fmi3SetFMUState");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    const Snapshot *s = FMUState;
    if (!s || s->magic != QC_MAGIC) return illegal(in, fn_, "not an FMU state of QcStrict3");
    in->s = *s;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INST("fmi3FreeFMUState");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    if (!FMUState) return illegal(in, fn_, "FMUState is NULL");
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INST("fmi3SerializedFMUStateSize");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    if (!FMUState || !size) return illegal(in, fn_, "FMUState or size is NULL");
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte data[],
                                 size_t size) {
    INST("fmi3SerializeFMUState");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    if (!FMUState || !data || size < sizeof(Snapshot)) return illegal(in, fn_, "bad arguments");
    memcpy(data, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte data[], size_t size,
                                   fmi3FMUState *FMUState) {
    INST("fmi3DeserializeFMUState");
    if (!state_ok(in, fn_, MASK_ANY_BUT_FATAL)) return fmi3Error;
    if (!data || size != sizeof(Snapshot) || !FMUState
        || ((const Snapshot *)data)->magic != QC_MAGIC)
        return illegal(in, fn_, "not a serialized FMU state of QcStrict3");
    Snapshot *s = malloc(sizeof *s);
    memcpy(s, data, sizeof *s);
    *FMUState = s;
    return fmi3OK;
}

/* ---------------------------------------------------------------- everything else: illegal */

#define REFUSED(Name, ...)                                       \
    fmi3Status fmi3##Name(fmi3Instance instance, ##__VA_ARGS__) { \
        INST("fmi3" #Name);                                      \
        state_ok(in, fn_, MASK_ANY_BUT_FATAL);                   \
        return illegal(in, fn_, "not supported by this FMU (co-simulation without events, "  \
                       "clocks, structural parameters or derivatives)");               \
    }

REFUSED(EnterEventMode)
REFUSED(EnterStepMode)
REFUSED(EnterConfigurationMode)
REFUSED(ExitConfigurationMode)
REFUSED(EvaluateDiscreteStates)
REFUSED(EnterContinuousTimeMode)
REFUSED(GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
REFUSED(SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
REFUSED(GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
REFUSED(GetVariableDependencies, fmi3ValueReference d, size_t e[], fmi3ValueReference i[],
        size_t ei[], fmi3DependencyKind k[], size_t n)
REFUSED(GetDirectionalDerivative, const fmi3ValueReference u[], size_t nu,
        const fmi3ValueReference k[], size_t nk, const fmi3Float64 s[], size_t ns,
        fmi3Float64 r[], size_t nr)
REFUSED(GetAdjointDerivative, const fmi3ValueReference u[], size_t nu,
        const fmi3ValueReference k[], size_t nk, const fmi3Float64 s[], size_t ns,
        fmi3Float64 r[], size_t nr)
REFUSED(GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 o[],
        fmi3Float64 v[], size_t n)
REFUSED(GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 iv[],
        fmi3IntervalQualifier q[])
REFUSED(GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 c[],
        fmi3UInt64 r[], fmi3IntervalQualifier q[])
REFUSED(GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 s[])
REFUSED(GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 c[],
        fmi3UInt64 r[])
REFUSED(SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 iv[])
REFUSED(SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 c[],
        const fmi3UInt64 r[])
REFUSED(SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 s[])
REFUSED(SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 c[],
        const fmi3UInt64 r[])
REFUSED(ActivateModelPartition, fmi3ValueReference c, fmi3Float64 t)
REFUSED(UpdateDiscreteStates, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *c, fmi3Boolean *d,
        fmi3Boolean *e, fmi3Float64 *f)
REFUSED(CompletedIntegratorStep, fmi3Boolean a, fmi3Boolean *b, fmi3Boolean *c)
REFUSED(SetTime, fmi3Float64 t)
REFUSED(SetContinuousStates, const fmi3Float64 x[], size_t n)
REFUSED(GetContinuousStateDerivatives, fmi3Float64 x[], size_t n)
REFUSED(GetEventIndicators, fmi3Float64 x[], size_t n)
REFUSED(GetContinuousStates, fmi3Float64 x[], size_t n)
REFUSED(GetNominalsOfContinuousStates, fmi3Float64 x[], size_t n)
REFUSED(GetNumberOfEventIndicators, size_t *n)
REFUSED(GetNumberOfContinuousStates, size_t *n)

fmi3Instance fmi3InstantiateModelExchange(fmi3String a, fmi3String b, fmi3String c, fmi3Boolean d,
                                          fmi3Boolean e, fmi3InstanceEnvironment f,
                                          fmi3LogMessageCallback g) {
    (void)a, (void)b, (void)c, (void)d, (void)e, (void)f, (void)g;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String a, fmi3String b, fmi3String c,
                                               fmi3Boolean d, fmi3Boolean e,
                                               fmi3InstanceEnvironment f, fmi3LogMessageCallback g,
                                               fmi3ClockUpdateCallback h,
                                               fmi3LockPreemptionCallback i,
                                               fmi3UnlockPreemptionCallback j) {
    (void)a, (void)b, (void)c, (void)d, (void)e, (void)f, (void)g, (void)h, (void)i, (void)j;
    return NULL;
}
