/* The FMI 2.0 or 3.0 functions of one MODEL.so, for the test hosts of our FMU binary
 * (fmi_driver.c, ../fuzz/fmi_fuzz.c): loaded with dlopen(RTLD_NOW | RTLD_LOCAL), every
 * function looked up once, and the test hooks of fmu_shell/binary/qc_alloc.h where the
 * library is a test build (NULL otherwise). */
#ifndef FMI_LIB_H
#define FMI_LIB_H

#include <stdarg.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

typedef struct {
    void *lib;
    int v3;
    /* FMI 2.0 */
    fmi2InstantiateTYPE *i2;
    fmi2FreeInstanceTYPE *free2;
    fmi2SetDebugLoggingTYPE *log2;
    fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter2;
    fmi2ExitInitializationModeTYPE *exit2;
    fmi2TerminateTYPE *term2;
    fmi2ResetTYPE *reset2;
    fmi2GetRealTYPE *getR2;
    fmi2GetIntegerTYPE *getI2;
    fmi2GetBooleanTYPE *getB2;
    fmi2GetStringTYPE *getS2;
    fmi2SetRealTYPE *setR2;
    fmi2SetIntegerTYPE *setI2;
    fmi2SetBooleanTYPE *setB2;
    fmi2SetStringTYPE *setS2;
    fmi2DoStepTYPE *step2;
    fmi2GetFMUstateTYPE *gets2;
    fmi2SetFMUstateTYPE *sets2;
    fmi2FreeFMUstateTYPE *frees2;
    fmi2SerializedFMUstateSizeTYPE *size2;
    fmi2SerializeFMUstateTYPE *ser2;
    fmi2DeSerializeFMUstateTYPE *deser2;
    fmi2GetStatusTYPE *getStatus2;
    fmi2GetRealStatusTYPE *getRealStatus2;
    fmi2GetIntegerStatusTYPE *getIntegerStatus2;
    fmi2GetBooleanStatusTYPE *getBooleanStatus2;
    fmi2GetStringStatusTYPE *getStringStatus2;
    fmi2CancelStepTYPE *cancel2;
    fmi2SetRealInputDerivativesTYPE *inder2;
    fmi2GetRealOutputDerivativesTYPE *outder2;
    fmi2GetDirectionalDerivativeTYPE *dirder2;
    /* FMI 3.0 */
    fmi3InstantiateCoSimulationTYPE *i3;
    fmi3FreeInstanceTYPE *free3;
    fmi3SetDebugLoggingTYPE *log3;
    fmi3EnterInitializationModeTYPE *enter3;
    fmi3ExitInitializationModeTYPE *exit3;
    fmi3TerminateTYPE *term3;
    fmi3ResetTYPE *reset3;
    fmi3GetFloat64TYPE *getR3;
    fmi3GetInt64TYPE *getI3;
    fmi3GetBooleanTYPE *getB3;
    fmi3GetStringTYPE *getS3;
    fmi3SetFloat64TYPE *setR3;
    fmi3SetInt64TYPE *setI3;
    fmi3SetBooleanTYPE *setB3;
    fmi3SetStringTYPE *setS3;
    fmi3DoStepTYPE *step3;
    fmi3GetFMUStateTYPE *gets3;
    fmi3SetFMUStateTYPE *sets3;
    fmi3FreeFMUStateTYPE *frees3;
    fmi3SerializedFMUStateSizeTYPE *size3;
    fmi3SerializeFMUStateTYPE *ser3;
    fmi3DeserializeFMUStateTYPE *deser3;
    fmi3EnterEventModeTYPE *event3;
    fmi3EnterStepModeTYPE *stepmode3;
    fmi3EnterConfigurationModeTYPE *config3;
    fmi3UpdateDiscreteStatesTYPE *update3;
    fmi3GetFloat32TYPE *getF32;
    fmi3SetInt32TYPE *setI32;
    /* test hooks of qc_alloc.h (test builds only) */
    void (*fail_at)(long);
    int (*failed)(void);
    long (*live)(void);
    long (*operations)(void);
} Lib;

/* print "fmi_driver: ..." on stderr and exit(2) */
void die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));
/* the symbol, or die */
void *need(void *lib, const char *name);
/* dlopen path and look its functions up (v3: FMI 3.0), or die */
void load(Lib *l, const char *path, int v3);

#endif
