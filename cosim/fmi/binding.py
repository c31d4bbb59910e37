"""The C functions of a loaded FMU binary, for the calls the master makes every step.

FMPy's Python wrappers (``FMU2Slave.fmi2DoStep`` ...) log and check every call, about 2.4 us
each. :class:`~cosim.fmi.unit.Unit` makes its life-cycle calls through them (they raise on
Discard, Error and Fatal), but calls fmi2DoStep, fmi2Get/Set* and the status queries through
:meth:`Binding.function`, which returns the status for the caller to check. That is one
function of the binary the unit instantiated, through public APIs only:

1. the binary opened again as a ``ctypes.PyDLL`` by its path (the system's loader hands back
   the library FMPy loaded, not a second copy): the GIL stays held during the call (an
   in-process Python FMU takes it at once instead of waiting for it; the master calls FMUs
   from one thread only, so holding it blocks nothing), and without per-argument conversion
   when the caller passes ready ctypes objects; the argument types of the calls made with
   Python numbers are the standard's signatures (:data:`SIGNATURES`);
2. if the binary does not export the function: FMPy's public Python wrapper, its
   ``FMICallException`` turned back into the status.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2String

if TYPE_CHECKING:
    from fmpy.fmi2 import FMU2Slave

#: type of an fmi2Get/fmi2Set call -> ctypes type of its values
C_TYPES = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean,
           "String": fmi2String}

_P = ctypes.c_void_p
#: argument types (the FMI standards' signatures) of the functions called with Python numbers
SIGNATURES: dict[str, tuple[Any, ...]] = {
    "fmi2DoStep": (_P, ctypes.c_double, ctypes.c_double, ctypes.c_int),
    "fmi2GetBooleanStatus": (_P, ctypes.c_int, ctypes.POINTER(ctypes.c_int)),
    "fmi2GetRealStatus": (_P, ctypes.c_int, ctypes.POINTER(ctypes.c_double)),
    "fmi3DoStep": (_P, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                   ctypes.POINTER(ctypes.c_bool), ctypes.POINTER(ctypes.c_bool),
                   ctypes.POINTER(ctypes.c_bool), ctypes.POINTER(ctypes.c_double)),
}


class Binding:
    """The functions of the binary an FMPy instance loaded (no FMI call here).

    Parameters
    ----------
    fmu : FMU2Slave or FMU3Slave
        The FMPy instance whose library is loaded.
    library : Path
        That library's file (:func:`cosim.fmi.binary_check.binary_path`).
    """

    def __init__(self, fmu: FMU2Slave, library: Path) -> None:
        self.fmu = fmu
        self._pydll = ctypes.PyDLL(str(library))

    def function(self, fname: str, convert: bool = False) -> Callable[..., int]:
        """``fname`` of the binary: call it with the component first; it returns the
        FMI status unchecked.

        Without ``convert`` the arguments must be ready ctypes objects (``c_void_p``
        component, ``c_size_t`` counts, ctypes arrays) or ``byref``s; with it the standard's
        argument types (:data:`SIGNATURES`) convert Python numbers (as for fmi2DoStep's
        times).
        """
        try:
            fn = self._pydll[fname]
        except AttributeError:  # not exported: FMPy's way below says so
            return self._fmpy_function(fname)
        fn.restype = ctypes.c_int
        if convert:
            if fname not in SIGNATURES:
                raise KeyError(f"{fname}: no argument types known to convert Python values")
            fn.argtypes = SIGNATURES[fname]
        return fn

    def _fmpy_function(self, fname: str) -> Callable[..., int]:
        """FMPy's public Python wrapper of ``fname``, returning the status instead of
        raising."""
        wrapped = getattr(self.fmu, fname)

        def call(*args) -> int:
            try:
                return wrapped(*args)
            except FMICallException as exc:
                return exc.status

        return call
