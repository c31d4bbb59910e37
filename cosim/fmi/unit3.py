"""An FMI 3.0 co-simulation FMU instance, behind the same interface as an FMI 2.0 one.

:class:`Unit3` is a :class:`~cosim.fmi.unit.Unit` whose description is seen element by element
(:mod:`cosim.fmi.fmi3_view`) and whose calls are FMI 3.0's, through FMPy's ``FMU3Slave``:

* ``fmi3InstantiateCoSimulation`` (no event mode, no early return, no intermediate update);
* the experiment goes in with ``fmi3EnterInitializationMode`` (FMI 3.0 has no
  fmi2SetupExperiment): :meth:`Unit3.setup_experiment` only records it;
* ``fmi3DoStep``: ``terminateSimulation`` ends the run cleanly at ``lastSuccessfulTime`` (as
  FMI 2.0's Discard with fmi2Terminated); an event or an early return is refused (we never ask
  for either);
* values: an FMI 3.0 array is read and written whole (``nValues`` counts its elements); the
  unit keeps the last values it set of every array it sets, so setting some elements (one
  connection, an event, a start value) writes the others unchanged; every FMI 3.0 type but
  Clock: Enumerations through fmi3GetInt64/fmi3SetInt64, Binary values through
  fmi3GetBinary/fmi3SetBinary (value sizes and pointers; what the FMU returns is copied into
  ``bytes`` at once, what the master sets points into ``bytes`` objects it holds);
* FMU state: ``fmi3GetFMUState``/``fmi3SetFMUState``/``fmi3FreeFMUState``.

:class:`Port3` is the exchange buffer of one kind (see :mod:`cosim.fmi.port`).
"""

from __future__ import annotations

import ctypes
import time as _time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi3 import FMU3Slave, fmi3Binary, fmi3Boolean, fmi3Float64
from quadcosim.cosim.errors import ConfigError, CosimError, FmuCallError
from quadcosim.cosim.fmi.fmi3_view import CALL_TYPE3, Element
from quadcosim.cosim.fmi.fmu_file import load_description, start_value
from quadcosim.cosim.fmi.port import VALUE_DTYPES
from quadcosim.cosim.fmi.unit import Unit

#: FMI 3.0 type -> ctypes type of its values (Binary: a pointer to its bytes)
C_TYPES3 = {"Float64": ctypes.c_double, "Float32": ctypes.c_float, "Int8": ctypes.c_int8,
            "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16,
            "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32, "Int64": ctypes.c_int64,
            "UInt64": ctypes.c_uint64, "Enumeration": ctypes.c_int64,
            "Boolean": ctypes.c_bool, "String": ctypes.c_char_p, "Binary": fmi3Binary}
#: FMI 3.0 types whose values are Python objects (str, bytes), not numbers
TEXT_TYPES = ("String", "Binary")
#: the FMI 2.0 names the master's generic code calls -> FMI 3.0's
_NAMES = {"fmi2Terminate": "fmi3Terminate", "fmi2GetFMUstate": "fmi3GetFMUState",
          "fmi2SetFMUstate": "fmi3SetFMUState", "fmi2FreeFMUstate": "fmi3FreeFMUState",
          "fmi2Reset": "fmi3Reset"}


class _StepFlags(ctypes.Structure):
    """fmi3DoStep's output arguments, side by side (the exchange engine writes them too)."""

    _fields_ = [("event", fmi3Boolean), ("terminate", fmi3Boolean), ("early", fmi3Boolean),
                ("last", fmi3Float64)]


class Unit3(Unit):
    """An FMI 3.0 co-simulation FMU in the co-simulation (see the module docstring)."""

    fmi_version = "3.0"

    def __init__(self, name: str, path, role: str = "", md=None) -> None:
        super().__init__(name, path, role, md)
        self.arrays: dict[int, list[Element]] = self.md.arrays
        #: array value reference -> the values last set (start values until then)
        self._held: dict[int, np.ndarray] = {}
        self._experiment = (0.0, None, None)
        self._log_message = None
        self._step_flags = _StepFlags()
        base = ctypes.addressof(self._step_flags)
        self._step_refs = tuple(
            ctypes.cast(base + getattr(_StepFlags, n).offset, ctypes.POINTER(t))
            for n, t in (("event", fmi3Boolean), ("terminate", fmi3Boolean),
                         ("early", fmi3Boolean), ("last", fmi3Float64)))

    # ---------------------------------------------------------------- life cycle
    def call(self, fname: str, *args) -> int:
        return super().call(_NAMES.get(fname, fname), *args)

    INSTANTIATE, DO_STEP = "fmi3InstantiateCoSimulation", "fmi3DoStep"
    EXIT_INIT = "fmi3ExitInitializationMode"

    def _create(self, unzip: str) -> FMU3Slave:
        """FMPy's instance of the unzipped FMU (``fmi3InstantiateCoSimulation``)."""
        fmu_log = self.fmu_log

        def on_message(env, status, category, message) -> None:
            fmu_log.on_log(int(status), category, message)

        self._log_message = on_message
        fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=unzip,
                        modelIdentifier=self.model_identifier, instanceName=self.name)
        fmu.instantiate(loggingOn=True, logMessage=on_message)
        return fmu

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None = None) -> None:
        """Record the experiment: FMI 3.0 passes it in ``fmi3EnterInitializationMode``."""
        self.time = start_time
        self._experiment = (start_time, stop_time, tolerance)

    def enter_initialization_mode(self) -> None:
        """``fmi3EnterInitializationMode`` with the recorded experiment."""
        start, stop, tol = self._experiment
        self.call("fmi3EnterInitializationMode", fmi3Boolean(tol is not None),
                  fmi3Float64(0.0 if tol is None else tol), fmi3Float64(start),
                  fmi3Boolean(stop is not None), fmi3Float64(0.0 if stop is None else stop))
        self.state = "initializing"

    def _step_call(self, t: float, h: float) -> int:
        return self._do_step(self.component, t, h, True, *self._step_refs)

    def _step_needs_handling(self, status: int) -> bool:
        f = self._step_flags
        return bool(status or f.event or f.terminate or f.early)

    def step_status(self, t: float, h: float, status: int, mark: int, errors: int) -> bool:
        """After ``fmi3DoStep(t, h)`` returned ``status`` or raised a flag (``mark``,
        ``errors``: the log's counts before the call): True if the unit ended the simulation
        (``terminateSimulation``, at ``lastSuccessfulTime``); raises for a failure, an event
        or an early return (never asked for)."""
        f = self._step_flags
        if f.terminate and status <= 2 and self.fmu_log.errors == errors:
            self.terminated = True
            self.last_successful_time = self.time = float(f.last)
            return True
        if status:
            self.check_status("fmi3DoStep", status, mark)
        if f.event or f.early:
            raise FmuCallError(self.name, "fmi3DoStep", t, 3,
                               "the FMU asked for event handling or returned early, which "
                               "the master neither supports nor allowed")
        return False

    def step_flags(self) -> int:
        """The address of fmi3DoStep's four output arguments (for the exchange engine)."""
        return ctypes.addressof(self._step_flags)

    # ---------------------------------------------------------------- values
    def array_elements(self, name: str) -> list[str] | None:
        """The element names of the FMI 3.0 variable ``name`` (None if there is none)."""
        elems = self.md.named.get(name)
        return None if elems is None else [e.name for e in elems]

    def held(self, vr: int) -> np.ndarray:
        """The values last set of array ``vr`` (its start values before any)."""
        arr = self._held.get(vr)
        if arr is None:
            elems = self.arrays[vr]
            kind = elems[0].fmi3_type
            values = [start_value(e) for e in elems]
            if kind in TEXT_TYPES:
                arr = np.empty(len(values), dtype=object)
                arr[:] = [x or ("" if kind == "String" else b"") for x in values]
            else:
                arr = np.array([x or 0 for x in values], dtype=np.dtype(C_TYPES3[kind]))
            self._held[vr] = arr
        return arr

    def _array_call(self, get: bool, fmi3_type: str, vrs: list[int], buf,
                    sizes=None) -> None:
        n = sum(len(self.arrays[vr]) for vr in vrs)
        fname = f"fmi3{'Get' if get else 'Set'}{CALL_TYPE3[fmi3_type]}"
        vr = (ctypes.c_uint32 * len(vrs))(*vrs)
        if sizes is None:
            self.call(fname, vr, len(vrs), buf, n)
        else:  # fmi3Get/SetBinary: the value sizes before the values
            self.call(fname, vr, len(vrs), sizes, buf, n)

    def set_values(self, kind: str, vrs: list[int], values: list) -> None:
        """Set elements (their element value references): each array they belong to is
        written whole, its other elements as last set."""
        if not vrs:
            return
        elems = [self.md.modelVariables[vr] for vr in vrs]
        fixed = [e.name for e in elems if e.causality == "structuralParameter"]
        if fixed:
            raise ConfigError(f"unit '{self.name}': {', '.join(fixed)}: a structural parameter "
                              "stays at its start value (the master never enters Configuration "
                              "Mode; array sizes follow it)")
        touched: dict[int, None] = {}
        for e, x in zip(elems, values, strict=True):
            self.held(e.fmi3_vr)[e.element] = x
            touched[e.fmi3_vr] = None
        for vr in touched:
            self._write(vr)

    def _write(self, vr: int) -> None:
        arr = self.held(vr)
        kind = self.arrays[vr][0].fmi3_type
        sizes = None
        if kind == "String":
            buf = (ctypes.c_char_p * len(arr))(*(str(x).encode("utf-8") for x in arr))
        elif kind == "Binary":  # pointers into the held bytes, alive during the call
            sizes = (ctypes.c_size_t * len(arr))(*(len(x) for x in arr))
            buf = (fmi3Binary * len(arr))(*(ctypes.cast(x, fmi3Binary) for x in arr))
        else:
            buf = (C_TYPES3[kind] * len(arr))(*arr.tolist())
        self._array_call(False, kind, [vr], buf, sizes)

    def get_values(self, kind: str, vrs: list[int]) -> list:
        """Get elements (their element value references): numbers, ``str`` for Strings,
        ``bytes`` for Binary values."""
        out = []
        for vr in vrs:
            e = self.md.modelVariables[vr]
            fmi3_type = e.fmi3_type
            buf = (C_TYPES3[fmi3_type] * e.size)()
            sizes = (ctypes.c_size_t * e.size)() if fmi3_type == "Binary" else None
            self._array_call(True, fmi3_type, [e.fmi3_vr], buf, sizes)
            if fmi3_type == "Binary":
                out.append(binary_value(self.name, e.name, buf[e.element], sizes[e.element]))
                continue
            x = buf[e.element]
            out.append(x.decode("utf-8", "replace") if fmi3_type == "String" and x else
                       ("" if fmi3_type == "String" else x))
        return out


def binary_value(unit: str, name: str, pointer: Any, size: int) -> bytes:
    """A copy of the ``size`` bytes an FMU returned at ``pointer`` for Binary ``name``."""
    if not size:
        return b""
    if not pointer:
        raise CosimError(f"unit '{unit}': fmi3GetBinary returned a NULL value of {size} "
                         f"byte(s) for {name}; expected a pointer to its bytes")
    return ctypes.string_at(pointer, size)


class _Group:
    """The arrays of one FMI 3.0 call type in a port: one fmi3Get/fmi3Set call."""

    def __init__(self, unit: Unit3, call_type: str, arrays: list[int], direction: str) -> None:
        self.fmi3_type, self.arrays = call_type, arrays
        self.offsets: dict[int, int] = {}
        k = 0
        for vr in arrays:
            self.offsets[vr] = k
            k += len(unit.arrays[vr])
        self.n_values = k
        self.buf = (C_TYPES3[call_type] * max(k, 1))()
        self.full = None if call_type in TEXT_TYPES else np.ctypeslib.as_array(self.buf)[:k]
        self.fname = f"fmi3{'Get' if direction == 'out' else 'Set'}{call_type}"
        self.vr = (ctypes.c_uint32 * max(len(arrays), 1))(*arrays)
        self.fn = unit.binding.function(self.fname)
        head = (ctypes.c_void_p(unit.component), self.vr, ctypes.c_size_t(len(arrays)))
        if call_type == "Binary":  # valueSizes before the values
            self.sizes = (ctypes.c_size_t * max(k, 1))()
            self.args = (*head, self.sizes, self.buf, ctypes.c_size_t(k))
        else:
            self.args = (*head, self.buf, ctypes.c_size_t(k))
        #: the bytes objects the pointers of the last fmi3SetBinary point into
        self.keep: list = []
        self.take = np.zeros(0, dtype=np.intp)  # positions in the group's values
        self.put = np.zeros(0, dtype=np.intp)  # positions in the port's values


class Port3:
    """Elements of one kind of an FMI 3.0 unit with preallocated buffers.

    The calls read or write whole arrays, one call per FMI 3.0 call type (a kind may span
    several: Float64 and Float32 are Reals, Int8 .. Int64 and Enumerations Integers; an
    Enumeration shares the Int64 call); ``values`` holds the port's elements in the order of
    ``names`` as :data:`~cosim.fmi.port.VALUE_DTYPES` says (a view of the call buffer when one
    call covers exactly those elements in order and its C type is that dtype: Float64,
    Int64/Enumeration, UInt64, Boolean). Strings are ``str`` (UTF-8 in the calls), Binary
    values ``bytes``. Setting writes every element of the arrays: the port's, and the others
    as last set.
    """

    def __init__(self, unit: Unit3, kind: str, names: Sequence[str], direction: str) -> None:
        self.unit, self.kind, self.names, self.direction = unit, kind, list(names), direction
        elems: list[Any] = [unit.variables[nm] for nm in names]
        self.n = len(names)
        self.is_text = kind in TEXT_TYPES
        self.is_string = kind == "String"
        by_type: dict[str, list[int]] = {}
        for e in elems:
            arrays = by_type.setdefault(CALL_TYPE3[e.fmi3_type], [])
            if e.fmi3_vr not in arrays:
                arrays.append(e.fmi3_vr)
        self.groups = [_Group(unit, t, arrays, direction) for t, arrays in by_type.items()]
        group_of = {t: g for g, t in zip(self.groups, by_type, strict=True)}
        take: dict[str, list[int]] = {t: [] for t in by_type}
        put: dict[str, list[int]] = {t: [] for t in by_type}
        for i, e in enumerate(elems):
            t = CALL_TYPE3[e.fmi3_type]
            g = group_of[t]
            take[t].append(g.offsets[e.fmi3_vr] + e.element)
            put[t].append(i)
        for t, g in group_of.items():
            g.take, g.put = np.array(take[t], dtype=np.intp), np.array(put[t], dtype=np.intp)
        single = self.groups[0] if len(self.groups) == 1 else None
        self.identity = (single is not None and not self.is_text
                         and single.n_values == self.n
                         and bool((single.take == np.arange(self.n)).all())
                         and single.full.dtype == VALUE_DTYPES[kind])
        if self.identity:
            self.values = single.full
            if direction == "in":  # the unit's held values of these arrays are this buffer
                for vr in single.arrays:  # (so a set made from C keeps them up to date)
                    view = single.full[single.offsets[vr]:single.offsets[vr]
                                       + len(unit.arrays[vr])]
                    view[:] = unit.held(vr)
                    unit._held[vr] = view
        elif self.is_text:
            empty = "" if self.is_string else b""
            self.values = np.empty(self.n, dtype=object)
            self.values[:] = [start_value(e) or empty for e in elems]
        else:
            self.values = np.zeros(self.n, dtype=VALUE_DTYPES[kind])
        self.fname = self.groups[0].fname if self.groups else f"fmi3Get{kind}"
        self._log = unit.fmu_log

    def _call(self, g: _Group, clock: str) -> None:
        unit = self.unit
        mark = self._log.count
        t = _time.perf_counter()
        status = g.fn(*g.args)
        setattr(unit.stats, clock, getattr(unit.stats, clock) + _time.perf_counter() - t)
        if status:
            unit.check_status(g.fname, status, mark)

    def get(self) -> None:
        """Read the arrays and take the port's elements into :attr:`values`."""
        for g in self.groups:
            self._call(g, "get")
            if self.is_text:
                k = g.n_values
                if self.is_string:
                    raw = [b.decode("utf-8", "replace") if b else "" for b in g.buf[:k]]
                else:  # copies: the FMU owns its bytes only until its next call
                    raw = [binary_value(self.unit.name, self.names[i], g.buf[p], g.sizes[p])
                           if g.sizes[p] else b"" for i, p in zip(g.put, g.take, strict=True)]
                    for i, x in zip(g.put, raw, strict=True):
                        self.values[i] = x
                    continue
                for i, p in zip(g.put, g.take, strict=True):
                    self.values[i] = raw[p]
            elif not self.identity:
                self.values[g.put] = g.full[g.take]

    def set(self) -> None:
        """Write the port's elements; the other elements of their arrays as last set."""
        unit = self.unit
        for g in self.groups:
            if self.is_text:
                flat = [x for vr in g.arrays for x in unit.held(vr)]
                for i, p in zip(g.put, g.take, strict=True):
                    flat[p] = self.values[i]
                if self.is_string:
                    for j, x in enumerate(flat):
                        g.buf[j] = str(x).encode("utf-8")
                else:  # pointers into bytes objects the master holds (kept until the next)
                    for j, x in enumerate(flat):
                        g.sizes[j] = len(x)
                        g.buf[j] = ctypes.cast(x, fmi3Binary)
                    g.keep = flat
                parts = iter(flat)
                for vr in g.arrays:
                    held = unit.held(vr)
                    held[:] = [next(parts) for _ in range(len(held))]
            else:
                if not self.identity:  # the other elements as last set, then the port's
                    for vr in g.arrays:
                        held = unit.held(vr)
                        g.full[g.offsets[vr]:g.offsets[vr] + len(held)] = held
                    g.full[g.take] = self.values[g.put]
                    for vr in g.arrays:  # (an identity port's buffer is the held values)
                        held = unit.held(vr)
                        held[:] = g.full[g.offsets[vr]:g.offsets[vr] + len(held)]
            self._call(g, "set")


def open_unit(name: str, path, role: str = "") -> Unit:
    """The unit of FMU ``path``: a :class:`Unit3` for an FMI 3.0 FMU, else a :class:`Unit`."""
    md = load_description(Path(path), name)
    cls = Unit3 if md.fmiVersion.startswith("3.") else Unit
    return cls(name, path, role, md)
