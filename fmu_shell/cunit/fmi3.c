/* The FMI 3.0 co-simulation API of a control law written in C, on the same core as fmi2.c.
 *
 * Only the interface differs (FMI 3.0 chapters 2 and 4):
 * - value references are the FMI 3.0 variables of layout.h (an array `q` of n_q elements, or
 *   one scalar), then the independent variable `time`; a get or set passes every element of
 *   every array, and nValues must be their number;
 * - Float64 are the law's Reals, Int64 its Integers (32-bit values), Boolean its Booleans,
 *   String its choice parameters; it has no Float32, Int8..Int32, UInt*, Binary or Clock
 *   variables, so a call of those with a value reference is illegal (with none it does
 *   nothing);
 * - fmi3EnterInitializationMode sets up the experiment (FMI 2.0's fmi2SetupExperiment);
 *   fmi3DoStep answers lastSuccessfulTime, never an event, an early return or a termination;
 * - Configuration Mode (no structural parameters), Event Mode, clocks, Model Exchange and
 *   Scheduled Execution are not provided: those calls are illegal and say so.
 */
#include <stdbool.h>
#include <string.h>

#include "fmi3Functions.h"
#include "layout.h"
#include "unit.h"
#include "unit_config.h"

#if defined(_WIN32) || defined(__CYGWIN__)
#define QC_EXPORT __declspec(dllexport)
#elif defined(__GNUC__)
#define QC_EXPORT __attribute__((visibility("default")))
#else
#define QC_EXPORT
#endif

static void sink(const QcUnit *u, void (*logger)(void), void *env, int status,
                 const char *category, const char *message) {
    (void)u;
    ((fmi3LogMessageCallback)logger)((fmi3InstanceEnvironment)env, (fmi3Status)status, category,
                                     message);
}

QC_EXPORT const char *fmi3GetVersion(void) { return fmi3Version; }

QC_EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    static const char fn[] = "fmi3InstantiateCoSimulation";
    (void)resourcePath, (void)visible, (void)requiredIntermediateVariables,
        (void)intermediateUpdate;
    (void)earlyReturnAllowed; /* allowed, never done */
    QcUnit *u = qcu_new(instanceName, 1, sink, (void (*)(void))logMessage, instanceEnvironment,
                        loggingOn);
    if (!u) return NULL; /* logged */
    if (!instanceName || !instanceName[0]) {
        qcu_logf(u, fmi3Error, "%s: instanceName is empty", fn);
    } else if (!instantiationToken || strcmp(instantiationToken, qcu_guid) != 0) {
        qcu_logf(u, fmi3Error, "%s: instantiationToken %s does not match this binary's %s (a "
                 "modelDescription.xml of another build?)",
                 fn, instantiationToken ? instantiationToken : "NULL", qcu_guid);
    } else if (eventModeUsed) {
        qcu_logf(u, fmi3Error, "%s: eventModeUsed is true, but this FMU has no Event Mode "
                 "(hasEventMode is false)", fn);
    } else if (nRequiredIntermediateVariables > 0) {
        qcu_logf(u, fmi3Error, "%s: %lu required intermediate variables, but this FMU "
                 "provides no intermediate update", fn,
                 (unsigned long)nRequiredIntermediateVariables);
    } else {
        return u;
    }
    qcu_free(u);
    return NULL;
}

#define UNIT(name)                      \
    static const char fn[] = name;      \
    QcUnit *u = (QcUnit *)instance;     \
    if (!u) return fmi3Error;

QC_EXPORT void fmi3FreeInstance(fmi3Instance instance) { qcu_free((QcUnit *)instance); }

QC_EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                         size_t nCategories, const fmi3String categories[]) {
    UNIT("fmi3SetDebugLogging")
    return (fmi3Status)qcu_set_logging(u, fn, loggingOn, nCategories, categories);
}

QC_EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                 fmi3Boolean toleranceDefined,
                                                 fmi3Float64 tolerance, fmi3Float64 startTime,
                                                 fmi3Boolean stopTimeDefined,
                                                 fmi3Float64 stopTime) {
    UNIT("fmi3EnterInitializationMode")
    (void)toleranceDefined, (void)tolerance; /* a sampled law has no tolerance */
    int s = qcu_setup(u, fn, startTime, stopTimeDefined, stopTime);
    if (s != fmi3OK) return (fmi3Status)s;
    return (fmi3Status)qcu_enter_init(u, fn);
}

QC_EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    UNIT("fmi3ExitInitializationMode")
    return (fmi3Status)qcu_exit_init(u, fn);
}

QC_EXPORT fmi3Status fmi3Terminate(fmi3Instance instance) {
    UNIT("fmi3Terminate")
    return (fmi3Status)qcu_terminate(u, fn);
}

QC_EXPORT fmi3Status fmi3Reset(fmi3Instance instance) {
    UNIT("fmi3Reset")
    return (fmi3Status)qcu_reset(u, fn);
}

/* ---------------------------------------------------------------- get and set */

#define ACCESSORS(Name, TYPE, CT, ctype)                                                    \
    QC_EXPORT fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], \
                                       size_t nvr, ctype values[], size_t nValues) {         \
        UNIT("fmi3Get" #Name)                                                               \
        return (fmi3Status)qcu_get(u, fn, TYPE, CT, vr, nvr, (void *)values, nValues);      \
    }                                                                                       \
    QC_EXPORT fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], \
                                       size_t nvr, const ctype values[], size_t nValues) {   \
        UNIT("fmi3Set" #Name)                                                               \
        return (fmi3Status)qcu_set(u, fn, TYPE, CT, vr, nvr, (const void *)values, nValues); \
    }

ACCESSORS(Float64, QCL_REAL, QCU_CT_F64, fmi3Float64)
ACCESSORS(Int64, QCL_INTEGER, QCU_CT_I64, fmi3Int64)
ACCESSORS(Boolean, QCL_BOOLEAN, QCU_CT_BOOL_BYTE, fmi3Boolean)
ACCESSORS(String, QCL_STRING, QCU_CT_STRING, fmi3String)

#define NO_ACCESSORS(Name, ctype)                                                           \
    QC_EXPORT fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], \
                                       size_t nvr, ctype values[], size_t nValues) {         \
        UNIT("fmi3Get" #Name)                                                               \
        (void)values, (void)nValues;                                                        \
        return (fmi3Status)qcu_no_such_type(u, fn, 0, #Name, nvr, vr);                      \
    }                                                                                       \
    QC_EXPORT fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], \
                                       size_t nvr, const ctype values[], size_t nValues) {   \
        UNIT("fmi3Set" #Name)                                                               \
        (void)values, (void)nValues;                                                        \
        return (fmi3Status)qcu_no_such_type(u, fn, 1, #Name, nvr, vr);                      \
    }

NO_ACCESSORS(Float32, fmi3Float32)
NO_ACCESSORS(Int8, fmi3Int8)
NO_ACCESSORS(UInt8, fmi3UInt8)
NO_ACCESSORS(Int16, fmi3Int16)
NO_ACCESSORS(UInt16, fmi3UInt16)
NO_ACCESSORS(Int32, fmi3Int32)
NO_ACCESSORS(UInt32, fmi3UInt32)
NO_ACCESSORS(UInt64, fmi3UInt64)

QC_EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, size_t valueSizes[], fmi3Binary values[],
                                   size_t nValues) {
    UNIT("fmi3GetBinary")
    (void)valueSizes, (void)values, (void)nValues;
    return (fmi3Status)qcu_no_such_type(u, fn, 0, "Binary", nvr, vr);
}

QC_EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const size_t valueSizes[],
                                   const fmi3Binary values[], size_t nValues) {
    UNIT("fmi3SetBinary")
    (void)valueSizes, (void)values, (void)nValues;
    return (fmi3Status)qcu_no_such_type(u, fn, 1, "Binary", nvr, vr);
}

QC_EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Clock values[]) {
    UNIT("fmi3GetClock")
    (void)values;
    return (fmi3Status)qcu_no_such_type(u, fn, 0, "Clock", nvr, vr);
}

QC_EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Clock values[]) {
    UNIT("fmi3SetClock")
    (void)values;
    return (fmi3Status)qcu_no_such_type(u, fn, 1, "Clock", nvr, vr);
}

/* ---------------------------------------------------------------- stepping */

QC_EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                fmi3Float64 communicationStepSize,
                                fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                fmi3Boolean *eventHandlingNeeded,
                                fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                                fmi3Float64 *lastSuccessfulTime) {
    UNIT("fmi3DoStep")
    (void)noSetFMUStatePriorToCurrentPoint; /* FMU states are kept by the importer */
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return (fmi3Status)qcu_illegal(u, fn, "an output argument (eventHandlingNeeded, "
                                       "terminateSimulation, earlyReturn, lastSuccessfulTime) "
                                       "is NULL");
    fmi3Status s = (fmi3Status)qcu_do_step(u, fn, currentCommunicationPoint,
                                           communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    *lastSuccessfulTime = qcu_last_time(u);
    return s;
}

/* ---------------------------------------------------------------- FMU state */

QC_EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    UNIT("fmi3GetFMUState")
    return (fmi3Status)qcu_state_get(u, fn, FMUState);
}

QC_EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    UNIT("fmi3SetFMUState")
    return (fmi3Status)qcu_state_set(u, fn, FMUState);
}

QC_EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    UNIT("fmi3FreeFMUState")
    return (fmi3Status)qcu_state_free(u, fn, FMUState);
}

QC_EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                                size_t *size) {
    UNIT("fmi3SerializedFMUStateSize")
    return (fmi3Status)qcu_serialized_size(u, fn, FMUState, size);
}

QC_EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                           fmi3Byte serializedState[], size_t size) {
    UNIT("fmi3SerializeFMUState")
    return (fmi3Status)qcu_serialize(u, fn, "fmi3SerializedFMUStateSize", FMUState,
                                     serializedState, size);
}

QC_EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
                                             const fmi3Byte serializedState[], size_t size,
                                             fmi3FMUState *FMUState) {
    UNIT("fmi3DeserializeFMUState")
    return (fmi3Status)qcu_deserialize(u, fn, serializedState, size, FMUState);
}

/* ---------------------------------------------------------------- not provided */

#define REFUSE(why) return (fmi3Status)qcu_illegal(u, fn, "%s", why)
static const char NO_ME[] = "this FMU is co-simulation only (no Model Exchange)";
static const char NO_EVENTS[] = "this FMU has no Event Mode, clocks or events (hasEventMode "
                                "is false)";

QC_EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible,
        (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU is co-simulation only");
    return NULL;
}

QC_EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible,
        (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU is co-simulation only");
    return NULL;
}

QC_EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    UNIT("fmi3EnterEventMode")
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    UNIT("fmi3EnterStepMode")
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    UNIT("fmi3EnterConfigurationMode")
    REFUSE("this FMU has no structural parameters");
}

QC_EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    UNIT("fmi3ExitConfigurationMode")
    REFUSE("this FMU has no structural parameters");
}

QC_EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                                         fmi3ValueReference valueReference,
                                                         size_t *nDependencies) {
    UNIT("fmi3GetNumberOfVariableDependencies")
    (void)valueReference, (void)nDependencies;
    REFUSE("providesPerElementDependencies is false (see ModelStructure)");
}

QC_EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance,
                                                 fmi3ValueReference dependent,
                                                 size_t elementIndicesOfDependent[],
                                                 fmi3ValueReference independents[],
                                                 size_t elementIndicesOfIndependents[],
                                                 fmi3DependencyKind dependencyKinds[],
                                                 size_t nDependencies) {
    UNIT("fmi3GetVariableDependencies")
    (void)dependent, (void)elementIndicesOfDependent, (void)independents,
        (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    REFUSE("providesPerElementDependencies is false (see ModelStructure)");
}

QC_EXPORT fmi3Status fmi3GetDirectionalDerivative(
    fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
    fmi3Float64 sensitivity[], size_t nSensitivity) {
    UNIT("fmi3GetDirectionalDerivative")
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    REFUSE("providesDirectionalDerivatives is false");
}

QC_EXPORT fmi3Status fmi3GetAdjointDerivative(
    fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
    fmi3Float64 sensitivity[], size_t nSensitivity) {
    UNIT("fmi3GetAdjointDerivative")
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    REFUSE("providesAdjointDerivatives is false");
}

QC_EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                              const fmi3ValueReference vr[], size_t nvr,
                                              const fmi3Int32 orders[], fmi3Float64 values[],
                                              size_t nValues) {
    UNIT("fmi3GetOutputDerivatives")
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    REFUSE("maxOutputDerivativeOrder is 0");
}

/* clocks: none */
QC_EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                            size_t nvr, fmi3Float64 intervals[],
                                            fmi3IntervalQualifier qualifiers[]) {
    UNIT("fmi3GetIntervalDecimal")
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                             const fmi3ValueReference vr[], size_t nvr,
                                             fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                             fmi3IntervalQualifier qualifiers[]) {
    UNIT("fmi3GetIntervalFraction")
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                         size_t nvr, fmi3Float64 shifts[]) {
    UNIT("fmi3GetShiftDecimal")
    (void)vr, (void)nvr, (void)shifts;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                          size_t nvr, fmi3UInt64 counters[],
                                          fmi3UInt64 resolutions[]) {
    UNIT("fmi3GetShiftFraction")
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                            size_t nvr, const fmi3Float64 intervals[]) {
    UNIT("fmi3SetIntervalDecimal")
    (void)vr, (void)nvr, (void)intervals;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                             const fmi3ValueReference vr[], size_t nvr,
                                             const fmi3UInt64 counters[],
                                             const fmi3UInt64 resolutions[]) {
    UNIT("fmi3SetIntervalFraction")
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                         size_t nvr, const fmi3Float64 shifts[]) {
    UNIT("fmi3SetShiftDecimal")
    (void)vr, (void)nvr, (void)shifts;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                          size_t nvr, const fmi3UInt64 counters[],
                                          const fmi3UInt64 resolutions[]) {
    UNIT("fmi3SetShiftFraction")
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance instance,
                                                fmi3ValueReference clockReference,
                                                fmi3Float64 activationTime) {
    UNIT("fmi3ActivateModelPartition")
    (void)clockReference, (void)activationTime;
    REFUSE("this FMU supports co-simulation only (no Scheduled Execution)");
}

QC_EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    UNIT("fmi3EvaluateDiscreteStates")
    REFUSE(NO_EVENTS);
}

QC_EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                              fmi3Boolean *discreteStatesNeedUpdate,
                                              fmi3Boolean *terminateSimulation,
                                              fmi3Boolean *nominalsOfContinuousStatesChanged,
                                              fmi3Boolean *valuesOfContinuousStatesChanged,
                                              fmi3Boolean *nextEventTimeDefined,
                                              fmi3Float64 *nextEventTime) {
    UNIT("fmi3UpdateDiscreteStates")
    (void)discreteStatesNeedUpdate, (void)terminateSimulation,
        (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged,
        (void)nextEventTimeDefined, (void)nextEventTime;
    REFUSE(NO_EVENTS);
}

/* model exchange: none */
QC_EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    UNIT("fmi3EnterContinuousTimeMode")
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                                 fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                 fmi3Boolean *enterEventMode,
                                                 fmi3Boolean *terminateSimulation) {
    UNIT("fmi3CompletedIntegratorStep")
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    UNIT("fmi3SetTime")
    (void)time;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                             const fmi3Float64 continuousStates[],
                                             size_t nContinuousStates) {
    UNIT("fmi3SetContinuousStates")
    (void)continuousStates, (void)nContinuousStates;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance,
                                                       fmi3Float64 derivatives[],
                                                       size_t nContinuousStates) {
    UNIT("fmi3GetContinuousStateDerivatives")
    (void)derivatives, (void)nContinuousStates;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance instance,
                                            fmi3Float64 eventIndicators[],
                                            size_t nEventIndicators) {
    UNIT("fmi3GetEventIndicators")
    (void)eventIndicators, (void)nEventIndicators;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance instance,
                                             fmi3Float64 continuousStates[],
                                             size_t nContinuousStates) {
    UNIT("fmi3GetContinuousStates")
    (void)continuousStates, (void)nContinuousStates;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance,
                                                       fmi3Float64 nominals[],
                                                       size_t nContinuousStates) {
    UNIT("fmi3GetNominalsOfContinuousStates")
    (void)nominals, (void)nContinuousStates;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance,
                                                    size_t *nEventIndicators) {
    UNIT("fmi3GetNumberOfEventIndicators")
    (void)nEventIndicators;
    REFUSE(NO_ME);
}

QC_EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance,
                                                     size_t *nContinuousStates) {
    UNIT("fmi3GetNumberOfContinuousStates")
    (void)nContinuousStates;
    REFUSE(NO_ME);
}
