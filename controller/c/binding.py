"""ctypes binding of the control laws in C (``controller/c/*.c``, interface ``qc_law.h``).

One shared library holds every law: ``controller/c/_qclaws<EXT_SUFFIX>``, built by the
package's build step (``setup.py``; ``pip install -e .`` builds it in place). It is never
compiled on first use. At load the binding checks that the library's ``QC_LAW_API_VERSION`` and
the layout of the ``qc_law.h`` structs (sizes and member offsets) are the ones declared here;
a mismatch raises :class:`LibraryMismatchError` naming both.

Per law a class with the public API of the Python core it was written from (those cores are
the tests' recorded reference, ``tests/controller/reference/``: :class:`StandPD` like
``reference.standpd.core.StandPD``, :class:`RaibertController` like
``reference.raibert.core.RaibertController``, :class:`Hopper` like
``reference.hopper.core.Hopper``): built from the schema dataclass, ``reset``, ``step`` and the
properties, plus :meth:`CLaw.get_state` / :meth:`CLaw.set_state` (the state as bytes)
and ``copy.deepcopy``. The parameter block is filled from the dataclass through the law's
``QcParam`` table by FMI name (``swing.kp[2]`` is ``params.swing.kp[1]``), so the C struct's
layout is written down once, in C. Properties beyond the diagnostics are read from the state
through the law's table of state fields (``qc_<law>_state_fields``), by name as well.

Standard library and numpy only.
"""

from __future__ import annotations

import copy
import ctypes
import functools
import importlib.machinery
from collections.abc import Mapping, Sequence
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int,
    c_int32,
    c_size_t,
    c_uint32,
    c_void_p,
)
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from quadcosim.params import ParameterError

from quadcosim import params as _params

#: the interface version this binding is written against (QC_LAW_API_VERSION of qc_law.h)
API_VERSION = 1
#: the library's file name without the extension suffix
LIBRARY_STEM = "_qclaws"
#: bytes of the error buffer handed to every C call
ERR_LEN = 512

# kinds of a parameter or diagnostic output (qc_law.h)
QC_REAL, QC_INTEGER, QC_BOOLEAN, QC_CHOICE = 0, 1, 2, 3
KIND_NAMES = {QC_REAL: "Real", QC_INTEGER: "Integer", QC_BOOLEAN: "Boolean", QC_CHOICE: "String"}


class LibraryMismatchError(ImportError):
    """The shared library was built from another interface than this binding's."""


class LawError(RuntimeError):
    """A C law refused a call (reset or step); the message is the law's one line."""


# --- qc_law.h, as ctypes declarations -------------------------------------------------------


class QcParam(Structure):
    _fields_ = [("name", c_char_p), ("kind", c_int32), ("offset", c_size_t),
                ("choices", POINTER(c_char_p)), ("n_choices", c_int32)]


class QcDiag(Structure):
    _fields_ = [("name", c_char_p), ("kind", c_int32), ("unit", c_char_p),
                ("description", c_char_p)]


# arrays are passed as addresses (c_void_p): the same ABI as double * / int32_t *
SAMPLE_PERIOD = CFUNCTYPE(c_double, c_void_p)
INIT = CFUNCTYPE(c_int, c_void_p, c_void_p, c_char_p, c_size_t)
RESET = CFUNCTYPE(c_int, c_void_p, c_double, c_void_p, c_void_p, c_char_p, c_size_t)
STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_void_p, c_void_p, c_void_p, c_void_p, c_void_p,
                 c_void_p, c_char_p, c_size_t)
CHECK_STATE = CFUNCTYPE(c_int, c_void_p, c_void_p, c_char_p, c_size_t)


class QcLaw(Structure):
    _fields_ = [("api_version", c_uint32), ("name", c_char_p), ("description", c_char_p),
                ("state_version", c_uint32), ("params_size", c_size_t),
                ("state_size", c_size_t), ("n_params", c_int32),
                ("params", POINTER(QcParam)), ("n_q", c_int32), ("n_contact", c_int32),
                ("n_command", c_int32), ("n_torque", c_int32), ("n_diag", c_int32),
                ("diag", POINTER(QcDiag)), ("command_names", POINTER(c_char_p)),
                ("sample_period", SAMPLE_PERIOD), ("init", INIT), ("reset", RESET),
                ("step", STEP), ("check_state", CHECK_STATE)]


def declared_layout() -> list[int]:
    """The layout qc_layout() must report: sizeof and member offsets of QcLaw, QcParam,
    QcDiag, in that order (see qc_laws.h)."""
    out: list[int] = []
    for struct in (QcLaw, QcParam, QcDiag):
        out.append(ctypes.sizeof(struct))
        out.extend(getattr(struct, name).offset for name, _ in struct._fields_)
    return out


# --- the library ----------------------------------------------------------------------------


def library_path() -> Path:
    """The built library next to this module.

    Raises
    ------
    FileNotFoundError
        If it has not been built (run ``pip install -e .``).
    """
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = here / f"{LIBRARY_STEM}{suffix}"
        if p.is_file():
            return p
    raise FileNotFoundError(
        f"the C control laws are not built: no {LIBRARY_STEM}"
        f"{importlib.machinery.EXTENSION_SUFFIXES[0]} in {here}; run `pip install -e .` in the "
        "repository (it compiles controller/c/*.c, see setup.py)"
    )


@dataclass(frozen=True)
class Entry:
    """One entry of a QcParam table (a parameter, or a state field the binding reads)."""

    name: str
    kind: int
    offset: int
    choices: tuple[str, ...]

    @property
    def size(self) -> int:
        return 8 if self.kind == QC_REAL else 4


def _entries(ptr: Any, n: int) -> tuple[Entry, ...]:
    out = []
    for i in range(n):
        e = ptr[i]
        choices = tuple(e.choices[k].decode() for k in range(e.n_choices)) if e.n_choices else ()
        out.append(Entry(e.name.decode(), int(e.kind), int(e.offset), choices))
    return tuple(out)


def _read(buf: Any, e: Entry) -> float | int:
    if e.kind == QC_REAL:
        return c_double.from_buffer(buf, e.offset).value
    return c_int32.from_buffer(buf, e.offset).value


def _write(buf: Any, e: Entry, value: float | int) -> None:
    if e.kind == QC_REAL:
        c_double.from_buffer(buf, e.offset).value = value
    else:
        c_int32.from_buffer(buf, e.offset).value = int(value)


class Law:
    """One law's table (a ``QcLaw`` of the library), seen from Python."""

    def __init__(self, lib: ctypes.CDLL, symbol: str) -> None:
        fn = getattr(lib, symbol)
        fn.restype = POINTER(QcLaw)
        fn.argtypes = []
        self._ptr = fn()
        t = self._ptr.contents
        if t.api_version != API_VERSION:
            raise LibraryMismatchError(
                f"{symbol}: law api_version {t.api_version}, this binding is written for "
                f"QC_LAW_API_VERSION {API_VERSION}; rebuild with `pip install -e .`"
            )
        self.symbol = symbol
        self.name: str = t.name.decode()
        self.description: str = t.description.decode()
        self.state_version = int(t.state_version)
        self.params_size, self.state_size = int(t.params_size), int(t.state_size)
        self.params = _entries(t.params, t.n_params)
        self.diag = tuple((t.diag[i].name.decode(), int(t.diag[i].kind),
                           t.diag[i].unit.decode(), t.diag[i].description.decode())
                          for i in range(t.n_diag))
        self.command_names = tuple(t.command_names[i].decode() for i in range(t.n_command))
        self.n_q, self.n_contact = int(t.n_q), int(t.n_contact)
        self.n_command, self.n_torque, self.n_diag = int(t.n_command), int(t.n_torque), int(
            t.n_diag)
        self.sample_period_fn, self.init_fn, self.reset_fn = t.sample_period, t.init, t.reset
        self.step_fn, self.check_state_fn = t.step, t.check_state
        self._by_name = {e.name: e for e in self.params}

    @property
    def address(self) -> int:
        """Address of the QcLaw table (for :func:`run`)."""
        return ctypes.addressof(self._ptr.contents)

    def pack(self, values: Mapping[str, Any]) -> ctypes.Array:
        """A parameter block from ``{FMI name: value}`` (every entry of the table, no other).

        Reals are floats, booleans bool or 0/1, choices the choice's string (or its index).
        """
        missing = [e.name for e in self.params if e.name not in values]
        unknown = sorted(set(values) - set(self._by_name))
        if missing or unknown:
            raise ValueError(f"{self.name} parameters: missing {missing}, unknown {unknown}")
        buf = ctypes.create_string_buffer(self.params_size)
        for e in self.params:
            v = values[e.name]
            if e.kind == QC_CHOICE and isinstance(v, str):
                if v not in e.choices:
                    raise ParameterError(f"{e.name} = {v!r}: expected one of {e.choices}")
                v = e.choices.index(v)
            _write(buf, e, v)
        return buf

    def values_of(self, schema_obj: Any) -> dict[str, Any]:
        """``{FMI name: value}`` of a loaded schema dataclass, one per table entry."""
        return fmi_values(schema_obj)

    def pack_schema(self, schema_obj: Any) -> ctypes.Array:
        """The parameter block of a loaded schema dataclass (by FMI name, through the table)."""
        return self.pack(self.values_of(schema_obj))

    def unpack(self, block: Any) -> dict[str, Any]:
        """``{FMI name: value}`` of a parameter block (choices as their strings)."""
        out: dict[str, Any] = {}
        for e in self.params:
            v = _read(block, e)
            out[e.name] = (e.choices[int(v)] if e.kind == QC_CHOICE and 0 <= v < len(e.choices)
                           else bool(v) if e.kind == QC_BOOLEAN else v)
        return out

    def state_fields(self, lib: ctypes.CDLL, symbol: str) -> dict[str, Entry]:
        """The law's table of state fields (``QcParam`` entries into its state struct)."""
        fn = getattr(lib, symbol)
        fn.restype = POINTER(QcParam)
        fn.argtypes = [POINTER(c_int32)]
        n = c_int32(0)
        ptr = fn(ctypes.byref(n))
        return {e.name: e for e in _entries(ptr, n.value)}


def fmi_values(schema_obj: Any) -> dict[str, Any]:
    """``{FMI name: value}`` of a loaded schema dataclass: vectors spelled ``name[i]``, 1-based
    (the names the Python FMUs give their parameters, :mod:`fmu_shell.blocks`)."""
    out: dict[str, Any] = {}
    for key, value in _params.flatten(schema_obj).items():
        if isinstance(value, tuple):
            for i, v in enumerate(value):
                out[f"{key}[{i + 1}]"] = v
        else:
            out[key] = value
    return out


class Library:
    """The loaded shared library: its checked layout and its laws."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path or library_path()
        self.lib = ctypes.CDLL(str(self.path))
        self.lib.qc_api_version.restype = c_uint32
        self.lib.qc_api_version.argtypes = []
        version = self.lib.qc_api_version()
        if version != API_VERSION:
            raise LibraryMismatchError(
                f"{self.path.name} was built for QC_LAW_API_VERSION {version}, this binding "
                f"(controller/c/binding.py) is written for {API_VERSION}; rebuild with "
                "`pip install -e .` or update the binding"
            )
        self.lib.qc_layout.restype = c_int32
        self.lib.qc_layout.argtypes = [POINTER(c_size_t), c_int32]
        want = declared_layout()
        got_buf = (c_size_t * 64)()
        n = self.lib.qc_layout(got_buf, 64)
        got = list(got_buf[:n])
        if got != want:
            raise LibraryMismatchError(
                f"{self.path.name}: the qc_law.h struct layout (sizes and offsets of QcLaw, "
                f"QcParam, QcDiag) is {got} in the library and {want} in the binding "
                f"(QC_LAW_API_VERSION {version} in both); rebuild or update the binding"
            )
        self.lib.qc_law_run.restype = c_int
        self.lib.qc_law_run.argtypes = [c_void_p, c_void_p, c_int32] + [c_void_p] * 8 + [
            c_char_p, c_size_t]
        self.lib.qc_hypot.restype = c_double
        self.lib.qc_hypot.argtypes = [c_double, c_double]
        # the laws' own entry points beyond QcLaw (raibert.h, hopper.h)
        self.lib.qc_raibert_reset_phase.restype = c_int
        self.lib.qc_raibert_reset_phase.argtypes = [c_void_p, c_double, c_void_p, c_void_p,
                                                    c_int32, c_char_p, c_size_t]
        self.lib.qc_hopper_kinematics.restype = None
        self.lib.qc_hopper_kinematics.argtypes = [c_void_p] * 4
        self._laws: dict[str, Law] = {}

    def law(self, symbol: str) -> Law:
        """The law behind ``symbol`` (``qc_standpd_law``, ``qc_raibert_law``,
        ``qc_hopper_law``)."""
        if symbol not in self._laws:
            self._laws[symbol] = Law(self.lib, symbol)
        return self._laws[symbol]


@functools.cache
def library() -> Library:
    """The library, loaded and checked once per process."""
    return Library()


def _err() -> ctypes.Array:
    return ctypes.create_string_buffer(ERR_LEN)


def _floats(x: Any, n: int, name: str) -> np.ndarray:
    """``x`` as a contiguous float64 array of ``n`` values (copied if needed); ValueError
    naming the buffer otherwise."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got shape {a.shape}")
    return a


def _put(dst: np.ndarray, x: Any, name: str) -> None:
    """Copy ``x`` into the law's contiguous buffer ``dst`` (converted to its dtype, any strides
    accepted); ValueError naming the buffer when ``x`` has another shape or is not numbers."""
    if type(x) is np.ndarray and x.shape == dst.shape and x.dtype.kind in "fiub":
        np.copyto(dst, x, casting="unsafe")
        return
    if type(x) in (tuple, list) and len(x) == dst.shape[0]:  # a command tuple: no array made
        try:
            for i, v in enumerate(x):
                dst[i] = v
            return
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected {dst.shape[0]} numbers ({exc})") from None
    shape = np.shape(x)
    if shape != dst.shape:
        raise ValueError(f"{name}: expected {dst.shape[0]} values, got shape {shape}")
    try:
        dst[:] = x
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {dst.shape[0]} numbers ({exc})") from None


class _Buffers:
    """One law instance's input and output buffers (contiguous, of the C types), allocated
    once: the inputs are copied in by name-checked :func:`_put`, their addresses taken once
    (numpy's ``.ctypes`` costs microseconds per use)."""

    def __init__(self, law: Law) -> None:
        self.q, self.dq = np.zeros(law.n_q), np.zeros(law.n_q)
        self.contact = np.zeros(law.n_contact, dtype=np.int32)
        self.truth = np.zeros(law.n_contact, dtype=bool)
        self.command = np.zeros(law.n_command)
        self.torque = np.zeros(law.n_torque)
        self.diag = np.zeros(law.n_diag)
        self.err = _err()
        self.a_q, self.a_dq = self.q.ctypes.data, self.dq.ctypes.data
        self.a_contact, self.a_command = self.contact.ctypes.data, self.command.ctypes.data
        self.a_torque, self.a_diag = self.torque.ctypes.data, self.diag.ctypes.data

    def put_state(self, q: Any, dq: Any) -> None:
        _put(self.q, q, "q")
        _put(self.dq, dq, "dq")

    def put_contact(self, contact: Any) -> None:
        """Contact flags as 0/1 (truth as Python's ``bool``: nonzero is true)."""
        if type(contact) is np.ndarray and contact.dtype == bool and \
                contact.shape == self.truth.shape:
            np.copyto(self.contact, contact, casting="unsafe")
            return
        if np.shape(contact) != self.truth.shape:
            raise ValueError(f"contact: expected {self.truth.shape[0]} flags, got shape "
                             f"{np.shape(contact)}")
        np.not_equal(contact, 0, out=self.truth)
        self.contact[:] = self.truth


# --- the laws as Python classes ---------------------------------------------------------------


class CLaw:
    """Base of the per-law classes: one C law with its own parameter block and state."""

    #: the law's table and state-field table symbols (subclasses)
    SYMBOL = ""
    STATE_FIELDS = ""

    def __init__(self, params: Any) -> None:
        lib = library()
        self.params = params
        self._law = law = lib.law(self.SYMBOL)
        self._block = law.pack_schema(params)
        self._state = ctypes.create_string_buffer(law.state_size)
        self._a_state, self._a_block = ctypes.addressof(self._state), ctypes.addressof(
            self._block)
        self._buf = _Buffers(law)
        self._step_fn = law.step_fn
        if law.init_fn(self._a_state, self._a_block, self._buf.err, ERR_LEN):
            raise ParameterError(self._buf.err.value.decode())
        self._fields = law.state_fields(lib.lib, self.STATE_FIELDS) if self.STATE_FIELDS else {}
        self._diag = self._buf.diag

    # --- the Python cores' API --------------------------------------------------------------

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray) -> None:
        """Start at time ``t0`` (s) from ``q``, ``dq`` (the law's own start phase)."""
        b = self._buf
        b.put_state(q, dq)
        if self._law.reset_fn(self._a_state, float(t0), b.a_q, b.a_dq, b.err, ERR_LEN):
            raise LawError(b.err.value.decode())

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, contact: Sequence[bool],
             command: Sequence[float]) -> np.ndarray:
        """Joint torques (N m) for the sample at time ``t`` (s), as the Python core's."""
        b = self._buf
        b.put_state(q, dq)
        b.put_contact(contact)
        _put(b.command, command, "command")
        if self._step_fn(self._a_state, float(t), b.a_q, b.a_dq, b.a_contact, b.a_command,
                         b.a_torque, b.a_diag, b.err, ERR_LEN):
            raise LawError(b.err.value.decode())
        return b.torque.copy()

    # --- state ------------------------------------------------------------------------------

    def get_state(self) -> bytes:
        """The whole state (it holds a copy of the parameters it was made with) as bytes."""
        return bytes(self._state.raw)

    def set_state(self, state: bytes) -> None:
        """Continue from ``state`` (from :meth:`get_state` of a law with these parameters).

        Raises
        ------
        ValueError
            If it has the wrong size or the law's ``check_state`` refuses it (the state is
            then unchanged).
        """
        if len(state) != self._law.state_size:
            raise ValueError(f"{self._law.name} state: {len(state)} bytes, expected "
                             f"{self._law.state_size} (state_version {self._law.state_version})")
        candidate = ctypes.create_string_buffer(bytes(state), self._law.state_size)
        err = _err()
        if self._law.check_state_fn(ctypes.addressof(candidate), ctypes.addressof(self._block),
                                    err, ERR_LEN):
            raise ValueError(f"{self._law.name}: {err.value.decode()}")
        ctypes.memmove(self._state, candidate, self._law.state_size)

    def __deepcopy__(self, memo: dict) -> CLaw:
        new = type(self)(copy.deepcopy(self.params, memo))
        new.set_state(self.get_state())
        new._buf.diag[:] = self._buf.diag
        return new

    def __reduce__(self) -> tuple:
        return (_restore, (type(self), self.params, self.get_state()))

    @property
    def sample_period(self) -> float:
        """Ts of these parameters (s), as the law reports it."""
        return float(self._law.sample_period_fn(ctypes.addressof(self._block)))

    @property
    def diagnostics(self) -> dict[str, float]:
        """The diagnostic outputs of the last step, by FMI name."""
        return {d[0]: float(v) for d, v in zip(self._law.diag, self._diag, strict=True)}

    # --- state fields -----------------------------------------------------------------------

    def fields(self) -> dict[str, float | int]:
        """The state's members beyond the parameters' copy, by the names of the law's
        state-field table (``phase``, ``contact_points[4]``, ...)."""
        return {name: _read(self._state, e) for name, e in self._fields.items()}

    def set_fields(self, values: Mapping[str, float]) -> None:
        """Set state members by name (the others kept); the result must pass the law's
        ``check_state`` (:meth:`set_state`). For starting the law in a recorded state."""
        unknown = sorted(set(values) - set(self._fields))
        if unknown:
            raise KeyError(f"{self._law.name}: no state field(s) {unknown}; the law has "
                           f"{list(self._fields)}")
        buf = ctypes.create_string_buffer(self.get_state(), self._law.state_size)
        for name, v in values.items():
            _write(buf, self._fields[name], v)
        self.set_state(buf.raw)

    def _field(self, name: str) -> float | int:
        return _read(self._state, self._fields[name])

    def _vector(self, name: str, n: int) -> np.ndarray:
        return np.array([self._field(f"{name}[{i + 1}]") for i in range(n)], dtype=float)


def _restore(cls: type[CLaw], params: Any, state: bytes) -> CLaw:
    obj = cls(params)
    obj.set_state(state)
    return obj


def _real(name: str, doc: str) -> property:
    """A read-only property: the state's real member ``name`` as a float."""
    return property(lambda self: float(self._field(name)), doc=doc)


class _PhasedLaw(CLaw):
    """A law with a phase (``PHASE_NAMES``) and a measured stance time in its state."""

    PHASE_NAMES: tuple[str, ...] = ()

    @property
    def phase(self) -> int:
        """The current phase, an index into ``PHASE_NAMES``."""
        return int(self._field("phase"))

    @property
    def phase_name(self) -> str:
        return self.PHASE_NAMES[self.phase]

    stance_time = _real("stance_time", "Estimate of the stance duration T_st (s), §3.2.3.")


class StandPD(CLaw):
    """StandPD, joint PD holding the stand, in C (``standpd.c``)."""

    SYMBOL = "qc_standpd_law"
    STATE_FIELDS = "qc_standpd_state_fields"


class RaibertController(_PhasedLaw):
    """The sampled Raibert trot controller of thesis ch. 3 in C (``raibert.c``)."""

    SYMBOL = "qc_raibert_law"
    STATE_FIELDS = "qc_raibert_state_fields"
    #: phase names (Fig. 3.7), and what each leg does in each phase (0 stance, 1 retract,
    #: 2 prepare), as raibert.c's ROLES
    PHASE_NAMES = ("stanceFLRR", "flightFLRR", "stanceFRRL", "flightFRRL")
    _STANCE_LEGS = ((0, 3), (), (1, 2), ())

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray, *, phase: int = 0) -> None:
        """Start at time ``t0`` (s) in ``phase`` (default stanceFLRR), as the Python core."""
        if phase not in range(len(self.PHASE_NAMES)):
            raise ValueError(f"phase = {phase!r}: expected one of 0..{len(self.PHASE_NAMES) - 1}")
        b = self._buf
        b.put_state(q, dq)
        err = b.err
        if library().lib.qc_raibert_reset_phase(self._a_state, float(t0), b.a_q, b.a_dq,
                                                int(phase), err, ERR_LEN):
            raise LawError(err.value.decode())

    energy_error = _real("energy_error",
                         "Bounded energy error dE of eq. 3.19 of the current stance (J).")

    @property
    def virtual_force(self) -> np.ndarray:
        """Virtual-leg force on the CoM, eqs. 3.13 + 3.19, world frame, shape (3,) (N)."""
        return self._vector("virtual_force", 3)

    @property
    def leg_forces(self) -> np.ndarray:
        """Force each leg is commanded to exert on the body, world frame, shape (4, 3) (N)."""
        return self._vector("leg_forces", 12).reshape(4, 3)

    @property
    def joint_targets(self) -> np.ndarray:
        """Swing-PD joint targets of the last sample, shape (4, 3) (rad); NaN for stance legs."""
        out = self._vector("joint_targets", 12).reshape(4, 3)
        out[list(self._STANCE_LEGS[self.phase])] = np.nan
        return out

    @property
    def ik_clamped(self) -> np.ndarray:
        """Whether the last foot target of each leg was outside the workspace, shape (4,)."""
        return self._vector("ik_clamped", 4).astype(bool)

    @property
    def com(self) -> np.ndarray:
        """Whole-robot CoM at the last sample, world frame, shape (3,) (m)."""
        return self._vector("com", 3)

    @property
    def com_velocity(self) -> np.ndarray:
        """Velocity of the whole-robot CoM at the last sample, world frame, shape (3,) (m/s)."""
        return self._vector("v_com", 3)

    yaw_correction = _real(
        "beta", "Foot rotation angle beta of eq. 3.6 at the last preparing sample (rad).")


@dataclass(frozen=True)
class HopperKinematics:
    """One sample's kinematics of the hopper (the attributes of
    reference's ``Kinematics``): world (x, z) unless said otherwise."""

    com: tuple[float, float]  # whole-leg CoM (m)
    v_com: tuple[float, float]  # its velocity (m/s)
    foot: tuple[float, float]  # foot point (m)
    jac: tuple[float, float, float, float]  # row-major d(u, w)/d(hip, knee), body frame (m/rad)
    cos_p: float
    sin_p: float


class Hopper(_PhasedLaw):
    """The planar Raibert hopper (thesis 3.1.1) in C (``hopper.c``)."""

    SYMBOL = "qc_hopper_law"
    STATE_FIELDS = "qc_hopper_state_fields"
    PHASE_NAMES = ("flight", "compression", "thrust")

    apex = _real("apex", "Body CoG height at the apex of the last flight begun by a lift-off (m).")
    thrust = _real("thrust", "Axial thrust of the current stance (N), 0 outside the thrust phase.")
    apex_bias = _real("bias", "The integrated apex correction added to the CoM apex target (m).")

    def kinematics(self, q: Sequence[float], dq: Sequence[float]) -> HopperKinematics:
        """CoM, its velocity and the foot (world) and the foot Jacobian (body frame)."""
        b = self._buf
        b.put_state(q, dq)
        out = np.empty(12)
        library().lib.qc_hopper_kinematics(self._a_state, b.a_q, b.a_dq, out.ctypes.data)
        v = out.tolist()
        return HopperKinematics((v[0], v[1]), (v[2], v[3]), (v[4], v[5]),
                                (v[6], v[7], v[8], v[9]), v[10], v[11])


def run(law: CLaw, t: np.ndarray, q: np.ndarray, dq: np.ndarray, contact: np.ndarray,
        command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step ``law`` through ``len(t)`` samples in one C loop (``qc_law_run``).

    Arrays: ``t`` (n,), ``q``/``dq`` (n, n_q), ``contact`` (n, n_contact), ``command``
    (n, n_command). Returns the torques (n, n_torque) and the diagnostics (n, n_diag).
    """
    lw = law._law
    n = len(t)
    ta = _floats(t, n, "t")
    qa = np.ascontiguousarray(q, dtype=np.float64)
    da = np.ascontiguousarray(dq, dtype=np.float64)
    ca = np.ascontiguousarray(np.asarray(contact) != 0, dtype=np.int32)
    cmd = np.ascontiguousarray(command, dtype=np.float64)
    for name, a, m in (("q", qa, lw.n_q), ("dq", da, lw.n_q), ("contact", ca, lw.n_contact),
                       ("command", cmd, lw.n_command)):
        if a.shape != (n, m):
            raise ValueError(f"{name}: expected shape ({n}, {m}), got {a.shape}")
    torque = np.empty((n, lw.n_torque))
    diag = np.empty((n, lw.n_diag))
    failed = c_int32(-1)
    err = _err()
    if library().lib.qc_law_run(lw.address, ctypes.addressof(law._state), n, ta.ctypes.data,
                                qa.ctypes.data, da.ctypes.data, ca.ctypes.data, cmd.ctypes.data,
                                torque.ctypes.data, diag.ctypes.data if lw.n_diag else None,
                                ctypes.addressof(failed), err, ERR_LEN):
        raise LawError(f"sample {failed.value} (t = {ta[failed.value]!r} s): "
                       f"{err.value.decode()}")
    if lw.n_diag:
        law._diag[:] = diag[-1] if n else law._diag
    return torque, diag


def py_hypot(x: float, y: float) -> float:
    """The library's math.hypot (qc_py_hypot), for tests."""
    return float(library().lib.qc_hypot(x, y))


__all__ = ["API_VERSION", "CLaw", "Entry", "Hopper", "HopperKinematics", "Law", "LawError",
           "Library", "LibraryMismatchError", "RaibertController", "StandPD", "declared_layout",
           "fmi_values", "library", "library_path", "py_hypot", "run"]
