/* The FMI 2.0 co-simulation API of a control law written in C: the standard's functions on
 * the core of unit.c.
 *
 * Plain C99 with libc and libm only: the FMU needs no Python and nothing else installed. The
 * value references are the scalars of layout.h; the state machine, the get/set rules and the
 * FMU state are unit.c's (permissions.h: one table for both standards). Model Exchange, input
 * and output derivatives, directional derivatives and asynchronous steps are not provided:
 * calling them is an illegal call.
 *
 * Compiled per FMU with the generated qc_unit_config.c (cosim/export/c_unit.py), which names
 * the model, its GUID, its law and the start values.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "layout.h"
#include "permissions.h"
#include "unit.h"
#include "unit_config.h"

#if defined(_WIN32) || defined(__CYGWIN__)
#define QC_EXPORT __declspec(dllexport)
#elif defined(__GNUC__)
#define QC_EXPORT __attribute__((visibility("default")))
#else
#define QC_EXPORT
#endif

/* the logger's message is a printf format: every '%' goes as "%%" */
static void sink(const QcUnit *u, void (*logger)(void), void *env, int status,
                 const char *category, const char *message) {
    char buf[2 * 1536 + 1];
    size_t o = 0;
    for (size_t i = 0; message[i] && o + 2 < sizeof buf; i++) {
        buf[o++] = message[i];
        if (message[i] == '%') buf[o++] = '%';
    }
    buf[o] = '\0';
    ((fmi2CallbackLogger)logger)((fmi2ComponentEnvironment)env, qcu_instance_name(u),
                                 (fmi2Status)status, category, buf);
}

QC_EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
QC_EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

QC_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                        fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                        const fmi2CallbackFunctions *functions,
                                        fmi2Boolean visible, fmi2Boolean loggingOn) {
    static const char fn[] = "fmi2Instantiate";
    (void)fmuResourceLocation, (void)visible; /* no resources; nothing to show */
    if (!functions || !functions->logger) return NULL; /* FMI 2.0 requires a logger */
    QcUnit *u = qcu_new(instanceName, 0, sink, (void (*)(void))functions->logger,
                        functions->componentEnvironment, loggingOn != fmi2False);
    if (!u) return NULL; /* logged */
    if (!instanceName || !instanceName[0]) {
        qcu_logf(u, fmi2Error, "%s: instanceName is empty", fn);
    } else if (fmuType != fmi2CoSimulation) {
        qcu_logf(u, fmi2Error, "%s: %s is a co-simulation FMU; Model Exchange is not "
                 "supported", fn, qcu_model_identifier);
    } else if (!fmuGUID || strcmp(fmuGUID, qcu_guid) != 0) {
        qcu_logf(u, fmi2Error, "%s: GUID %s does not match this binary's %s (a "
                 "modelDescription.xml of another build?)", fn, fmuGUID ? fmuGUID : "NULL",
                 qcu_guid);
    } else {
        return u;
    }
    qcu_free(u);
    return NULL;
}

#define UNIT(name)                      \
    static const char fn[] = name;      \
    QcUnit *u = (QcUnit *)c;            \
    if (!u) return fmi2Error;

QC_EXPORT void fmi2FreeInstance(fmi2Component c) { qcu_free((QcUnit *)c); }

QC_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                         size_t nCategories, const fmi2String categories[]) {
    UNIT("fmi2SetDebugLogging")
    return (fmi2Status)qcu_set_logging(u, fn, loggingOn != fmi2False, nCategories, categories);
}

QC_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                         fmi2Real tolerance, fmi2Real startTime,
                                         fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    UNIT("fmi2SetupExperiment")
    (void)toleranceDefined, (void)tolerance; /* a sampled law has no tolerance */
    return (fmi2Status)qcu_setup(u, fn, startTime, stopTimeDefined != fmi2False, stopTime);
}

QC_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    UNIT("fmi2EnterInitializationMode")
    return (fmi2Status)qcu_enter_init(u, fn);
}

QC_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    UNIT("fmi2ExitInitializationMode")
    return (fmi2Status)qcu_exit_init(u, fn);
}

QC_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    UNIT("fmi2Terminate")
    return (fmi2Status)qcu_terminate(u, fn);
}

QC_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    UNIT("fmi2Reset")
    return (fmi2Status)qcu_reset(u, fn);
}

/* ---------------------------------------------------------------- get and set */

#define ACCESSORS(Name, TYPE, CT, ctype)                                                   \
    QC_EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[],     \
                                       size_t nvr, ctype value[]) {                        \
        UNIT("fmi2Get" #Name)                                                              \
        return (fmi2Status)qcu_get(u, fn, TYPE, CT, vr, nvr, (void *)value, nvr);          \
    }                                                                                      \
    QC_EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[],     \
                                       size_t nvr, const ctype value[]) {                  \
        UNIT("fmi2Set" #Name)                                                              \
        return (fmi2Status)qcu_set(u, fn, TYPE, CT, vr, nvr, (const void *)value, nvr);    \
    }

ACCESSORS(Real, QCL_REAL, QCU_CT_F64, fmi2Real)
ACCESSORS(Integer, QCL_INTEGER, QCU_CT_INT, fmi2Integer)
ACCESSORS(Boolean, QCL_BOOLEAN, QCU_CT_BOOL_INT, fmi2Boolean)
ACCESSORS(String, QCL_STRING, QCU_CT_STRING, fmi2String)

/* ---------------------------------------------------------------- stepping */

QC_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                fmi2Real communicationStepSize,
                                fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    UNIT("fmi2DoStep")
    (void)noSetFMUStatePriorToCurrentPoint; /* FMU states are kept by the importer */
    return (fmi2Status)qcu_do_step(u, fn, currentCommunicationPoint, communicationStepSize);
}

QC_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    UNIT("fmi2CancelStep")
    /* allowed only in stepInProgress, which no step enters (none returns fmi2Pending) */
    return (fmi2Status)qcu_illegal(u, fn, "no step is in progress (fmi2DoStep never returns "
                                   "fmi2Pending)");
}

/* fmi2OK if the status kind s may be asked, fmi2Discard (logged) if it is not provided */
static fmi2Status status_query(QcUnit *u, const char *fn, fmi2StatusKind s, int provided,
                               const void *value) {
    if (!qcu_allowed(u, fn, QCP_GET_STATUS)) return fmi2Error;
    if (!value) return (fmi2Status)qcu_illegal(u, fn, "value is NULL");
    if (!provided) {
        qcu_logf(u, fmi2Discard, "%s: status kind %d is not provided (only "
                 "fmi2LastSuccessfulTime and fmi2Terminated are)", fn, (int)s);
        return fmi2Discard;
    }
    return fmi2OK;
}

QC_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    UNIT("fmi2GetStatus")
    return status_query(u, fn, s, 0, value);
}

QC_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Real *value) {
    UNIT("fmi2GetRealStatus")
    fmi2Status r = status_query(u, fn, s, s == fmi2LastSuccessfulTime, value);
    if (r == fmi2OK) *value = qcu_last_time(u);
    return r;
}

QC_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                          fmi2Integer *value) {
    UNIT("fmi2GetIntegerStatus")
    return status_query(u, fn, s, 0, value);
}

QC_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                          fmi2Boolean *value) {
    UNIT("fmi2GetBooleanStatus")
    fmi2Status r = status_query(u, fn, s, s == fmi2Terminated, value);
    if (r == fmi2OK) *value = qcu_terminated(u) ? fmi2True : fmi2False;
    return r;
}

QC_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                         fmi2String *value) {
    UNIT("fmi2GetStringStatus")
    return status_query(u, fn, s, 0, value);
}

/* capabilities this FMU declares false (modelDescription.xml): calling them is illegal */
QC_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                 size_t nvr, const fmi2Integer order[],
                                                 const fmi2Real value[]) {
    UNIT("fmi2SetRealInputDerivatives")
    (void)vr, (void)nvr, (void)order, (void)value;
    return (fmi2Status)qcu_illegal(u, fn, "canInterpolateInputs is false");
}

QC_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                  const fmi2ValueReference vr[], size_t nvr,
                                                  const fmi2Integer order[], fmi2Real value[]) {
    UNIT("fmi2GetRealOutputDerivatives")
    (void)vr, (void)nvr, (void)order, (void)value;
    return (fmi2Status)qcu_illegal(u, fn, "maxOutputDerivativeOrder is 0");
}

QC_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                  const fmi2ValueReference vUnknown_ref[],
                                                  size_t nUnknown,
                                                  const fmi2ValueReference vKnown_ref[],
                                                  size_t nKnown, const fmi2Real dvKnown[],
                                                  fmi2Real dvUnknown[]) {
    UNIT("fmi2GetDirectionalDerivative")
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    return (fmi2Status)qcu_illegal(u, fn, "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- FMU state */

QC_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    UNIT("fmi2GetFMUstate")
    return (fmi2Status)qcu_state_get(u, fn, FMUstate);
}

QC_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    UNIT("fmi2SetFMUstate")
    return (fmi2Status)qcu_state_set(u, fn, FMUstate);
}

QC_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    UNIT("fmi2FreeFMUstate")
    return (fmi2Status)qcu_state_free(u, fn, FMUstate);
}

QC_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                                size_t *size) {
    UNIT("fmi2SerializedFMUstateSize")
    return (fmi2Status)qcu_serialized_size(u, fn, FMUstate, size);
}

QC_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                           fmi2Byte serializedState[], size_t size) {
    UNIT("fmi2SerializeFMUstate")
    return (fmi2Status)qcu_serialize(u, fn, "fmi2SerializedFMUstateSize", FMUstate,
                                     (unsigned char *)serializedState, size);
}

QC_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                             size_t size, fmi2FMUstate *FMUstate) {
    UNIT("fmi2DeSerializeFMUstate")
    return (fmi2Status)qcu_deserialize(u, fn, (const unsigned char *)serializedState, size,
                                       FMUstate);
}
