/* QcStatus: a plain-C FMI 2.0 co-simulation FMU whose fmi2DoStep returns a chosen status.
 *
 * Variables (value references): 0 y (Real output, = time), 1 status (Integer parameter, the
 * status fmi2DoStep returns once t >= fail_time; a negative one: from fail_time it logs a
 * message of status -status at every step and returns OK, from 2 fail_time it returns
 * -status), 2 fail_time (Real parameter, s), 3 u (Real input). pythonfmu FMUs can only return Discard (do_step -> False) or Fatal (exception), so
 * this one covers Warning and Error as any C FMU would return them. Built by tests/conftest.py.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackFunctions cb;
    fmi2String name;
    fmi2Real time, y, fail_time, u;
    fmi2Integer status;
} Instance;

static void say(Instance *c, fmi2Status s, const char *category, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, s, category, msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean log) {
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    c->cb = *cb;
    c->name = strdup(name);
    c->fail_time = 0.05;
    return c;
}
void fmi2FreeInstance(fmi2Component c) { free((void *)((Instance *)c)->name); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real stop) {
    ((Instance *)c)->time = t0; ((Instance *)c)->y = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *x = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = x->y; break;
        case 2: v[i] = x->fail_time; break;
        case 3: v[i] = x->u; break;
        default: say(x, fmi2Error, "logStatusError", "fmi2GetReal: bad value reference"); return fmi2Error;
        }
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 1) return fmi2Error;
        v[i] = ((Instance *)c)->status;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *x = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) x->fail_time = v[i];
        else if (vr[i] == 3) x->u = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 1) return fmi2Error;
        ((Instance *)c)->status = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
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
    char msg[128];
    if (x->status < 0 && t >= x->fail_time - 1e-12) { /* logs -status, returns it later */
        const int level = -(int)x->status;
        const int fail = t >= 2 * x->fail_time - 1e-12;
        snprintf(msg, sizeof msg, "QcStatus logs status %d at t = %.6f s%s", level, t,
                 fail ? " and returns it" : "");
        say(x, (fmi2Status)level, "logStatusError", msg);
        if (fail) return (fmi2Status)level;
        x->time = x->y = t + h;
        return fmi2OK;
    }
    if (t >= x->fail_time - 1e-12 && x->status != fmi2OK) {
        snprintf(msg, sizeof msg, "QcStatus returns status %d at t = %.6f s as asked", (int)x->status, t);
        say(x, (fmi2Status)x->status, x->status == fmi2Warning ? "logStatusWarning" : "logStatusError", msg);
        if (x->status != fmi2Warning) return (fmi2Status)x->status;
    }
    x->time = t + h;
    x->y = t + h;
    return x->status == fmi2Warning && t >= x->fail_time - 1e-12 ? fmi2Warning : fmi2OK;
}
