/* Our FMU binary's FMI 3.0 co-simulation API, on the same instance core as fmi2.c.
 *
 * The unit is the same Python object; only the interface differs (FMI 3.0 sections 2 and 4):
 * - value references are the unit's FMI 3.0 variables (QcbTables.group: an array `q` of the
 *   scalars q[1]..q[18], or one scalar), then one more: the independent variable `time`;
 *   a get/set passes every element of every array (nValues), in order;
 * - Float64 are the unit's Reals, Int64 its Integers, Boolean (one byte) its Booleans, String
 *   its Strings; the unit has no Float32, Int8..Int32, UInt*, Binary or Clock variables, so a
 *   call of those with a value reference is illegal (with none it does nothing);
 * - fmi3EnterInitializationMode sets up the experiment (FMI 2.0's fmi2SetupExperiment);
 *   fmi3DoStep answers lastSuccessfulTime and terminateSimulation (the unit ended the
 *   simulation), never an event or an early return;
 * - Configuration Mode (no structural parameters), Event Mode, clocks, Model Exchange and
 *   Scheduled Execution are not supported: those calls are illegal and say so.
 */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"
#include "python_start.h"
#include "qc_alloc.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif
#ifndef FMU_GUID
#error "compile with -DFMU_GUID=\"{...}\""
#endif

typedef struct {
    Inst in; /* first: an Instance* is an Inst* */
    fmi3LogMessageCallback log;
} Instance;

static void sink(Inst *base, int status, const char *category, const char *msg) {
    ((Instance *)base)->log(base->env, (fmi3Status)status, category, msg);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

/* resourcePath: a native path to the resources folder (FMI 3.0: with a trailing '/') */
static int resources_path(const char *path, char *out, size_t n) {
    if (!path || !*path) return resources_dir(NULL, out, n);
    size_t len = strlen(path);
    while (len > 1 && path[len - 1] == '/') len--;
    if (len + 1 > n) return -1;
    memcpy(out, path, len);
    out[len] = '\0';
    return 0;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    Instance *self = qc_calloc(1, sizeof *self);
    const char *name = instanceName ? instanceName : "";
    if (!self) { /* no instance to log through: the host's logger directly */
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: out of memory for the instance");
        return NULL;
    }
    Inst *in = &self->in;
    in->standard = QCP_RULES_FMI3;
    in->state_names = QCP_STATE_NAMES_FMI3;
    in->inputs_when_instantiated = 1; /* FMI 3.0 (and FMPy) set inputs' start values there */
    in->sink = sink;
    self->log = logMessage;
    in->has_logger = logMessage != NULL;
    in->env = instanceEnvironment;
    in->logging_on = loggingOn;
    in->state = QCP_INSTANTIATED;
    in->stop_time = INFINITY;
    char err[2048], resources[4096];
    if (!(in->name = qc_strdup(name))) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: out of memory (%zu bytes for the "
                  "instance name)", strlen(name) + 1);
        goto fail;
    }
    if (utf8_problem(name, err, sizeof err)) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: instanceName is not UTF-8 (%s)",
                  err);
        goto fail;
    }
    if (!*name) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: instanceName is empty");
        goto fail;
    }
    if (!instantiationToken || strcmp(instantiationToken, FMU_GUID) != 0) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: instantiationToken %.200s does "
                  "not match this binary's %s (a modelDescription.xml of another build?)",
                  instantiationToken ? instantiationToken : "NULL", FMU_GUID);
        goto fail;
    }
    if (eventModeUsed) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: eventModeUsed is true, but this "
                  "FMU has no Event Mode (hasEventMode is false)");
        goto fail;
    }
    if (nRequiredIntermediateVariables > 0) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: %zu required intermediate "
                  "variables, but this FMU provides no intermediate update",
                  nRequiredIntermediateVariables);
        goto fail;
    }
    if (resources_path(resourcePath, resources, sizeof resources) != 0) {
        if (resourcePath && *resourcePath)
            inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: resourcePath %.1000s is too "
                      "long", resourcePath);
        else
            inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: no resourcePath, and no "
                      "resources folder beside the binary");
        goto fail;
    }
    if (inst_create(in, resources, MODEL_IDENTIFIER, visible, err, sizeof err) != 0) {
        inst_logf(in, fmi3Error, "fmi3InstantiateCoSimulation: %s", err);
        goto fail;
    }
    return self;
fail:
    inst_free(in);
    return NULL;
}

#define INSTANCE(fn)                     \
    Inst *in = (Inst *)instance;         \
    if (!in) return fmi3Error;           \
    static const char *const fn_ = (fn); \
    (void)fn_;

void fmi3FreeInstance(fmi3Instance instance) {
    if (instance) inst_free((Inst *)instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE("fmi3SetDebugLogging");
    return (fmi3Status)inst_set_logging(in, fn_, loggingOn, nCategories, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE("fmi3EnterInitializationMode");
    if (!inst_allowed(in, fn_, QCP_ENTER_INITIALIZATION)) return fmi3Error;
    if (!isfinite(startTime)) return inst_illegal(in, fn_, "startTime %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return inst_illegal(in, fn_, "stopTime %g before startTime %g", stopTime, startTime);
    double args[5] = {startTime, stopTime, stopTimeDefined ? 1 : 0, tolerance,
                      toleranceDefined ? 1 : 0};
    int s = in->api->call(in->handle, QCI_OP_SETUP_EXPERIMENT, 5, args, fn_, bridge_log, in);
    if (s > fmi3Warning) return (fmi3Status)inst_status(in, s == fmi3Discard ? fmi3Error : s);
    in->last_time = startTime;
    in->stop_time = stopTimeDefined ? stopTime : INFINITY;
    in->set_up = 1;
    return (fmi3Status)inst_simple_call(in, fn_, QCP_ENTER_INITIALIZATION,
                                        QCI_OP_ENTER_INITIALIZATION_MODE, QCP_INIT);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE("fmi3ExitInitializationMode");
    return (fmi3Status)inst_simple_call(in, fn_, QCP_EXIT_INITIALIZATION,
                                        QCI_OP_EXIT_INITIALIZATION_MODE, QCP_STEP);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE("fmi3Terminate");
    return (fmi3Status)inst_simple_call(in, fn_, QCP_TERMINATE, QCI_OP_TERMINATE,
                                        QCP_TERMINATED);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE("fmi3Reset");
    return (fmi3Status)inst_reset(in, fn_);
}

/* ---------------------------------------------------------------- get and set */

static size_t elem_size(CType ct) {
    switch (ct) {
    case CT_F64:
    case CT_I64: return 8;
    case CT_BOOL_BYTE: return 1;
    case CT_STRING: return sizeof(char *);
    default: return 4;
    }
}

/* the scalars of value references vr (in order) into *idx (the instance's buffer, grown when
 * a call needs more); UINT32_MAX where the independent variable time is; *ntime: how often;
 * returns the number of scalars, or -1 after an illegal call or a lack of memory */
static long scalars(Inst *in, const char *fn, const fmi3ValueReference vr[], size_t nvr,
                    size_t nValues, uint32_t **idx, size_t *ntime) {
    const QcbTables *t = &in->t;
    size_t total = 0;
    *ntime = 0;
    if (nvr && !vr) return inst_illegal(in, fn, "nValueReferences=%zu but valueReferences is "
                                        "NULL", nvr), -1;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == t->ngroup) {
            total++;
            (*ntime)++;
        } else if (vr[i] < t->ngroup) {
            total += t->group[vr[i]].count;
        } else {
            inst_illegal(in, fn, "value reference %u is none of this FMU's (0..%zu)",
                         (unsigned)vr[i], t->ngroup);
            return -1;
        }
    }
    if (total != nValues) { /* before any buffer: a wrong nValues costs nothing */
        inst_illegal(in, fn, "nValues=%zu, but the %zu value references have %zu values",
                     nValues, nvr, total);
        return -1;
    }
    if (total > (size_t)LONG_MAX / sizeof(uint32_t)) {
        inst_illegal(in, fn, "%zu values are more than this FMU can take", total);
        return -1;
    }
    if (!(*idx = inst_buffer(in, fn, (void **)&in->index, &in->index_size,
                             (total ? total : 1) * sizeof(uint32_t))))
        return -1;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == t->ngroup) {
            (*idx)[k++] = UINT32_MAX;
            continue;
        }
        QciGroup g = t->group[vr[i]];
        for (uint32_t j = 0; j < g.count; j++) (*idx)[k++] = g.first + j;
    }
    return (long)total;
}

static fmi3Status access3(Inst *in, const char *fn, int type, CType ct,
                          const fmi3ValueReference vr[], size_t nvr, void *values,
                          size_t nValues, int setting) {
    if (!inst_allowed(in, fn, setting ? QCP_SET : QCP_GET)) return fmi3Error;
    if (nValues && !values)
        return inst_illegal(in, fn, "nValues=%zu but values is NULL", nValues);
    uint32_t *idx = NULL;
    size_t ntime;
    long total = scalars(in, fn, vr, nvr, nValues, &idx, &ntime);
    if (total < 0) return fmi3Error;
    if (ntime && (setting || type != QCI_TYPE_REAL))
        return inst_illegal(in, fn, "the independent variable time (vr %zu) is a Float64 that "
                            "can only be read", in->t.ngroup);
    if (!ntime)
        return setting ? inst_set(in, fn, type, ct, idx, (size_t)total, values)
                       : inst_get(in, fn, type, ct, idx, (size_t)total, values);
    /* Float64 reads with time among them: in runs between the time entries */
    fmi3Status r = fmi3OK;
    size_t a = 0, es = elem_size(ct);
    for (size_t k = 0; k <= (size_t)total && r == fmi3OK; k++) {
        if (k < (size_t)total && idx[k] != UINT32_MAX) continue;
        if (k > a) r = inst_get(in, fn, type, ct, idx + a, k - a, (char *)values + a * es);
        if (k < (size_t)total) ((double *)values)[k] = in->last_time;
        a = k + 1;
    }
    return r;
}

#define ACCESSORS(Name, T, CT, ctype)                                                        \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, ctype values[], size_t nValues) {                  \
        INSTANCE("fmi3Get" #Name);                                                          \
        return access3(in, fn_, T, CT, vr, nvr, (void *)values, nValues, 0);                \
    }                                                                                       \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, const ctype values[], size_t nValues) {            \
        INSTANCE("fmi3Set" #Name);                                                          \
        return access3(in, fn_, T, CT, vr, nvr, (void *)values, nValues, 1);                \
    }

ACCESSORS(Float64, QCI_TYPE_REAL, CT_F64, fmi3Float64)
ACCESSORS(Int64, QCI_TYPE_INTEGER, CT_I64, fmi3Int64)
ACCESSORS(Boolean, QCI_TYPE_BOOLEAN, CT_BOOL_BYTE, fmi3Boolean)
ACCESSORS(String, QCI_TYPE_STRING, CT_STRING, fmi3String)

/* types the unit has no variables of: allowed where a get (a set) of any type is, and then
 * legal only with no value reference */
static fmi3Status no_such_type(Inst *in, const char *fn, int setting, const char *type,
                               size_t nvr, const fmi3ValueReference vr[]) {
    if (!inst_allowed(in, fn, setting ? QCP_SET : QCP_GET)) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    return inst_illegal(in, fn, "this FMU has no %s variables (value reference %u)", type,
                        vr ? (unsigned)vr[0] : 0u);
}

#define NO_ACCESSORS(Name, ctype)                                                            \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, ctype values[], size_t nValues) {                  \
        (void)values, (void)nValues;                                                        \
        INSTANCE("fmi3Get" #Name);                                                          \
        return no_such_type(in, fn_, 0, #Name, nvr, vr);                                    \
    }                                                                                       \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, const ctype values[], size_t nValues) {            \
        (void)values, (void)nValues;                                                        \
        INSTANCE("fmi3Set" #Name);                                                          \
        return no_such_type(in, fn_, 1, #Name, nvr, vr);                                    \
    }

NO_ACCESSORS(Float32, fmi3Float32)
NO_ACCESSORS(Int8, fmi3Int8)
NO_ACCESSORS(UInt8, fmi3UInt8)
NO_ACCESSORS(Int16, fmi3Int16)
NO_ACCESSORS(UInt16, fmi3UInt16)
NO_ACCESSORS(Int32, fmi3Int32)
NO_ACCESSORS(UInt32, fmi3UInt32)
NO_ACCESSORS(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    INSTANCE("fmi3GetBinary");
    return no_such_type(in, fn_, 0, "Binary", nvr, vr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    INSTANCE("fmi3SetBinary");
    return no_such_type(in, fn_, 1, "Binary", nvr, vr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    INSTANCE("fmi3GetClock");
    return no_such_type(in, fn_, 0, "Clock", nvr, vr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    INSTANCE("fmi3SetClock");
    return no_such_type(in, fn_, 1, "Clock", nvr, vr);
}

/* ---------------------------------------------------------------- stepping */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    INSTANCE("fmi3DoStep");
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return inst_illegal(in, fn_, "an output argument (eventHandlingNeeded, "
                            "terminateSimulation, earlyReturn, lastSuccessfulTime) is NULL");
    fmi3Status s = (fmi3Status)inst_do_step(in, fn_, currentCommunicationPoint,
                                            communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = s == fmi3Discard && in->terminated;
    *lastSuccessfulTime = in->last_time;
    return s;
}

/* ---------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE("fmi3GetFMUState");
    return (fmi3Status)inst_state_get(in, fn_, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE("fmi3SetFMUState");
    return (fmi3Status)inst_state_set(in, fn_, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE("fmi3FreeFMUState");
    return (fmi3Status)inst_state_free(in, fn_, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    INSTANCE("fmi3SerializedFMUStateSize");
    return (fmi3Status)inst_serialized_size(in, fn_, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    INSTANCE("fmi3SerializeFMUState");
    return (fmi3Status)inst_serialize_into(in, fn_, "fmi3SerializedFMUStateSize", FMUState,
                                           serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    INSTANCE("fmi3DeserializeFMUState");
    return (fmi3Status)inst_deserialize(in, fn_, serializedState, size, FMUState);
}

/* ---------------------------------------------------------------- not supported */

#define REFUSE(why) return inst_illegal(in, fn_, "%s", why)
static const char NO_ME[] = "this FMU is co-simulation only (no Model Exchange)";
static const char NO_EVENTS[] = "this FMU has no Event Mode, clocks or events (hasEventMode "
                                "is false)";

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER " is co-simulation only");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible,
        (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER
                   " supports co-simulation only");
    return NULL;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterEventMode");
    REFUSE(NO_EVENTS);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterStepMode");
    REFUSE(NO_EVENTS);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterConfigurationMode");
    REFUSE("this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE("fmi3ExitConfigurationMode");
    REFUSE("this FMU has no structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    INSTANCE("fmi3GetNumberOfVariableDependencies");
    REFUSE("providesPerElementDependencies is false (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents,
        (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    INSTANCE("fmi3GetVariableDependencies");
    REFUSE("providesPerElementDependencies is false (see ModelStructure)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    INSTANCE("fmi3GetDirectionalDerivative");
    REFUSE("providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    INSTANCE("fmi3GetAdjointDerivative");
    REFUSE("providesAdjointDerivatives is false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    INSTANCE("fmi3GetOutputDerivatives");
    REFUSE("maxOutputDerivativeOrder is 0");
}

#define CLOCK_FN(Name, ...)                                          \
    fmi3Status fmi3##Name(fmi3Instance instance, __VA_ARGS__) {      \
        INSTANCE("fmi3" #Name);                                      \
        REFUSE(NO_EVENTS);                                           \
    }

CLOCK_FN(GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
         fmi3IntervalQualifier qualifiers[])
CLOCK_FN(GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
         fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
CLOCK_FN(GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
CLOCK_FN(GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
         fmi3UInt64 resolutions[])
CLOCK_FN(SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr,
         const fmi3Float64 intervals[])
CLOCK_FN(SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr,
         const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
CLOCK_FN(SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
CLOCK_FN(SetShiftFraction, const fmi3ValueReference vr[], size_t nvr,
         const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
CLOCK_FN(ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    INSTANCE("fmi3EvaluateDiscreteStates");
    REFUSE(NO_EVENTS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation,
        (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged,
        (void)nextEventTimeDefined, (void)nextEventTime;
    INSTANCE("fmi3UpdateDiscreteStates");
    REFUSE(NO_EVENTS);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterContinuousTimeMode");
    REFUSE(NO_ME);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    INSTANCE("fmi3CompletedIntegratorStep");
    REFUSE(NO_ME);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    INSTANCE("fmi3SetTime");
    REFUSE(NO_ME);
}

#define ME_ARRAY_FN(Name, ctype)                                     \
    fmi3Status fmi3##Name(fmi3Instance instance, ctype x[], size_t n) { \
        (void)x, (void)n;                                            \
        INSTANCE("fmi3" #Name);                                      \
        REFUSE(NO_ME);                                               \
    }

ME_ARRAY_FN(SetContinuousStates, const fmi3Float64)
ME_ARRAY_FN(GetContinuousStateDerivatives, fmi3Float64)
ME_ARRAY_FN(GetEventIndicators, fmi3Float64)
ME_ARRAY_FN(GetContinuousStates, fmi3Float64)
ME_ARRAY_FN(GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    INSTANCE("fmi3GetNumberOfEventIndicators");
    REFUSE(NO_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    INSTANCE("fmi3GetNumberOfContinuousStates");
    REFUSE(NO_ME);
}
