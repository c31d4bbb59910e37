"""The exchange engine: a communication step's FMI calls made from C, in one call.

Per step the master makes, for the trot, two fmi2DoStep calls, about seven fmi2Get/fmi2Set
calls, two finiteness checks and the copies of connected outputs into input buffers. Made from
Python, each costs a ctypes crossing and a few Python calls (together ~15 us per step on a
2-core VM, more than all our get/set work). The engine makes the same calls, in the same
order, on the same buffers, from a small C loop (``engine.c``, which ``setup.py`` compiles
into the package as the plain library ``_qcengine<EXT_SUFFIX>``: :mod:`cosim.native`):

* the coupling scheme says what one step does (:meth:`Scheme.advance_actions`,
  :meth:`Scheme.exchange_actions`: ``("step" | "get" | "set", unit)``); the engine turns that
  into a program of operations once, at initialization;
* the program stops at the first call that does not return fmi2OK (or at a non-finite Real
  output); Python then handles that status exactly as the master's own per-call path does
  (a Warning is logged and counted, a termination request noted, anything else raises the
  same :class:`~cosim.errors.FmuCallError`) and resumes after it;
* the wall time of each call is accumulated per unit and added to the units' call statistics
  at the end of a run (:meth:`Engine.flush_stats`).

Results are bit-identical with and without it (``tests/cosim/master/test_engine.py``). FMI
3.0 units are stepped by it too (``fmi3DoStep`` with its output flags, one ``fmi3Get*``/
``fmi3Set*`` of whole arrays per port). Its copies convert integers and booleans between the
buffers' C types (int32, int64, uint64, bool) and check that each value fits its input's type,
as the Python path's :class:`~cosim.master.exchange.RangeCheck` does: a value out of range
stops the program and Python raises that check's error. It is off for String and Binary
connections, algebraic loops (their sweeps iterate in Python), FMI 3.0 ports that need Python
(several FMI 3.0 call types, elements in another order, or a C type other than the port's:
Float32, Int8 .. UInt32), FMU functions the binding could only reach through FMPy's wrappers,
and with ``QUADCOSIM_ENGINE=0``.

The library is never compiled at run time: a missing one is an error naming the file and how to
build it (``pip install -e .``), and so is one whose interface (``qc_engine_interface()``: the
layout of ``Op`` and of fmi3DoStep's flags, the operation, status and type codes) differs from
:data:`INTERFACE`, or that was built from another ``engine.c`` than the one beside this module.
:func:`build_library` compiles ``engine.c`` with ``$CC`` and any flags (sanitizer builds), and
``QUADCOSIM_ENGINE_LIBRARY=PATH`` makes the master load such a build instead.
"""

from __future__ import annotations

import ctypes
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim import native
from quadcosim.cosim.errors import CosimError
from quadcosim.cosim.fmi.fmu_log import FmuLog
from quadcosim.cosim.fmi.unit3 import _StepFlags
from quadcosim.cosim.master import blocks
from quadcosim.cosim.master.exchange import non_finite_outputs

if TYPE_CHECKING:
    from quadcosim.cosim.fmi.unit import Unit

log = logging.getLogger(__name__)

#: environment variable: "0" runs every step through the master's Python path
ENGINE_ENV = "QUADCOSIM_ENGINE"
#: environment variable: a library built by :func:`build_library` to load instead
LIBRARY_ENV = "QUADCOSIM_ENGINE_LIBRARY"
SOURCE = Path(__file__).with_name("engine.c")
#: the library's name beside this module, without EXT_SUFFIX (setup.py builds it)
LIBRARY_STEM = "_qcengine"
#: engine.c's QC_ENGINE_API_VERSION
API_VERSION = 2

OP_STEP, OP_CALL, OP_FINITE, OP_GATHER, OP_STEP3, OP_CALL3 = range(6)
#: engine.c's status of an fmi3DoStep that returned OK with a flag raised
FLAGS_RAISED = -2
#: engine.c's status of a copied value its destination's C type cannot hold
OUT_OF_RANGE = -3
#: buffer dtype -> engine.c's code of its C type in copies
TYPE_CODES = {np.dtype(np.float64): 0, np.dtype(np.int32): 1, np.dtype(np.int64): 2,
              np.dtype(np.uint64): 3, np.dtype(np.bool_): 4}
#: clock slots per unit: fmi2DoStep, fmi2Get*, fmi2Set*
CLOCKS = ("do_step", "get", "set")


class Op(ctypes.Structure):
    """One operation (``engine.c``'s ``Op``)."""

    _fields_ = [("kind", ctypes.c_long), ("clock", ctypes.c_long), ("fn", ctypes.c_void_p),
                ("comp", ctypes.c_void_p), ("vr", ctypes.c_void_p), ("n", ctypes.c_size_t),
                ("buf", ctypes.c_void_p), ("src", ctypes.c_void_p),
                ("src_idx", ctypes.c_void_p), ("dst_idx", ctypes.c_void_p),
                ("dst_type", ctypes.c_long), ("src_type", ctypes.c_long),
                ("n_values", ctypes.c_size_t)]


def _layout(*structs: type[ctypes.Structure]) -> list[int]:
    """sizeof and member offsets of each of ``structs``."""
    out: list[int] = []
    for struct in structs:
        out.append(ctypes.sizeof(struct))
        out.extend(getattr(struct, name).offset for name, _ in struct._fields_)
    return out


def declared_interface() -> list[int]:
    """What ``qc_engine_interface()`` must report: :data:`API_VERSION`, sizeof and member
    offsets of :class:`Op` and of fmi3DoStep's flags, the operation codes, the two statuses and
    :data:`TYPE_CODES`, then the layout of qc_steps' structures and its phase and return codes
    (:mod:`cosim.master.blocks`), in engine.c's order."""
    return [API_VERSION, *_layout(Op, _StepFlags), OP_STEP, OP_CALL, OP_FINITE, OP_GATHER,
            OP_STEP3, OP_CALL3, FLAGS_RAISED, OUT_OF_RANGE, *sorted(TYPE_CODES.values()),
            *_layout(blocks.RowSource, blocks.Bound, blocks.Block), *blocks.PHASES,
            *blocks.REASONS]


def load_library(path: Path) -> ctypes.CDLL:
    """Load an engine library and check it against this module (:func:`declared_interface`,
    and the digest of :data:`SOURCE`).

    Raises
    ------
    cosim.native.NativeLibraryError
        If it cannot be loaded, reports another interface, or was built from another engine.c.
    """
    try:
        # keeps the GIL, as the master's own FMI calls do; called with ready ctypes arguments
        # and Python ints (C int), so no argument types are set
        dll = ctypes.PyDLL(str(path))
        interface = dll.qc_engine_interface
    except (OSError, AttributeError) as exc:
        raise native.NativeLibraryError(f"the exchange engine {path} cannot be loaded: {exc}; "
                                        f"{native.REBUILD}") from exc
    interface.restype, interface.argtypes = ctypes.POINTER(ctypes.c_long), [
        ctypes.POINTER(ctypes.c_size_t)]
    n = ctypes.c_size_t(0)
    table = interface(ctypes.byref(n))
    reported, declared = [table[i] for i in range(n.value)], declared_interface()
    if reported != declared:
        raise native.NativeLibraryError(
            f"the exchange engine {path} reports the interface {reported}; engine.py is written "
            f"for {declared} (API version, Op and StepFlags layout, codes); {native.REBUILD}")
    native.check_source_digest(dll, "qc_engine_source_digest", Path(path), [SOURCE])
    dll.qc_run.restype = ctypes.c_int
    dll.qc_steps.restype = ctypes.c_int
    return dll


def build_library(out: Path, extra_flags: Sequence[str] = (), cc: str | None = None) -> Path:
    """Compile :data:`SOURCE` into the shared library ``out`` with setup.py's flags, then
    ``extra_flags`` (e.g. ``("-fsanitize=address,undefined", "-g")``), by ``cc`` or ``$CC``:
    for sanitized builds; load it with :func:`load_library` or ``QUADCOSIM_ENGINE_LIBRARY``."""
    return native.build_library([SOURCE], out, extra_flags, cc)


_library: ctypes.CDLL | None = None


def library() -> ctypes.CDLL:
    """The engine library ``setup.py`` built beside this module (or ``$QUADCOSIM_ENGINE_LIBRARY``),
    loaded and checked once (:func:`load_library`).

    Raises
    ------
    cosim.native.NativeLibraryError
        If it is missing or is not the one engine.py and engine.c describe.
    """
    global _library
    if _library is None:
        chosen = os.environ.get(LIBRARY_ENV)
        _library = load_library(Path(chosen) if chosen else
                                native.library_path(SOURCE.parent, LIBRARY_STEM))
    return _library


def _address(fn: Any) -> int | None:
    """The C address of a ctypes function (None for a Python wrapper)."""
    if not isinstance(fn, ctypes._CFuncPtr):
        return None
    return ctypes.cast(fn, ctypes.c_void_p).value


class Program:
    """The operations of one list of actions, and what each means to Python.

    ``meta[k]`` is ``(kind, unit, port, stepped)`` (for a copy, ``port`` is its range check
    and source buffer): ``stepped`` tells whether the unit's fmi2DoStep comes earlier in the
    program (its time is then t + h)."""

    def __init__(self, ops: list[Op], meta: list[tuple], keep: list) -> None:
        self.ops = (Op * max(1, len(ops)))(*ops)
        self.n = len(ops)
        self.meta = meta
        self._keep = keep  # buffers and index arrays the operations point into


class Engine:
    """Runs a master's step and exchange through :func:`library`.

    Build it with :meth:`for_master` (None when the engine cannot run that master)."""

    #: buffer dtype -> engine.c's code of its C type (:data:`TYPE_CODES`)
    type_codes = TYPE_CODES

    def __init__(self, master: Any, lib: ctypes.CDLL, advance: Program, exchange: Program,
                 units: list[Unit]) -> None:
        self.master, self.library, self._run = master, lib, lib.qc_run
        self._advance, self._exchange = advance, exchange
        self.units = units
        self.times = (ctypes.c_double * (len(CLOCKS) * len(units)))()
        self._status = ctypes.c_int(0)
        self._status_ref = ctypes.byref(self._status)
        self._th = (ctypes.c_double * 2)()
        self._logs = [u.fmu_log for u in units]
        self._marks: list[tuple[int, int]] = []
        self._seen = -1

    # ------------------------------------------------------------------ building
    @classmethod
    def for_master(cls, master: Any) -> Engine | None:
        """The engine for ``master`` (ports made, scheme set), or None: why is logged."""
        if os.environ.get(ENGINE_ENV, "1").strip() == "0":
            return None
        advance = master.scheme.advance_actions()
        exchange = master.scheme.exchange_actions()
        if exchange is None:
            log.debug("exchange engine off: algebraic loops are swept in Python")
            return None
        units = list(master.units.values())
        lib = library()
        slot = {u.name: i for i, u in enumerate(units)}
        try:
            programs = [cls._compile(master, actions, slot) for actions in (advance, exchange)]
        except ValueError as exc:
            log.debug("exchange engine off: %s", exc)
            return None
        return cls(master, lib, *programs, units)

    @staticmethod
    def _compile(master: Any, actions: list[tuple[str, Unit]], slot: dict[str, int]) -> Program:
        ops: list[Op] = []
        meta: list[tuple] = []
        keep: list = []
        stepped: set[str] = set()

        def call(u: Unit, port: Any, clock: int) -> None:
            slot_clock = len(CLOCKS) * slot[u.name] + clock
            if u.fmi_version != "2.0":  # one fmi3Get*/fmi3Set* of whole arrays
                if not port.identity or len(port.groups) != 1:
                    raise ValueError(f"unit {u.name!r}: {port.fname} needs Python (several "
                                     "FMI 3.0 types, or elements in another order)")
                g = port.groups[0]
                fn = _address(g.fn)
                if fn is None:
                    raise ValueError(f"unit {u.name!r}: {g.fname} cannot be called from C")
                ops.append(Op(OP_CALL3, slot_clock, fn, u.component, ctypes.addressof(g.vr),
                              len(g.arrays), ctypes.addressof(g.buf), n_values=g.n_values))
                meta.append(("call", u, port, u.name in stepped))
                return
            fn = _address(port._fn)
            if fn is None or port.is_string:
                raise ValueError(f"unit {u.name!r}: {port.fname} cannot be called from C")
            ops.append(Op(OP_CALL, slot_clock, fn, u.component,
                          ctypes.addressof(port.vr), port.n, ctypes.addressof(port.buf)))
            meta.append(("call", u, port, u.name in stepped))

        for verb, u in actions:
            if verb == "step":
                fn = _address(u._do_step)
                if fn is None:
                    raise ValueError(f"unit {u.name!r}: its doStep cannot be called from C")
                if u.fmi_version == "2.0":
                    ops.append(Op(OP_STEP, len(CLOCKS) * slot[u.name], fn, u.component))
                else:
                    ops.append(Op(OP_STEP3, len(CLOCKS) * slot[u.name], fn, u.component,
                                  buf=u.step_flags()))
                meta.append(("step", u, None, False))
                stepped.add(u.name)
            elif verb == "get":
                for kind, port in master.out_ports[u.name].items():
                    call(u, port, 1)
                    if kind == "Real":
                        ops.append(Op(OP_FINITE, -1, None, None, None, port.n,
                                      port.values.ctypes.data))
                        meta.append(("finite", u, port, u.name in stepped))
            elif verb == "set":
                gathers, ports = master._gathers[u.name]
                for src, src_idx, dst, dst_idx, check in gathers:
                    st, dt = TYPE_CODES.get(src.dtype), TYPE_CODES.get(dst.dtype)
                    if st is None or dt is None or (st == 0) != (dt == 0):
                        raise ValueError(f"unit {u.name!r}: a connection of {src.dtype} into "
                                         f"{dst.dtype}")
                    idx = np.ascontiguousarray(src_idx, dtype=np.intp)
                    didx = None if dst_idx is None else np.ascontiguousarray(dst_idx,
                                                                             dtype=np.intp)
                    keep += [idx, didx]
                    ops.append(Op(OP_GATHER, -1, None, None, None, len(idx), dst.ctypes.data,
                                  src.ctypes.data, idx.ctypes.data,
                                  None if didx is None else didx.ctypes.data, dt, st))
                    meta.append(("gather", u, (check, src), u.name in stepped))
                for port in ports:
                    call(u, port, 2)
            else:
                raise ValueError(f"unknown action {verb!r}")
        return Program(ops, meta, keep)

    # ------------------------------------------------------------------ running
    def advance(self, t: float, h: float) -> None:
        """The scheme's step from ``t`` by ``h`` (outputs at t + h read)."""
        self._execute(self._advance, t, h)

    def exchange(self) -> None:
        """The scheme's exchange at the current communication point."""
        self._execute(self._exchange, 0.0, 0.0)

    def _execute(self, program: Program, t: float, h: float) -> None:
        th = self._th
        th[0], th[1] = t, h
        self.take_marks()
        k = self._run(program.ops, 0, program.n, th, self.times, self._status_ref)
        if k >= 0:
            self._take_over(program, k, t, h)

    def take_marks(self) -> int:
        """The marks of check_status: the units' log counts before the calls that follow
        (taken again only when an FMU logged since); returns the messages logged so far."""
        if FmuLog.total != self._seen:
            self._marks = [(lg.count, lg.errors) for lg in self._logs]
            self._seen = FmuLog.total
        return self._seen

    def resume(self, which: str, k: int, status: int, t: float, h: float) -> None:
        """Go on with the ``which`` program (``"advance"`` or ``"exchange"``) of a step
        (t, h) at its operation ``k``, which returned ``status`` in :mod:`cosim.master.blocks`'
        C loop: as :meth:`advance` or :meth:`exchange` would have from there (raises or
        returns)."""
        th = self._th
        th[0], th[1] = t, h
        self._status.value = status
        self._take_over(self._advance if which == "advance" else self._exchange, k, t, h)

    def _take_over(self, program: Program, k: int, t: float, h: float) -> None:
        """Python's handling of operation ``k``'s status, then the rest of ``program``."""
        run, ops, n, times, status = self._run, program.ops, program.n, self.times, \
            self._status_ref
        while k >= 0:
            self._handle(program.meta[k], self._status.value, t, h, self._marks)
            k = run(ops, k + 1, n, self._th, times, status)

    def _handle(self, meta: tuple, status: int, t: float, h: float,
                marks: list[tuple[int, int]]) -> None:
        """What the master's Python path does with ``status`` (raises or returns)."""
        kind, u, port, stepped = meta
        mark, errors = marks[self.units.index(u)]
        if kind == "step":
            u.step_status(t, h, 0 if status == FLAGS_RAISED else status, mark, errors)
            return
        if stepped and not u.terminated:
            u.time = t + h
        if kind == "finite":
            raise non_finite_outputs(u, port)
        if kind == "gather":  # OUT_OF_RANGE: the check says which value, as in Python
            check, src = port
            if check is not None:
                check(src)
            raise CosimError(f"unit '{u.name}': a connected value does not fit its input's "
                             f"type (engine status {status})")
        u.check_status(port.fname, status, mark)

    def flush_stats(self) -> None:
        """Add the accumulated call times to the units' statistics and start again."""
        for i, u in enumerate(self.units):
            for j, name in enumerate(CLOCKS):
                k = len(CLOCKS) * i + j
                setattr(u.stats, name, getattr(u.stats, name) + self.times[k])
                self.times[k] = 0.0
