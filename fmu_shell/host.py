"""The Python side of our FMU binary: one :class:`SlaveHost` per FMU instance.

The binary (``fmu_shell/binary/``) keeps the FMI 2.0 state machine, checks every call and
copies values; it calls into Python only for what the unit itself does. For each instance it
imports the FMU's script module from ``resources/`` (named in ``resources/slavemodule.txt``),
and creates ``SlaveHost(slave class, ...)``. Everything the binary calls is a method here and
returns an ``int`` FMI status, or ``(status, logs)`` when the unit logged something (``logs``:
``(status, category, message)`` tuples, forwarded to the host's logger by the binary).

Status of a call: the worst of what the method returned (``None``/``True`` OK, ``False``
Discard, an :class:`~pythonfmu.enums.Fmi2Status` or ``int`` as is) and what the unit logged
during the call with status Warning, Error or Fatal. An exception is Error, with its type and
message (and the line it came from) logged, never a crash of the host.

Value tables (:meth:`SlaveHost.tables`): per value reference a record (``QciScalar`` of
``fmu_shell/binary/qc_interface.h``) of its type, causality, variability, initial and, for
variables kept in a numpy array (:class:`fmu_shell.blocks.BlockSlave` blocks), the address of
its element, so the binary gets and sets those without calling Python; other variables (String
parameters, plain pythonfmu variables with getters) go through ``get``/``set`` here. An address
is handed out only for an element of a C-contiguous one-dimensional array of float64, int64,
int32 or bool in native byte order (anything else is refused, naming the variable), and the
host keeps every such array alive until the next :meth:`SlaveHost.tables`.

The codes and layouts are those of :mod:`fmu_shell.bridge_interface`, generated from the
header; :func:`check_interface` holds the binary's to them when an instance is made.

Only the standard library here at import time: the unit's own imports happen in its module.
"""

from __future__ import annotations

import importlib
import struct
import sys
import traceback
from typing import Any

from quadcosim.fmu_shell import bridge_interface as qci

#: the Python/C interface version this side speaks (``QCI_VERSION``)
INTERFACE_VERSION = qci.VERSION
#: status codes (fmi2Status, fmi3Status)
OK, WARNING, DISCARD, ERROR, FATAL = (qci.STATUS_OK, qci.STATUS_WARNING, qci.STATUS_DISCARD,
                                      qci.STATUS_ERROR, qci.STATUS_FATAL)
#: type codes shared with the binary
TYPE_CODES = {"Real": qci.TYPE_REAL, "Integer": qci.TYPE_INTEGER, "Boolean": qci.TYPE_BOOLEAN,
              "String": qci.TYPE_STRING}
#: element type codes of the arrays behind direct addresses, by numpy dtype name
ELEMENT_CODES = {"float64": qci.ELEM_F64, "int64": qci.ELEM_I64, "bool": qci.ELEM_BOOL,
                 "int32": qci.ELEM_I32}
#: the element types each variable type may be kept in
ELEMENTS_OF = {"Real": ("float64",), "Integer": ("int64", "int32"), "Boolean": ("bool",)}
#: record flag: the binary reads the array but sets through the unit's setter
SET_BY_PYTHON = qci.FLAG_SET_BY_PYTHON
CAUSALITY_CODES = {"parameter": qci.CAUSALITY_PARAMETER,
                   "calculatedParameter": qci.CAUSALITY_CALCULATED_PARAMETER,
                   "input": qci.CAUSALITY_INPUT, "output": qci.CAUSALITY_OUTPUT,
                   "local": qci.CAUSALITY_LOCAL, "independent": qci.CAUSALITY_INDEPENDENT}
VARIABILITY_CODES = {"constant": qci.VARIABILITY_CONSTANT, "fixed": qci.VARIABILITY_FIXED,
                     "tunable": qci.VARIABILITY_TUNABLE, "discrete": qci.VARIABILITY_DISCRETE,
                     "continuous": qci.VARIABILITY_CONTINUOUS}
INITIAL_CODES = {None: qci.INITIAL_NONE, "exact": qci.INITIAL_EXACT,
                 "approx": qci.INITIAL_APPROX, "calculated": qci.INITIAL_CALCULATED}


class InterfaceError(ImportError):
    """The binary and this ``fmu_shell`` speak different Python/C interfaces."""


def check_interface(version: int, layouts: dict) -> None:
    """Hold the interface the bridge was compiled with (its version, and per record its size
    and ``(field, offset, bytes)``) to this side's; :class:`InterfaceError` names both."""
    if version != qci.VERSION:
        raise InterfaceError(f"this FMU's binary (MODEL_python.so) speaks Python/C interface "
                             f"version {version}; its fmu_shell (fmu_shell/bridge_interface.py) "
                             f"version {qci.VERSION}: rebuild the FMU")
    for name, (size, fields) in qci.RECORDS.items():
        got = layouts.get(name)
        got = None if got is None else (got[0], tuple(tuple(f) for f in got[1]))
        if got != (size, fields):
            raise InterfaceError(f"record {name} of Python/C interface version {version}: the "
                                 f"binary's is {got}, fmu_shell's {(size, fields)}")


def _record(name: str) -> struct.Struct:
    """A native-order struct of the record ``name`` (fields at the header's offsets)."""
    size, fields = qci.RECORDS[name]
    fmt, pos = "=", 0
    for _, offset, nbytes in fields:
        fmt += "x" * (offset - pos) + {1: "B", 2: "H", 4: "I", 8: "Q"}[nbytes]
        pos = offset + nbytes
    st = struct.Struct(fmt + "x" * (size - pos))
    if st.size != size:
        raise InterfaceError(f"record {name}: {st.size} bytes, the header says {size}")
    return st


SCALAR = _record("QciScalar")
GROUP = _record("QciGroup")
#: the unit's operations: code -> (SlaveHost method, number of arguments)
OPS = {qci.OP_SETUP_EXPERIMENT: ("setup_experiment", 5),
       qci.OP_ENTER_INITIALIZATION_MODE: ("enter_initialization_mode", 0),
       qci.OP_EXIT_INITIALIZATION_MODE: ("exit_initialization_mode", 0),
       qci.OP_TERMINATE: ("terminate", 0), qci.OP_RESET: ("reset", 0)}


def element_code(arr: Any, index: int, kind: str, name: str) -> int:
    """The element code of ``arr[index]`` (the binary then reads and writes it in place), or
    :class:`ValueError` naming the variable: only C-contiguous one-dimensional numpy arrays of
    the variable type's element types in native byte order, ``index`` inside."""
    dtype = getattr(arr, "dtype", None)
    why = None
    if dtype is None or not hasattr(arr, "ctypes"):
        why = f"a {type(arr).__name__}, not a numpy array"
    elif arr.ndim != 1 or not arr.flags.c_contiguous:
        why = f"a {arr.ndim}-dimensional array of strides {arr.strides} (a strided view?)"
    elif not dtype.isnative or dtype.name not in ELEMENTS_OF.get(kind, ()):
        why = f"an array of {dtype.str}, not of {' or '.join(ELEMENTS_OF.get(kind, ('-',)))}"
    elif not 0 <= index < arr.shape[0]:
        why = f"element {index} of an array of {arr.shape[0]}"
    if why:
        raise ValueError(f"variable {name!r}: its value is {why}; the binary reads and writes "
                         "only elements of C-contiguous 1-D numpy arrays of float64, int64, "
                         "int32 or bool in native byte order")
    return ELEMENT_CODES[dtype.name]


def _nul_joined(items: list[str], what: str) -> bytes:
    out = bytearray()
    for item in items:
        data = item.encode("utf-8")
        if b"\0" in data:
            raise ValueError(f"{what} {item!r} holds a NUL character")
        out += data + b"\0"
    return bytes(out)


def default_initial(causality: str, variability: str) -> str | None:
    """FMI 2.0 table of section 2.2.7: the ``initial`` a variable has when it states none."""
    if causality in ("parameter",):
        return "exact"
    if causality in ("input", "independent"):
        return None
    if causality == "calculatedParameter":
        return "calculated"
    return "exact" if variability == "constant" else "calculated"


def array_groups(names: list[str], keys: list[tuple]) -> list[tuple[str, int, int, bool]]:
    """FMI 3.0 variables of the FMI 2.0 scalars ``names`` (in value-reference order):
    ``(name, first scalar, count, is array)``. The scalars ``base[1]``, ``base[2]``, ...,
    ``base[n]`` in a row with equal ``keys`` (type, causality, variability, initial) are the
    array ``base``; every other scalar is a variable of its own. The builder writes FMI 3.0
    model descriptions with this rule, and the binary maps FMI 3.0 value references with it.
    """
    out: list[tuple[str, int, int, bool]] = []
    i = 0
    while i < len(names):
        base, index = _element(names[i])
        if base is None or index != 1:
            out.append((names[i], i, 1, False))
            i += 1
            continue
        j = i + 1
        while j < len(names) and keys[j] == keys[i] and _element(names[j]) == (base, j - i + 1):
            j += 1
        out.append((base, i, j - i, True))
        i = j
    return out


def _element(name: str) -> tuple[str | None, int]:
    """``("base", k)`` for ``"base[k]"`` (k a positive integer), else ``(None, 0)``."""
    if name.endswith("]") and "[" in name:
        base, _, rest = name[:-1].rpartition("[")
        if base and rest.isdigit() and not rest.startswith("0"):
            return base, int(rest)
    return None, 0


def _name(enum_or_none) -> str | None:
    return None if enum_or_none is None else enum_or_none.name


def _describe(exc: BaseException) -> str:
    """``Type: message (file:line)`` of the innermost frame of ``exc``."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({frames[-1].filename.rsplit('/', 1)[-1]}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def load_slave_class(resources: str, module: str, class_name: str) -> type:
    """Import ``module`` from ``resources`` (put first on ``sys.path``) and return its class.

    ``module`` lives in the FMU's own package (``quadcosim_<hex>.<script>``); the bridge has
    already forgotten that package if the process held it from a folder that is gone (an
    earlier extraction of the same build: FMPy's ``simulate_fmu`` removes its temporary
    folder, fmu_shell/binary/bridge.c), so it comes from ``resources``."""
    if resources not in sys.path:
        sys.path.insert(0, resources)
    mod = importlib.import_module(module)
    try:
        return getattr(mod, class_name)
    except AttributeError:
        raise ImportError(f"module {module!r} ({getattr(mod, '__file__', '?')}) has no FMU "
                          f"class {class_name!r}") from None


#: resources/ file of a recording build (cosim/export/runtime.py): the folder to list imports in
RECORD_FILE = "import_record.txt"
_recorded: set[str] = set()
_record_to: list[str] = []


def _record_flush() -> None:
    """Append the modules imported since the last flush to this process's record."""
    if not _record_to:
        return
    new = set(sys.modules) - _recorded
    if new:
        _recorded.update(new)
        with open(_record_to[0], "a") as f:
            f.write("\n".join(sorted(new)) + "\n")


def _record_imports(resources: str) -> None:
    """In a recording build, and only in an interpreter our binary started (its ``__main__``
    has no file), list every module imported (also those an error path tries and fails) in
    the folder the build names. Other FMUs lack the file: one failed stat per instance."""
    import os

    target = os.path.join(resources, RECORD_FILE)
    if _record_to or not os.path.isfile(target) or hasattr(sys.modules["__main__"], "__file__"):
        return
    with open(target) as f:
        folder = f.read().strip()
    _record_to.append(os.path.join(folder, f"{os.getpid()}.txt"))

    def hook(event: str, args: tuple) -> None:
        if event == "import" and args and isinstance(args[0], str):
            if args[0] not in _recorded:
                _recorded.add(args[0])
                with open(_record_to[0], "a") as f:
                    f.write(args[0] + "\n")
            _record_flush()

    sys.addaudithook(hook)
    _record_flush()


class SlaveHost:
    """One FMU instance: the unit object and the calls the binary makes on it."""

    def __init__(self, cls: type, instance_name: str, resources: str, visible: bool) -> None:
        _record_imports(resources)
        self._cls = cls
        self._kwargs = {"instance_name": instance_name, "resources": resources,
                        "visible": bool(visible)}
        self.slave = cls(**self._kwargs)
        _record_flush()
        self.terminated = False
        self._pinned: list = []  # the arrays whose addresses the binary holds

    # -------------------------------------------------------------------- value tables
    def tables(self) -> tuple[int, bytes, bytes, bytes, bytes]:
        """``(INTERFACE_VERSION, scalars, names, categories, groups)``: one ``QciScalar``
        record per value reference (``address`` 0 where the binary must call :meth:`get` /
        :meth:`set`), the names and the log categories each ended by a NUL byte, and the FMI
        3.0 variables (:func:`array_groups`) as ``QciGroup`` records. Value references must be
        0..n-1 (pythonfmu numbers them so). The arrays behind the addresses are kept alive
        until the next call."""
        variables = self.slave.vars
        n = len(variables)
        if sorted(variables) != list(range(n)):
            raise ValueError("value references are not 0..n-1")
        slots = getattr(self.slave, "_slots", {})
        kinds_of = getattr(self.slave, "_kinds", {})
        direct = self._direct_access()
        scalars = bytearray(n * SCALAR.size)
        names, keys, pinned = [], [], {}
        for vr in range(n):
            v = variables[vr]
            kind = type(v).__name__
            if kind not in TYPE_CODES:
                raise ValueError(f"variable {v.name!r}: type {kind} is not supported")
            causality = _name(v.causality) or "local"
            variability = _name(v.variability) or "continuous"
            initial = _name(v.initial) or default_initial(causality, variability)
            code = (TYPE_CODES[kind], CAUSALITY_CODES[causality],
                    VARIABILITY_CODES[variability], INITIAL_CODES[initial])
            address = element = flags = 0
            slot = slots.get(vr)
            if slot is not None and kinds_of.get(vr) == kind and direct[kind][0]:
                arr, i = slot
                element = element_code(arr, i, kind, v.name)
                address = arr.ctypes.data + i * arr.itemsize
                if not (direct[kind][1] and arr.flags.writeable):
                    flags = SET_BY_PYTHON
                pinned[id(arr)] = arr
            SCALAR.pack_into(scalars, vr * SCALAR.size, address, *code, element, flags, 0)
            names.append(v.name)
            keys.append(code)
        groups = b"".join(GROUP.pack(first, count)
                          for _, first, count, _ in array_groups(names, keys))
        tables = (qci.VERSION, bytes(scalars), _nul_joined(names, "variable name"),
                  _nul_joined(list(getattr(self.slave, "log_categories", {})), "log category"),
                  groups)
        self._pinned = list(pinned.values())
        return tables

    def _direct_access(self) -> dict[str, tuple[bool, bool]]:
        """Per type: whether the binary may read (get) and write (set) the arrays of the
        unit's blocks directly: only where the unit keeps the block class's accessors (a unit
        whose setter computes something must be called)."""
        base = next((c for c in type(self.slave).__mro__ if c.__name__ == "BlockSlave"), None)
        out = {}
        for kind in TYPE_CODES:
            if base is None:
                out[kind] = (False, False)
                continue
            low = kind.lower()
            same = [getattr(type(self.slave), f"{op}_{low}", None) is getattr(base, f"{op}_{low}",
                                                                             None)
                    for op in ("get", "set")]
            out[kind] = (same[0], same[0] and same[1])
        return out

    # -------------------------------------------------------------------- calls
    def _finish(self, returned: Any) -> int | tuple[int, list]:
        if returned is None or returned is True:
            status = OK
        elif returned is False:
            status = DISCARD
        else:
            status = int(returned)
        queue = self.slave.log_queue
        if not queue:
            return status
        logs = []
        for m in queue:
            s = int(m.status)
            if s in (WARNING, ERROR, FATAL):
                status = max(status, s)
            logs.append((s, m.category or "logAll", str(m.msg)))
        queue.clear()
        return status, logs

    def _failed(self, exc: BaseException, what: str) -> tuple[int, list]:
        result = self._finish(None)
        logs = result[1] if isinstance(result, tuple) else []
        logs.append((ERROR, "logStatusError", f"{what}: {_describe(exc)}"))
        _record_flush()
        return ERROR, logs

    def op(self, code: int, *args: float) -> int | tuple[int, list]:
        """The binary's operation ``code`` (:data:`OPS`) with its arguments."""
        method, nargs = OPS.get(code, (None, -1))
        if method is None or len(args) != nargs:
            return ERROR, [(ERROR, "logStatusError",
                            f"operation {code} with {len(args)} arguments is none of the "
                            f"Python/C interface's (version {qci.VERSION})")]
        return getattr(self, method)(*args)

    def call(self, method: str, *args) -> int | tuple[int, list]:
        """Run the unit's ``method(*args)`` (an FMI call) and return its status (and logs)."""
        try:
            return self._finish(getattr(self.slave, method)(*args))
        except Exception as exc:  # an FMI call reports, it never raises into the host
            return self._failed(exc, method)

    def setup_experiment(self, start: float, stop: float, has_stop: float, tolerance: float,
                         has_tolerance: float) -> int | tuple[int, list]:
        return self.call("setup_experiment", start, stop if has_stop else None,
                         tolerance if has_tolerance else None)

    def enter_initialization_mode(self) -> int | tuple[int, list]:
        return self.call("enter_initialization_mode")

    def exit_initialization_mode(self) -> int | tuple[int, list]:
        return self.call("exit_initialization_mode")

    def terminate(self) -> int | tuple[int, list]:
        return self.call("terminate")

    def finish_step(self, returned: Any) -> int | tuple[int, list]:
        """The status of a step that returned ``returned`` (the binary calls the unit's
        ``do_step`` itself, and this only when the step was not a quiet success)."""
        self.terminated = bool(getattr(self.slave, "terminated", False))
        return self._finish(returned)

    def fail_step(self, exc: BaseException) -> int | tuple[int, list]:
        """The status of a step that raised ``exc``."""
        self.terminated = False
        return self._failed(exc, "do_step")

    def reset(self) -> int | tuple[int, list]:
        """A new unit object, as fresh as after fmi2Instantiate (the binary then re-reads the
        value tables: the arrays are new)."""
        try:
            self.slave = self._cls(**self._kwargs)
            self.terminated = False
        except Exception as exc:
            return self._failed(exc, "reset")
        return OK

    # -------------------------------------------------------------------- values via Python
    def get(self, type_code: int, vrs: list[int]) -> list:
        getter = ("get_real", "get_integer", "get_boolean", "get_string")[type_code]
        return list(getattr(self.slave, getter)(vrs))

    def set(self, type_code: int, vrs: list[int], values: list) -> int | tuple[int, list]:
        setter = ("set_real", "set_integer", "set_boolean", "set_string")[type_code]
        return self.call(setter, vrs, values)

    # -------------------------------------------------------------------- FMU state
    def get_state(self) -> Any:
        return self.slave._get_fmu_state()

    def set_state(self, state: Any) -> int | tuple[int, list]:
        return self.call("_set_fmu_state", state)

    def serialize(self, state: Any) -> bytes:
        """The unit's state as bytes of :mod:`fmu_shell.state_codec` (numbers, never code)."""
        from quadcosim.fmu_shell.state_codec import encode

        return encode(state)

    def deserialize(self, data: bytes) -> Any:
        """The state in ``data``, checked against the structure of a state this instance takes
        now (so that restoring it cannot hand the unit an array of another shape); anything
        else raises :class:`fmu_shell.state_codec.StateFormatError`, which the binary reports
        as an error of the call."""
        from quadcosim.fmu_shell.state_codec import StateFormatError, conform, decode

        value = decode(data)
        try:
            conform(value, self.slave._get_fmu_state())
        except StateFormatError as exc:
            raise StateFormatError(f"not a state of this unit as it is now: {exc} (a state "
                                   "restores into an instance in the same mode, e.g. "
                                   "initialized)") from None
        return value
