/* The FMI functions of one MODEL.so for the test hosts (fmi_lib.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_lib.h"

void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmi_driver: ");
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(2);
}

void *need(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) die("%s has no %s", "the library", name);
    return p;
}

#define SYM(field, name) l->field = need(l->lib, name)

void load(Lib *l, const char *path, int v3) {
    memset(l, 0, sizeof *l);
    l->v3 = v3;
    if (!(l->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL))) die("dlopen: %s", dlerror());
    if (!v3) {
        SYM(i2, "fmi2Instantiate"); SYM(free2, "fmi2FreeInstance");
        SYM(log2, "fmi2SetDebugLogging"); SYM(setup2, "fmi2SetupExperiment");
        SYM(enter2, "fmi2EnterInitializationMode"); SYM(exit2, "fmi2ExitInitializationMode");
        SYM(term2, "fmi2Terminate"); SYM(reset2, "fmi2Reset");
        SYM(getR2, "fmi2GetReal"); SYM(getI2, "fmi2GetInteger");
        SYM(getB2, "fmi2GetBoolean"); SYM(getS2, "fmi2GetString");
        SYM(setR2, "fmi2SetReal"); SYM(setI2, "fmi2SetInteger");
        SYM(setB2, "fmi2SetBoolean"); SYM(setS2, "fmi2SetString");
        SYM(step2, "fmi2DoStep"); SYM(gets2, "fmi2GetFMUstate"); SYM(sets2, "fmi2SetFMUstate");
        SYM(frees2, "fmi2FreeFMUstate"); SYM(size2, "fmi2SerializedFMUstateSize");
        SYM(ser2, "fmi2SerializeFMUstate"); SYM(deser2, "fmi2DeSerializeFMUstate");
        SYM(getStatus2, "fmi2GetStatus"); SYM(getRealStatus2, "fmi2GetRealStatus");
        SYM(getIntegerStatus2, "fmi2GetIntegerStatus");
        SYM(getBooleanStatus2, "fmi2GetBooleanStatus");
        SYM(getStringStatus2, "fmi2GetStringStatus"); SYM(cancel2, "fmi2CancelStep");
        SYM(inder2, "fmi2SetRealInputDerivatives");
        SYM(outder2, "fmi2GetRealOutputDerivatives");
        SYM(dirder2, "fmi2GetDirectionalDerivative");
    } else {
        SYM(i3, "fmi3InstantiateCoSimulation"); SYM(free3, "fmi3FreeInstance");
        SYM(log3, "fmi3SetDebugLogging"); SYM(enter3, "fmi3EnterInitializationMode");
        SYM(exit3, "fmi3ExitInitializationMode"); SYM(term3, "fmi3Terminate");
        SYM(reset3, "fmi3Reset"); SYM(getR3, "fmi3GetFloat64"); SYM(getI3, "fmi3GetInt64");
        SYM(getB3, "fmi3GetBoolean"); SYM(getS3, "fmi3GetString");
        SYM(setR3, "fmi3SetFloat64"); SYM(setI3, "fmi3SetInt64");
        SYM(setB3, "fmi3SetBoolean"); SYM(setS3, "fmi3SetString"); SYM(step3, "fmi3DoStep");
        SYM(gets3, "fmi3GetFMUState"); SYM(sets3, "fmi3SetFMUState");
        SYM(frees3, "fmi3FreeFMUState"); SYM(size3, "fmi3SerializedFMUStateSize");
        SYM(ser3, "fmi3SerializeFMUState"); SYM(deser3, "fmi3DeserializeFMUState");
        SYM(event3, "fmi3EnterEventMode"); SYM(stepmode3, "fmi3EnterStepMode");
        SYM(config3, "fmi3EnterConfigurationMode"); SYM(update3, "fmi3UpdateDiscreteStates");
        SYM(getF32, "fmi3GetFloat32"); SYM(setI32, "fmi3SetInt32");
    }
    l->fail_at = (void (*)(long))dlsym(l->lib, "qc_test_fail_at");
    l->failed = (int (*)(void))dlsym(l->lib, "qc_test_failed");
    l->live = (long (*)(void))dlsym(l->lib, "qc_test_live");
    l->operations = (long (*)(void))dlsym(l->lib, "qc_test_operations");
}
