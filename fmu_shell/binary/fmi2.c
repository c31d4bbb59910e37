/* Our FMU binary: the FMI 2.0 co-simulation API of a unit written in Python.
 *
 * This library (with instance.c and python_start.c) has no Python symbols: a plain
 * dlopen(path, RTLD_NOW | RTLD_LOCAL) loads it in any process. It keeps each instance's FMI 2.0
 * state machine (section 4.2.4 of the standard: an illegal call returns fmi2Error, puts the
 * instance in its error state and is logged), checks every value reference, type and the
 * get/set rules by causality, variability and initial, and copies values between the host's
 * arrays and the unit's numpy arrays directly (no Python object per value, no GIL). For
 * everything the unit itself does it calls its Python side through the bridge library
 * (bridge.h), loaded at the first fmi2Instantiate (python_start.h: the host's Python, or the
 * one the FMU was built with). FMI 2.0 value references are the unit's scalar indices.
 *
 * Compiled per FMU with -DMODEL_IDENTIFIER="..." -DFMU_GUID="..." (cosim/export/binary.py).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"
#include "python_start.h"
#include "qc_alloc.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif
#ifndef FMU_GUID
#error "compile with -DFMU_GUID=\"{...}\""
#endif

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    Inst in; /* first: an Instance* is an Inst* */
    fmi2CallbackLogger logger;
} Instance;

/* the logger's message is a printf format: every '%' goes as "%%" (into a buffer on the
 * stack: logging allocates nothing; a message too long for it is cut, and says so) */
static void sink(Inst *base, int status, const char *category, const char *msg) {
    Instance *in = (Instance *)base;
    static const char CUT[] = " ... (cut)";
    char buf[8192];
    size_t o = 0, room = sizeof buf - sizeof CUT - 1;
    const char *p = msg;
    for (; *p && o + 2 <= room; p++) {
        buf[o++] = *p;
        if (*p == '%') buf[o++] = '%';
    }
    if (*p) {
        memcpy(buf + o, CUT, sizeof CUT);
        o += sizeof CUT - 1;
    }
    buf[o] = '\0';
    in->logger(base->env, base->name, (fmi2Status)status, category, buf);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *self = qc_calloc(1, sizeof *self);
    const char *name = instanceName ? instanceName : "";
    if (!self) { /* no instance to log through: the host's logger directly */
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error,
                              "logStatusError", "fmi2Instantiate: out of memory (%zu bytes "
                              "for the instance)", sizeof(Instance));
        return NULL;
    }
    Inst *in = &self->in;
    in->standard = QCP_RULES_FMI2;
    in->state_names = QCP_STATE_NAMES_FMI2;
    in->sink = sink;
    if (functions) {
        self->logger = functions->logger;
        in->has_logger = functions->logger != NULL;
        in->env = functions->componentEnvironment;
    }
    in->logging_on = loggingOn != fmi2False;
    in->state = QCP_INSTANTIATED;
    in->stop_time = INFINITY;
    char err[2048], resources[4096];
    if (!functions || !functions->logger) goto fail; /* nobody to tell: FMI 2.0 requires one */
    if (!(in->name = qc_strdup(name))) {
        in->name = (char *)"";
        inst_logf(in, fmi2Error, "fmi2Instantiate: out of memory (%zu bytes for the instance "
                  "name)", strlen(name) + 1);
        in->name = NULL;
        goto fail;
    }
    if (utf8_problem(name, err, sizeof err)) {
        inst_logf(in, fmi2Error, "fmi2Instantiate: instanceName is not UTF-8 (%s)", err);
        goto fail;
    }
    if (!instanceName || !*instanceName) {
        inst_logf(in, fmi2Error, "fmi2Instantiate: instanceName is empty");
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        inst_logf(in, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU; Model Exchange "
                  "is not supported", MODEL_IDENTIFIER);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        inst_logf(in, fmi2Error, "fmi2Instantiate: GUID %s does not match this binary's %s (a "
                  "modelDescription.xml of another build?)", fmuGUID ? fmuGUID : "NULL",
                  FMU_GUID);
        goto fail;
    }
    if (resources_dir(fmuResourceLocation, resources, sizeof resources) != 0) {
        if (fmuResourceLocation && *fmuResourceLocation)
            inst_logf(in, fmi2Error, "fmi2Instantiate: fmuResourceLocation %.1000s is no local "
                      "file URI of a folder (or too long)", fmuResourceLocation);
        else
            inst_logf(in, fmi2Error, "fmi2Instantiate: no fmuResourceLocation, and no "
                      "resources folder beside the binary");
        goto fail;
    }
    if (inst_create(in, resources, MODEL_IDENTIFIER, visible != fmi2False, err, sizeof err) != 0) {
        inst_logf(in, fmi2Error, "fmi2Instantiate: %s", err);
        goto fail;
    }
    return self;
fail:
    inst_free(in);
    return NULL;
}

#define INSTANCE(fn)                     \
    Inst *in = (Inst *)c;                \
    if (!in) return fmi2Error;           \
    static const char *const fn_ = (fn); \
    (void)fn_;

EXPORT void fmi2FreeInstance(fmi2Component c) {
    if (c) inst_free((Inst *)c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                      size_t nCategories, const fmi2String categories[]) {
    INSTANCE("fmi2SetDebugLogging");
    return (fmi2Status)inst_set_logging(in, fn_, loggingOn != fmi2False, nCategories,
                                        categories);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE("fmi2SetupExperiment");
    if (!inst_allowed(in, fn_, QCP_SETUP_EXPERIMENT)) return fmi2Error;
    if (!isfinite(startTime)) return inst_illegal(in, fn_, "startTime %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return inst_illegal(in, fn_, "stopTime %g before startTime %g", stopTime, startTime);
    double args[5] = {startTime, stopTime, stopTimeDefined ? 1 : 0, tolerance,
                      toleranceDefined ? 1 : 0};
    in->last_time = startTime;
    in->stop_time = stopTimeDefined ? stopTime : INFINITY;
    in->set_up = 1;
    return (fmi2Status)inst_op(in, fn_, QCI_OP_SETUP_EXPERIMENT, 5, args);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE("fmi2EnterInitializationMode");
    if (in->state == QCP_INSTANTIATED && !in->set_up)
        return inst_illegal(in, fn_, "fmi2SetupExperiment must be called before (FMI 2.0 "
                            "section 4.2.4)");
    return (fmi2Status)inst_simple_call(in, fn_, QCP_ENTER_INITIALIZATION,
                                        QCI_OP_ENTER_INITIALIZATION_MODE, QCP_INIT);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INSTANCE("fmi2ExitInitializationMode");
    return (fmi2Status)inst_simple_call(in, fn_, QCP_EXIT_INITIALIZATION,
                                        QCI_OP_EXIT_INITIALIZATION_MODE, QCP_STEP);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE("fmi2Terminate");
    return (fmi2Status)inst_simple_call(in, fn_, QCP_TERMINATE, QCI_OP_TERMINATE,
                                        QCP_TERMINATED);
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE("fmi2Reset");
    return (fmi2Status)inst_reset(in, fn_);
}

/* ---------------------------------------------------------------- get and set */

#define ACCESSORS(Name, T, CT, ctype)                                                        \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[],          \
                                    size_t nvr, ctype value[]) {                             \
        INSTANCE("fmi2Get" #Name);                                                           \
        return (fmi2Status)inst_get(in, fn_, T, CT, vr, nvr, (void *)value);                 \
    }                                                                                        \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[],          \
                                    size_t nvr, const ctype value[]) {                       \
        INSTANCE("fmi2Set" #Name);                                                           \
        return (fmi2Status)inst_set(in, fn_, T, CT, vr, nvr, (const void *)value);           \
    }

ACCESSORS(Real, QCI_TYPE_REAL, CT_F64, fmi2Real)
ACCESSORS(Integer, QCI_TYPE_INTEGER, CT_I32, fmi2Integer)
ACCESSORS(Boolean, QCI_TYPE_BOOLEAN, CT_BOOL_INT, fmi2Boolean)
ACCESSORS(String, QCI_TYPE_STRING, CT_STRING, fmi2String)

/* ---------------------------------------------------------------- stepping */

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    INSTANCE("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)inst_do_step(in, fn_, currentCommunicationPoint, communicationStepSize);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE("fmi2CancelStep");
    /* allowed only in stepInProgress, which fmi2DoStep (never fmi2Pending) never enters */
    return inst_illegal(in, fn_, "no step is in progress (fmi2DoStep never returns "
                        "fmi2Pending)");
}

/* fmi2OK if the status kind s may be asked, fmi2Discard (logged) if it is not provided; a
 * NULL value is an illegal call whatever the kind */
static fmi2Status status_query(Inst *in, const char *fn, fmi2StatusKind s, int supported,
                               const void *value) {
    if (!inst_allowed(in, fn, QCP_GET_STATUS)) return fmi2Error;
    if (!value) return inst_illegal(in, fn, "value is NULL");
    if (!supported) {
        inst_logf(in, fmi2Discard, "%s: status kind %d is not provided (only "
                  "fmi2LastSuccessfulTime and fmi2Terminated are)", fn, (int)s);
        return fmi2Discard;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE("fmi2GetStatus");
    return status_query(in, fn_, s, 0, value);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE("fmi2GetRealStatus");
    fmi2Status r = status_query(in, fn_, s, s == fmi2LastSuccessfulTime, value);
    if (r == fmi2OK) *value = in->last_time;
    return r;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Integer *value) {
    INSTANCE("fmi2GetIntegerStatus");
    return status_query(in, fn_, s, 0, value);
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Boolean *value) {
    INSTANCE("fmi2GetBooleanStatus");
    fmi2Status r = status_query(in, fn_, s, s == fmi2Terminated, value);
    if (r == fmi2OK) *value = in->terminated ? fmi2True : fmi2False;
    return r;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                      fmi2String *value) {
    INSTANCE("fmi2GetStringStatus");
    return status_query(in, fn_, s, 0, value);
}

/* capabilities this FMU declares false (modelDescription.xml): calling them is illegal */
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t nvr, const fmi2Integer order[],
                                              const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE("fmi2SetRealInputDerivatives");
    return inst_illegal(in, fn_, "canInterpolateInputs is false");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t nvr, const fmi2Integer order[],
                                               fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE("fmi2GetRealOutputDerivatives");
    return inst_illegal(in, fn_, "maxOutputDerivativeOrder is 0");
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
    return inst_illegal(in, fn_, "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------- FMU state */

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE("fmi2GetFMUstate");
    return (fmi2Status)inst_state_get(in, fn_, FMUstate);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    INSTANCE("fmi2SetFMUstate");
    return (fmi2Status)inst_state_set(in, fn_, FMUstate);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE("fmi2FreeFMUstate");
    return (fmi2Status)inst_state_free(in, fn_, FMUstate);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                             size_t *size) {
    INSTANCE("fmi2SerializedFMUstateSize");
    return (fmi2Status)inst_serialized_size(in, fn_, FMUstate, size);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                        fmi2Byte serializedState[], size_t size) {
    INSTANCE("fmi2SerializeFMUstate");
    return (fmi2Status)inst_serialize_into(in, fn_, "fmi2SerializedFMUstateSize", FMUstate,
                                           (unsigned char *)serializedState, size);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                          size_t size, fmi2FMUstate *FMUstate) {
    INSTANCE("fmi2DeSerializeFMUstate");
    return (fmi2Status)inst_deserialize(in, fn_, (const unsigned char *)serializedState, size,
                                        FMUstate);
}
