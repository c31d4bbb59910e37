"""The exchange buffers of a unit: value references of one FMI call type with a preallocated
ctypes buffer, moved by one fmi2Get/fmi2Set call without Python-level allocation.

Every variable the master exchanges goes into a buffer of one *kind* (:func:`value_kind`):
``Real``, ``Integer`` (Integers and Enumerations), ``Boolean``, ``String``, and for FMI 3.0
units also ``UInt64`` (held as uint64: its values above 2^63 fit no int64) and ``Binary``
(bytes). :data:`VALUE_DTYPES` is the NumPy type an FMI 3.0 unit's buffer of each kind holds
(an FMI 2.0 port's values are its fmi2 call's own C type: float64, int32, int32, str).
"""

from __future__ import annotations

import ctypes
import time as _time
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.fmi.binding import C_TYPES
from quadcosim.cosim.fmi.fmu_file import CALL_KIND, start_value

if TYPE_CHECKING:
    from quadcosim.cosim.fmi.unit import Unit

#: the kinds of exchange buffers, in the order the master makes them
KINDS = ("Real", "Integer", "UInt64", "Boolean", "String", "Binary")
#: kind -> NumPy type of the values an FMI 3.0 buffer of that kind holds (every value of
#: every FMI 3.0 type of the kind exactly: Float32 as float64, Int8 .. Int64 and
#: Enumeration as int64)
VALUE_DTYPES = {"Real": np.dtype(np.float64), "Integer": np.dtype(np.int64),
                "UInt64": np.dtype(np.uint64), "Boolean": np.dtype(np.bool_),
                "String": np.dtype(object), "Binary": np.dtype(object)}


def value_kind(v: Any) -> str | None:
    """The kind of exchange buffer of variable ``v`` (an FMI 2.0 ``ScalarVariable`` or an
    FMI 3.0 element, :class:`cosim.fmi.fmi3_view.Element`); None for a type the master does
    not exchange."""
    if getattr(v, "fmi3_type", None) == "UInt64":
        return "UInt64"
    return CALL_KIND.get(v.type)


class Port:
    """Value references of one FMI call type of a unit with a preallocated ctypes buffer.

    ``kind`` is the type of the fmi2Get/fmi2Set call: ``"Real"``, ``"Integer"`` (Integer and
    Enumeration variables), ``"Boolean"`` or ``"String"``. ``values`` is a numpy view of the
    buffer: writing it and calling :meth:`set` (or calling :meth:`get` and reading it) moves
    data without Python-level allocation. For Strings ``values`` is an object array of
    ``str``, converted from and to UTF-8 at each call (the FMU owns the strings it returns
    only until its next call). The unit must be instantiated.
    """

    def __init__(self, unit: Unit, kind: str, names: list[str], direction: str) -> None:
        self.unit, self.kind, self.names, self.direction = unit, kind, names, direction
        n = len(names)
        self.n = n
        self.vr = (ctypes.c_uint * n)(*(unit.variables[nm].valueReference for nm in names))
        self.buf = (C_TYPES[kind] * max(n, 1))()
        self.is_string = kind == "String"
        if self.is_string:
            self.values = np.array([start_value(unit.variables[nm]) or "" for nm in names],
                                   dtype=object)
        else:
            self.values = np.ctypeslib.as_array(self.buf)[:n]
        self.fname = f"fmi2{'Get' if direction == 'out' else 'Set'}{kind}"
        self._log = unit.fmu_log
        # ready ctypes arguments: no conversion per call (see cosim.fmi.binding)
        self._fn = unit.binding.function(self.fname)
        self._args = (ctypes.c_void_p(unit.component), self.vr, ctypes.c_size_t(n), self.buf)

    def get(self) -> None:
        """Read the variables into :attr:`values` (``fmi2Get<kind>``)."""
        unit = self.unit
        mark = self._log.count
        t = _time.perf_counter()
        status = self._fn(*self._args)
        unit.stats.get += _time.perf_counter() - t
        if status:
            unit.check_status(self.fname, status, mark)
        if self.is_string:
            self.values[:] = [b.decode("utf-8", "replace") if b else ""
                              for b in self.buf[:self.n]]

    def set(self) -> None:
        """Write :attr:`values` to the variables (``fmi2Set<kind>``)."""
        unit = self.unit
        if self.is_string:  # the buffer keeps the encoded strings alive during the call
            self.buf[:self.n] = [str(x).encode("utf-8") for x in self.values]
        mark = self._log.count
        t = _time.perf_counter()
        status = self._fn(*self._args)
        unit.stats.set += _time.perf_counter() - t
        if status:
            unit.check_status(self.fname, status, mark)
