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
  connection, an event, a start value) writes the others unchanged;
* FMU state: ``fmi3GetFMUState``/``fmi3SetFMUState``/``fmi3FreeFMUState``.

:class:`Port3` is the exchange buffer of one call type (see :class:`cosim.fmi.port.Port`).
"""

from __future__ import annotations

import ctypes
import time as _time
from collections.abc import Sequence
from typing import Any

import numpy as np
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

from cosim.errors import ConfigError, FmuCallError
from cosim.fmi.binding import Binding
from cosim.fmi.fmi3_view import Element
from cosim.fmi.fmu_file import extract_cached, start_value
from cosim.fmi.unit import Unit

#: FMI 3.0 type -> ctypes type of its values
C_TYPES3 = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Int64": ctypes.c_int64,
            "Boolean": ctypes.c_bool, "String": ctypes.c_char_p}
#: the FMI 2.0 names the master's generic code calls -> FMI 3.0's
_NAMES = {"fmi2Terminate": "fmi3Terminate", "fmi2GetFMUstate": "fmi3GetFMUState",
          "fmi2SetFMUstate": "fmi3SetFMUState", "fmi2FreeFMUstate": "fmi3FreeFMUState",
          "fmi2Reset": "fmi3Reset"}


class Unit3(Unit):
    """An FMI 3.0 co-simulation FMU in the co-simulation (see the module docstring)."""

    fmi_version = "3.0"

    def __init__(self, name: str, path, role: str = "") -> None:
        super().__init__(name, path, role)
        self.arrays: dict[int, list[Element]] = self.md.arrays
        #: array value reference -> the values last set (start values until then)
        self._held: dict[int, np.ndarray] = {}
        self._experiment = (0.0, None, None)
        self._log_message = None
        self._step_out = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
        self._step_refs = tuple(ctypes.byref(x) for x in self._step_out)

    # ---------------------------------------------------------------- life cycle
    def call(self, fname: str, *args) -> int:
        return super().call(_NAMES.get(fname, fname), *args)

    def instantiate(self) -> None:
        """Load the binary and create the instance (``fmi3InstantiateCoSimulation``)."""
        unzip = extract_cached(self.path, self.sha256)
        fmu_log = self.fmu_log

        def on_message(env, status, category, message) -> None:
            fmu_log.on_log(int(status), category, message)

        self._log_message = on_message
        try:
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=str(unzip),
                                 modelIdentifier=self.model_identifier, instanceName=self.name)
            self.fmu.instantiate(loggingOn=True, logMessage=on_message)
        except Exception as exc:
            self.fmu = None
            raise FmuCallError(self.name, "fmi3InstantiateCoSimulation", None, -1,
                               f"{exc} {self.last_error()}".strip()) from None
        self.component = self.fmu.component
        self.binding = Binding(self.fmu)
        self._do_step = self.binding.function("fmi3DoStep", convert=True)
        self.state = "instantiated"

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

    def exit_initialization_mode(self) -> None:
        """``fmi3ExitInitializationMode``."""
        self.call("fmi3ExitInitializationMode")
        self.state = "stepping"

    def do_step(self, t: float, h: float) -> None:
        """``fmi3DoStep(t, h)``; the time spent is added to :attr:`stats`."""
        self.time = t
        fmu_log = self.fmu_log
        mark, errors = fmu_log.count, fmu_log.errors
        t_wall = _time.perf_counter()
        status = self._do_step(self.component, t, h, True, *self._step_refs)
        self.stats.do_step += _time.perf_counter() - t_wall
        event, terminate, early, last = self._step_out
        if terminate.value and status <= 2 and fmu_log.errors == errors:
            self.terminated = True
            self.last_successful_time = self.time = float(last.value)
            return
        if status:
            self.check_status("fmi3DoStep", status, mark)
        if event.value or early.value:
            raise FmuCallError(self.name, "fmi3DoStep", t, 3,
                               "the FMU asked for event handling or returned early, which "
                               "the master neither supports nor allowed")
        self.time = t + h

    def step_status(self, t: float, h: float, status: int, mark: int, errors: int) -> bool:
        self.check_status("fmi3DoStep", status, mark)
        return False

    # ---------------------------------------------------------------- values
    def port(self, kind: str, names: list[str], direction: str) -> Port3:
        return Port3(self, kind, names, direction)

    def held(self, vr: int) -> np.ndarray:
        """The values last set of array ``vr`` (its start values before any)."""
        arr = self._held.get(vr)
        if arr is None:
            elems = self.arrays[vr]
            kind = elems[0].fmi3_type
            values = [start_value(e) for e in elems]
            if kind == "String":
                arr = np.array([x or "" for x in values], dtype=object)
            else:
                arr = np.array([x or 0 for x in values], dtype=np.dtype(C_TYPES3[kind]))
            self._held[vr] = arr
        return arr

    def _array_call(self, get: bool, fmi3_type: str, vrs: list[int], buf) -> None:
        n = sum(len(self.arrays[vr]) for vr in vrs)
        fname = f"fmi3{'Get' if get else 'Set'}{fmi3_type}"
        self.call(fname, (ctypes.c_uint32 * len(vrs))(*vrs), len(vrs), buf, n)

    def set_values(self, kind: str, vrs: list[int], values: list) -> None:
        """Set elements (their element value references): each array they belong to is
        written whole, its other elements as last set."""
        if not vrs:
            return
        elems = [self.md.modelVariables[vr] for vr in vrs]
        touched: dict[int, None] = {}
        for e, x in zip(elems, values, strict=True):
            self.held(e.fmi3_vr)[e.element] = x
            touched[e.fmi3_vr] = None
        for vr in touched:
            self._write(vr)

    def _write(self, vr: int) -> None:
        arr = self.held(vr)
        kind = self.arrays[vr][0].fmi3_type
        if kind == "String":
            buf = (ctypes.c_char_p * len(arr))(*(str(x).encode("utf-8") for x in arr))
        else:
            buf = (C_TYPES3[kind] * len(arr))(*arr.tolist())
        self._array_call(False, kind, [vr], buf)

    def get_values(self, kind: str, vrs: list[int]) -> list:
        """Get elements (their element value references)."""
        out = []
        for vr in vrs:
            e = self.md.modelVariables[vr]
            fmi3_type = e.fmi3_type
            buf = (C_TYPES3[fmi3_type] * e.size)()
            self._array_call(True, fmi3_type, [e.fmi3_vr], buf)
            x = buf[e.element]
            out.append(x.decode("utf-8", "replace") if fmi3_type == "String" and x else
                       ("" if fmi3_type == "String" else x))
        return out


class Port3:
    """Elements of one call type of an FMI 3.0 unit with a preallocated buffer.

    The call reads or writes whole arrays (the arrays the elements belong to, in the order
    they first appear); ``values`` holds the port's elements in the order of ``names``, a
    view of the call buffer when the names are exactly those arrays' elements in order.
    """

    def __init__(self, unit: Unit3, kind: str, names: Sequence[str], direction: str) -> None:
        self.unit, self.kind, self.names, self.direction = unit, kind, list(names), direction
        elems: list[Any] = [unit.variables[nm] for nm in names]
        types = {e.fmi3_type for e in elems}
        if len(types) > 1:
            raise ConfigError(f"unit '{unit.name}': one exchange of {kind} variables mixes the "
                              f"FMI 3.0 types {', '.join(sorted(types))}")
        self.fmi3_type = types.pop() if types else {"Real": "Float64", "Integer": "Int64",
                                                    "Boolean": "Boolean",
                                                    "String": "String"}[kind]
        self.is_string = self.fmi3_type == "String"
        self.arrays = list(dict.fromkeys(e.fmi3_vr for e in elems))
        offsets, k = {}, 0
        for vr in self.arrays:
            offsets[vr] = k
            k += len(unit.arrays[vr])
        self.n = len(names)
        self.n_values = k
        ctype = C_TYPES3[self.fmi3_type]
        self.buf = (ctype * max(k, 1))()
        self.vr = (ctypes.c_uint32 * max(len(self.arrays), 1))(*self.arrays)
        self._pos = np.array([offsets[e.fmi3_vr] + e.element for e in elems], dtype=np.intp)
        self._offsets = offsets
        self.identity = self.n == k and bool((self._pos == np.arange(k)).all())
        if self.is_string:
            self.values = np.array([start_value(e) or "" for e in elems], dtype=object)
        else:
            full = np.ctypeslib.as_array(self.buf)[:k] if k else np.zeros(0)
            self.values = full if self.identity else full[self._pos].copy()
            self._full = full
        self.fname = f"fmi3{'Get' if direction == 'out' else 'Set'}{self.fmi3_type}"
        self._log = unit.fmu_log
        self._fn = unit.binding.function(self.fname)
        self._args = (ctypes.c_void_p(unit.component), self.vr, ctypes.c_size_t(len(self.arrays)),
                      self.buf, ctypes.c_size_t(k))

    def get(self) -> None:
        """Read the arrays and take the port's elements into :attr:`values`."""
        unit = self.unit
        mark = self._log.count
        t = _time.perf_counter()
        status = self._fn(*self._args)
        unit.stats.get += _time.perf_counter() - t
        if status:
            unit.check_status(self.fname, status, mark)
        if self.is_string:
            raw = [b.decode("utf-8", "replace") if b else "" for b in self.buf[:self.n_values]]
            self.values[:] = [raw[p] for p in self._pos]
        elif not self.identity:
            self.values[:] = self._full[self._pos]

    def set(self) -> None:
        """Write the port's elements; the other elements of their arrays as last set."""
        unit = self.unit
        if self.is_string:
            text = [list(unit.held(vr)) for vr in self.arrays]
            flat = [x for part in text for x in part]
            for p, x in zip(self._pos, self.values, strict=True):
                flat[p] = x
            for j, x in enumerate(flat):
                self.buf[j] = str(x).encode("utf-8")
            parts = iter(flat)
            for vr in self.arrays:
                held = unit.held(vr)
                held[:] = [next(parts) for _ in range(len(held))]
        else:
            if not self.identity:  # the other elements as last set, then the port's
                for vr in self.arrays:
                    held = unit.held(vr)
                    self._full[self._offsets[vr]:self._offsets[vr] + len(held)] = held
                self._full[self._pos] = self.values
            for vr in self.arrays:
                held = unit.held(vr)
                held[:] = self._full[self._offsets[vr]:self._offsets[vr] + len(held)]
        mark = self._log.count
        t = _time.perf_counter()
        status = self._fn(*self._args)
        unit.stats.set += _time.perf_counter() - t
        if status:
            unit.check_status(self.fname, status, mark)


def open_unit(name: str, path, role: str = "") -> Unit:
    """The unit of FMU ``path``: a :class:`Unit3` for an FMI 3.0 FMU, else a :class:`Unit`."""
    unit = Unit(name, path, role)
    if unit.md.fmiVersion.startswith("3."):
        unit = Unit3(name, path, role)
    return unit
