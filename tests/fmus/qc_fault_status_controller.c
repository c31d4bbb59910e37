/* QcFaultStatusController: a plain-C FMI 2.0 co-simulation FMU that meets the controller
 * contract and returns a chosen status from fmi2DoStep once t >= fail_time.
 *
 * Value references: 0..17 q[1..18], 18..35 dq[1..18] (Real inputs), 36..47 T[1..12] (Real
 * outputs, always 0), 48..51 contact[1..4] (Boolean inputs), 52 status (Integer parameter:
 * 2 Discard, 3 Error, 4 Fatal), 53 fail_time (Real parameter, s). pythonfmu FMUs cannot
 * return Error, so this is how a controller from another tool would. Built by
 * tests/test_faults_controller.py with the model description written there.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { NQ = 18, NT = 12, NC = 4, VR_T = 36, VR_C = 48, VR_STATUS = 52, VR_FAIL = 53 };

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Real in[2 * NQ], t_out[NT], fail_time;
    fmi2Boolean contact[NC];
    fmi2Integer status;
} Instance;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean log) {
    Instance *x = (Instance *)calloc(1, sizeof(Instance));
    x->cb = *cb;
    x->name = strdup(name);
    x->fail_time = 0.05;
    x->status = fmi2Error;
    return x;
}
void fmi2FreeInstance(fmi2Component c) { free(((Instance *)c)->name); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *x = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_T) v[i] = x->in[vr[i]];
        else if (vr[i] < VR_C) v[i] = x->t_out[vr[i] - VR_T];
        else if (vr[i] == VR_FAIL) v[i] = x->fail_time;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *x = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_T) x->in[vr[i]] = v[i];
        else if (vr[i] == VR_FAIL) x->fail_time = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != VR_STATUS) return fmi2Error; v[i] = ((Instance *)c)->status; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] != VR_STATUS) return fmi2Error; ((Instance *)c)->status = v[i]; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] < VR_C || vr[i] >= VR_C + NC) return fmi2Error; v[i] = ((Instance *)c)->contact[vr[i] - VR_C]; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] < VR_C || vr[i] >= VR_C + NC) return fmi2Error; ((Instance *)c)->contact[vr[i] - VR_C] = v[i]; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return fmi2Discard; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *x = (Instance *)c;
    char msg[160];
    if (t >= x->fail_time - 1e-12 && x->status >= fmi2Discard) {
        snprintf(msg, sizeof msg, "controller gives status %d at t = %.6f s (q[3] = %.4f m)",
                 (int)x->status, t, x->in[2]);
        if (x->cb.logger) x->cb.logger(x->cb.componentEnvironment, x->name, (fmi2Status)x->status, "logStatusError", msg);
        return (fmi2Status)x->status;
    }
    return fmi2OK;
}
