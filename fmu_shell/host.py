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

Value tables (:meth:`SlaveHost.tables`): per value reference its type, causality, variability,
initial and, for variables kept in a numpy array (:class:`fmu_shell.blocks.BlockSlave` blocks),
the address of its element, so the binary gets and sets those without calling Python; other
variables (String parameters, plain pythonfmu variables with getters) go through
``get``/``set`` here.

Only the standard library here at import time: the unit's own imports happen in its module.
"""

from __future__ import annotations

import importlib
import sys
import traceback
from typing import Any

#: status codes (fmi2Status)
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
#: type codes shared with the binary (``fmu_shell/binary/bridge.h``)
TYPE_CODES = {"Real": 0, "Integer": 1, "Boolean": 2, "String": 3}
#: element type codes of the arrays behind direct addresses
ELEMENT_CODES = {"float64": 1, "int64": 2, "bool": 3, "int32": 4}
#: element flag: the binary reads the array but sets through the unit's setter
SET_BY_PYTHON = 0x80
CAUSALITY_CODES = {"parameter": 0, "calculatedParameter": 1, "input": 2, "output": 3,
                   "local": 4, "independent": 5}
VARIABILITY_CODES = {"constant": 0, "fixed": 1, "tunable": 2, "discrete": 3, "continuous": 4}
INITIAL_CODES = {None: 0, "exact": 1, "approx": 2, "calculated": 3}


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
    """Import ``module`` from ``resources`` (put first on ``sys.path``) and return its class."""
    if resources not in sys.path:
        sys.path.insert(0, resources)
    mod = importlib.import_module(module)
    try:
        return getattr(mod, class_name)
    except AttributeError:
        raise ImportError(f"module {module!r} ({getattr(mod, '__file__', '?')}) has no FMU "
                          f"class {class_name!r}") from None


class SlaveHost:
    """One FMU instance: the unit object and the calls the binary makes on it."""

    def __init__(self, cls: type, instance_name: str, resources: str, visible: bool) -> None:
        self._cls = cls
        self._kwargs = {"instance_name": instance_name, "resources": resources,
                        "visible": bool(visible)}
        self.slave = cls(**self._kwargs)
        self.terminated = False

    # -------------------------------------------------------------------- value tables
    def tables(self) -> tuple:
        """``(types, causalities, variabilities, initials, elements, addresses, names,
        categories, groups)``: bytes of one code per value reference (``addresses``: 8 bytes
        each, 0 where the binary must call :meth:`get`/:meth:`set`), names and log categories
        joined by NUL bytes, and the FMI 3.0 variables (:func:`array_groups`) as pairs of
        uint32 (first scalar, count). Value references must be 0..n-1 (pythonfmu numbers them
        so)."""
        variables = self.slave.vars
        n = len(variables)
        if sorted(variables) != list(range(n)):
            raise ValueError("value references are not 0..n-1")
        slots = getattr(self.slave, "_slots", {})
        kinds_of = getattr(self.slave, "_kinds", {})
        direct = self._direct_access()
        types, caus, var, init, elem = (bytearray(n) for _ in range(5))
        addresses = bytearray(8 * n)
        names = []
        for vr in range(n):
            v = variables[vr]
            kind = type(v).__name__
            if kind not in TYPE_CODES:
                raise ValueError(f"variable {v.name!r}: type {kind} is not supported")
            causality = _name(v.causality) or "local"
            variability = _name(v.variability) or "continuous"
            initial = _name(v.initial) or default_initial(causality, variability)
            types[vr] = TYPE_CODES[kind]
            caus[vr] = CAUSALITY_CODES[causality]
            var[vr] = VARIABILITY_CODES[variability]
            init[vr] = INITIAL_CODES[initial]
            slot = slots.get(vr)
            if slot is not None and kinds_of.get(vr) == kind and direct[kind][0]:
                arr, i = slot
                dtype = arr.dtype.name
                if dtype in ELEMENT_CODES:
                    elem[vr] = ELEMENT_CODES[dtype] | (0 if direct[kind][1] else SET_BY_PYTHON)
                    addresses[8 * vr:8 * vr + 8] = (arr.ctypes.data + i * arr.itemsize).to_bytes(
                        8, sys.byteorder)
            names.append(v.name)
        categories = "\0".join(getattr(self.slave, "log_categories", {}))
        keys = list(zip(types, caus, var, init, strict=True))
        groups = bytearray()
        for _, first, count, _ in array_groups(names, keys):
            groups += first.to_bytes(4, sys.byteorder) + count.to_bytes(4, sys.byteorder)
        return (bytes(types), bytes(caus), bytes(var), bytes(init), bytes(elem),
                bytes(addresses), "\0".join(names).encode(), categories.encode(),
                bytes(groups))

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
        return ERROR, logs

    def call(self, method: str, *args) -> int | tuple[int, list]:
        """Run the unit's ``method(*args)`` (an FMI call) and return its status (and logs)."""
        try:
            return self._finish(getattr(self.slave, method)(*args))
        except Exception as exc:  # an FMI call reports, it never raises into the host
            return self._failed(exc, method)

    def setup_experiment(self, start: float, stop: float, has_stop: int, tolerance: float,
                         has_tolerance: int) -> int | tuple[int, list]:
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
        from fmu_shell.state_codec import encode

        return encode(state)

    def deserialize(self, data: bytes) -> Any:
        """The state in ``data``, checked against the structure of a state this instance takes
        now (so that restoring it cannot hand the unit an array of another shape); anything
        else raises :class:`fmu_shell.state_codec.StateFormatError`, which the binary reports
        as an error of the call."""
        from fmu_shell.state_codec import StateFormatError, conform, decode

        value = decode(data)
        try:
            conform(value, self.slave._get_fmu_state())
        except StateFormatError as exc:
            raise StateFormatError(f"not a state of this unit as it is now: {exc} (a state "
                                   "restores into an instance in the same mode, e.g. "
                                   "initialized)") from None
        return value
