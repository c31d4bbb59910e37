/* FMI 2.0 platform types, written for quadcosim from the FMI 2.0 standard (section 2.1.2,
 * "Platform Dependent Definitions"): the alias types every FMI 2.0 function signature uses.
 *
 * The names, the C types behind them and the value of fmi2TypesPlatform are those the standard
 * defines for the "default" platform, so code written against this header compiles unchanged
 * against the standard's published header of the same name (tests/fmu_shell/cunit/ compiles
 * our shell against both).
 */
#ifndef fmi2TypesPlatform_h
#define fmi2TypesPlatform_h

/* what fmi2GetTypesPlatform() returns for these definitions */
#define fmi2TypesPlatform "default"

/* opaque pointers: the instance, the importer's environment, a saved FMU state */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;

/* the handle of a variable in modelDescription.xml */
typedef unsigned int fmi2ValueReference;

typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean; /* fmi2True or fmi2False */
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte; /* one byte of a serialized FMU state */

#define fmi2True 1
#define fmi2False 0

#endif
