/* The one definition of the interface between our FMU binary's C and its Python side.
 *
 * Everything the two sides must agree on is here: the interface version, the codes of
 * variable types, causalities, variabilities, initials, element types, flags, operations and
 * statuses, the C types of values passed through Python, and the byte layout of the records
 * fmu_shell/host.py hands the binary (QciScalar, QciGroup).
 *
 * The C (bridge.c, instance.c, fmi2.c, fmi3.c) includes this file. The Python side
 * (fmu_shell/host.py) imports fmu_shell/bridge_interface.py, which cosim/export/binary.py
 * generates from this file (`python -m quadcosim.cosim.export.binary` rewrites it; a build refuses a
 * stale one; tests/fmu_shell/sanitize/test_binary_interface.py checks it). Every
 * `#define QCI_<NAME> <integer>` becomes `<NAME> = <integer>` there, and every record below
 * (a typedef'd struct of fixed-width integer members, one per line) becomes an entry of
 * RECORDS: its size and each field's offset and size, with C's alignment.
 *
 * At load both sides check each other: MODEL.so refuses a MODEL_python.so of another
 * QCI_VERSION (or other table sizes), the bridge refuses an fmu_shell of another version, and
 * fmu_shell.host.check_interface holds the record sizes and offsets the C was compiled with
 * against its own; a mismatch fails fmi2Instantiate / fmi3InstantiateCoSimulation with one
 * line naming both versions.
 *
 * Change anything here: raise QCI_VERSION and regenerate the Python module.
 */
#ifndef QC_INTERFACE_H
#define QC_INTERFACE_H

#include <stddef.h>
#include <stdint.h>

#define QCI_VERSION 3

/* statuses: the same numbers as fmi2Status and fmi3Status */
#define QCI_STATUS_OK 0
#define QCI_STATUS_WARNING 1
#define QCI_STATUS_DISCARD 2
#define QCI_STATUS_ERROR 3
#define QCI_STATUS_FATAL 4

/* variable types (FMI 2.0 names; FMI 3.0: Float64, Int64, Boolean, String) and the C type of
 * their values when they pass through Python (QcbApi.get / QcbApi.set) */
#define QCI_TYPE_REAL 0    /* double */
#define QCI_TYPE_INTEGER 1 /* int64_t: FMI 3.0 Int64 keeps every bit */
#define QCI_TYPE_BOOLEAN 2 /* int32_t, 0 or 1 */
#define QCI_TYPE_STRING 3  /* char *, UTF-8 */
#define QCI_TYPE_COUNT 4

/* causality, variability, initial */
#define QCI_CAUSALITY_PARAMETER 0
#define QCI_CAUSALITY_CALCULATED_PARAMETER 1
#define QCI_CAUSALITY_INPUT 2
#define QCI_CAUSALITY_OUTPUT 3
#define QCI_CAUSALITY_LOCAL 4
#define QCI_CAUSALITY_INDEPENDENT 5
#define QCI_CAUSALITY_COUNT 6

#define QCI_VARIABILITY_CONSTANT 0
#define QCI_VARIABILITY_FIXED 1
#define QCI_VARIABILITY_TUNABLE 2
#define QCI_VARIABILITY_DISCRETE 3
#define QCI_VARIABILITY_CONTINUOUS 4
#define QCI_VARIABILITY_COUNT 5

#define QCI_INITIAL_NONE 0
#define QCI_INITIAL_EXACT 1
#define QCI_INITIAL_APPROX 2
#define QCI_INITIAL_CALCULATED 3
#define QCI_INITIAL_COUNT 4

/* element type of the array a direct address points into (QciScalar.element) */
#define QCI_ELEM_NONE 0    /* no address: through QcbApi.get / QcbApi.set */
#define QCI_ELEM_F64 1     /* Real */
#define QCI_ELEM_I64 2     /* Integer */
#define QCI_ELEM_BOOL 3    /* Boolean, one byte 0 or 1 */
#define QCI_ELEM_I32 4     /* Integer */
#define QCI_ELEM_COUNT 5

/* QciScalar.flags */
#define QCI_FLAG_SET_BY_PYTHON 1 /* read at the address, set through the unit's setter */
#define QCI_FLAG_KNOWN 1         /* every flag bit defined */

/* the unit's operations (QcbApi.call): their methods and arguments are fmu_shell/host.py's
 * SlaveHost.OPS; every argument is a double */
#define QCI_OP_SETUP_EXPERIMENT 0 /* start, stop, has_stop, tolerance, has_tolerance */
#define QCI_OP_ENTER_INITIALIZATION_MODE 1
#define QCI_OP_EXIT_INITIALIZATION_MODE 2
#define QCI_OP_TERMINATE 3
#define QCI_OP_RESET 4
#define QCI_OP_COUNT 5
#define QCI_OP_MAX_ARGS 5

/* SlaveHost.tables() returns (QCI_VERSION, scalars, names, categories, groups): n QciScalar
 * records, n names and the log categories each ended by a NUL byte (UTF-8), and the FMI 3.0
 * variables as QciGroup records, in native byte order */
typedef struct {
    uint64_t address; /* of the element in a numpy array the unit keeps alive; 0: none */
    uint8_t type;
    uint8_t causality;
    uint8_t variability;
    uint8_t initial;
    uint8_t element;
    uint8_t flags;
    uint8_t reserved[2]; /* zero */
} QciScalar;
#define QCI_SCALAR_SIZE 16

/* FMI 3.0 variable j: the scalars first .. first + count - 1 (an array name[1]..name[count]
 * of FMI 2.0 scalars, or one scalar); the groups cover the scalars in order */
typedef struct {
    uint32_t first;
    uint32_t count;
} QciGroup;
#define QCI_GROUP_SIZE 8

/* a compile-time check (C99: a negative array size fails) */
#define QCI_CHECK(name, cond) typedef char qci_check_##name[(cond) ? 1 : -1]
QCI_CHECK(scalar_size, sizeof(QciScalar) == QCI_SCALAR_SIZE);
QCI_CHECK(scalar_address, offsetof(QciScalar, address) == 0);
QCI_CHECK(scalar_flags, offsetof(QciScalar, flags) == 13);
QCI_CHECK(group_size, sizeof(QciGroup) == QCI_GROUP_SIZE);

#endif
