/* FMI 3.0 platform types, written for quadcosim from the FMI 3.0 standard (section 2.2.2,
 * "Platform Dependent Definitions"): the alias types every FMI 3.0 function signature uses.
 *
 * The names and the C types behind them are the standard's, so code written against this
 * header compiles unchanged against the standard's published header of the same name
 * (tests/fmu_shell/cunit/ compiles our shell against both).
 */
#ifndef fmi3PlatformTypes_h
#define fmi3PlatformTypes_h

#include <stdbool.h>
#include <stdint.h>

/* opaque pointers: the instance, the importer's environment, a saved FMU state */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;

/* the handle of a variable in modelDescription.xml */
typedef uint32_t fmi3ValueReference;

typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;

#define fmi3True true
#define fmi3False false

#define fmi3ClockActive true
#define fmi3ClockInactive false

#endif
