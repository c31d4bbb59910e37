"""The Python/C interface of our FMU binary: generated from
``fmu_shell/binary/qc_interface.h`` by
``python -m quadcosim.cosim.export.binary``; do not edit.

Every ``#define QCI_<NAME>`` of the header is ``<NAME>`` here; :data:`RECORDS` holds its
records: name -> ``(size, ((field, offset, bytes), ...))``.
"""

VERSION = 3
STATUS_OK = 0
STATUS_WARNING = 1
STATUS_DISCARD = 2
STATUS_ERROR = 3
STATUS_FATAL = 4
TYPE_REAL = 0
TYPE_INTEGER = 1
TYPE_BOOLEAN = 2
TYPE_STRING = 3
TYPE_COUNT = 4
CAUSALITY_PARAMETER = 0
CAUSALITY_CALCULATED_PARAMETER = 1
CAUSALITY_INPUT = 2
CAUSALITY_OUTPUT = 3
CAUSALITY_LOCAL = 4
CAUSALITY_INDEPENDENT = 5
CAUSALITY_COUNT = 6
VARIABILITY_CONSTANT = 0
VARIABILITY_FIXED = 1
VARIABILITY_TUNABLE = 2
VARIABILITY_DISCRETE = 3
VARIABILITY_CONTINUOUS = 4
VARIABILITY_COUNT = 5
INITIAL_NONE = 0
INITIAL_EXACT = 1
INITIAL_APPROX = 2
INITIAL_CALCULATED = 3
INITIAL_COUNT = 4
ELEM_NONE = 0
ELEM_F64 = 1
ELEM_I64 = 2
ELEM_BOOL = 3
ELEM_I32 = 4
ELEM_COUNT = 5
FLAG_SET_BY_PYTHON = 1
FLAG_KNOWN = 1
OP_SETUP_EXPERIMENT = 0
OP_ENTER_INITIALIZATION_MODE = 1
OP_EXIT_INITIALIZATION_MODE = 2
OP_TERMINATE = 3
OP_RESET = 4
OP_COUNT = 5
OP_MAX_ARGS = 5
SCALAR_SIZE = 16
GROUP_SIZE = 8

RECORDS: dict[str, tuple[int, tuple[tuple[str, int, int], ...]]] = {
    'QciScalar': (16, (
        ('address', 0, 8),
        ('type', 8, 1),
        ('causality', 9, 1),
        ('variability', 10, 1),
        ('initial', 11, 1),
        ('element', 12, 1),
        ('flags', 13, 1),
        ('reserved', 14, 2),
    )),
    'QciGroup': (8, (
        ('first', 0, 4),
        ('count', 4, 4),
    )),
}
