"""A second master: run a system description under libcosim (PyPI ``libcosimpy``).

libcosim (Open Simulation Platform, DNV/SINTEF/NTNU) is an independent C++ co-simulation
library with its own FMU loader (FMI Library). Running our units there is the check that they
are ordinary FMI 2.0 co-simulation FMUs and not just FMUs that our master happens to accept.

:func:`run_libcosim` translates a :class:`~cosim.config.system.SystemConfig` the way our master
reads
it (the same :meth:`cosim.master.core.Master.check`: auto-connections, start values, step checks),
then builds a libcosim execution: one local slave per unit, one libcosim connection per
connection, the start values as libcosim initial values, a fixed step, and a time-series
observer that records every Real and Integer output and unconnected input from t0 on. A
system read from an ``.ssp`` archive (:mod:`cosim.interop.ssp`) is instead loaded by libcosim's own
SSP loader (components, connections and ``.ssv`` parameter sets as libcosim reads them); the
start values are then applied once more as initial values (so ``--set`` works there too).

What libcosim does differently (measured in ``tests/cosim/interop/test_libcosim.py``):

* **Coupling.** libcosim's ``fixed_step_algorithm`` steps all slaves from the same data and
  transfers outputs to inputs after the step: the same Jacobi scheme as our ``jacobi``
  (a unit without feedthrough sees its inputs one step late). Initialization is a fixed
  number of output->input transfers in initialization mode; with our units (outputs valid in
  initialization mode, no feedthrough) it reaches the same initial inputs as our fixed point.
* **Time.** libcosim counts time in integer nanoseconds and hands a slave
  ``fmi2DoStep(t_n, t_{n+1} - t_n)`` with both converted to double, so ``h`` must be an
  integer number of nanoseconds and the double step size varies in the last bits (1 ms steps
  come as 0.001 and 0.0009999999999999992 s). Our master passes ``t0 + n h`` and the same
  ``h`` every step. With a step that is an exact binary fraction (h = 2^-9 s = 1953125 ns) both
  grids are the same doubles.
* **Threads.** libcosim calls every slave from a worker thread of its own pool, not from the
  thread that created the execution. Our FMU binary gives each such thread one Python thread
  state for the thread's life (``fmu_shell/binary/bridge.c``), so nothing needs importing on
  the main thread first (Exudyn's pybind11 keeps per-thread state, pybind11 issue #2888).
* **Feedthrough.** libcosim does not re-read an output with direct feedthrough after setting
  the input it depends on: such an output lags one step behind ours where a connection feeds
  a feedthrough unit (no unit of ours has feedthrough).
* **Unconnected inputs** are not recorded by the time-series observer (it would read them in
  initialization mode, which the FMI 2.0 text allows for outputs only, and a strict FMU
  refuses); their columns hold the start values, which is what they are. With
  ``--last-value-observer`` libcosim's last-value observer is attached as well, as its users
  do: it reads every variable of every unit, in initialization mode too, which our FMUs answer
  as the Reference-FMUs do; its last values are in ``summary.json`` (``last_values``).
* **Records.** libcosim's time-series observer records Real and Integer variables only, so
  Boolean outputs (the plant's ``contact[*]``) are not in libcosim's results.

Running it: ``quadcosim run-libcosim --system NAME|FILE|SSP --stop-time S --step H --out DIR``
writes ``results.csv`` (17 significant digits, so that a comparison sees every bit) and
``summary.json``.
"""

from __future__ import annotations

import ctypes
import logging
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.recfunctions import repack_fields
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.exchange import column_names, free_inputs, short_units
from quadcosim.cosim.master.values import convert_start
from quadcosim.cosim.results.run_folder import RESULTS_FILE, SUMMARY_FILE, write_json

log = logging.getLogger(__name__)

#: libcosim's time unit (s): its clock counts integer nanoseconds
NANOSECOND = 1e-9
#: communication steps per libcosim ``step`` call (between Python-side checks)
CHUNK_STEPS = 100
#: significant digits in the results file (17: every double round-trips exactly)
RESULT_DIGITS = 17
#: types libcosim's time-series observer can record
RECORDED_KINDS = ("Real", "Integer")
#: our coupling schemes that libcosim's fixed_step_algorithm runs
LIBCOSIM_SCHEMES = ("jacobi",)


class LibcosimError(CosimError):
    """libcosim could not load, connect or step the system; the message says which and when."""


@dataclass
class LibcosimResult:
    """A libcosim run.

    Attributes
    ----------
    results : numpy structured array
        Field ``time`` (s) first, then one field per recorded variable (our column names:
        ``name``, or ``unit.name`` when two units share it); rows t0, t0 + h, ...
    status : str
        ``"completed"`` or ``"failed"``.
    end_time : float
        Last communication point reached (s).
    error : str
        libcosim's last error message for a failed run (``""`` otherwise).
    step_ns : int
        The communication step in libcosim's nanoseconds.
    wall_time : float
        Wall-clock time of the stepping (s).
    omitted : list of str
        Variables that could not be recorded (Booleans).
    last_values : dict
        Unit -> {variable name: value} of every Real variable of every unit, as libcosim's
        last-value observer holds them at the end (it reads every variable of every slave
        after every step, in initialization mode too).
    """

    results: np.ndarray
    status: str
    end_time: float
    error: str = ""
    step_ns: int = 0
    wall_time: float = 0.0
    omitted: list[str] = field(default_factory=list)
    last_values: dict[str, dict[str, float]] = field(default_factory=dict)


def step_nanoseconds(h: float) -> int:
    """The communication step ``h`` (s) as libcosim's integer nanoseconds.

    Raises
    ------
    ConfigError
        If ``h`` is not an integer number of nanoseconds (within 1e-9 relative).
    """
    ns = round(h / NANOSECOND)
    if ns < 1 or abs(ns * NANOSECOND - h) > 1e-9 * h:
        raise ConfigError(f"communication step h = {h!r} s is not an integer number of "
                          "nanoseconds, libcosim's time unit")
    return ns


def _lib() -> ctypes.CDLL:
    """libcosimc as shipped in libcosimpy (the handle libcosimpy itself uses)."""
    import libcosimpy  # lazy: an optional extra (quadcosim[interop])

    return ctypes.CDLL(str(Path(libcosimpy.__file__).parent / "libcosimc" / "libcosimc.so"))


def _last_error() -> str:
    fn = _lib().cosim_last_error_message
    fn.restype = ctypes.c_char_p
    msg = fn()
    return msg.decode("utf-8", "replace").strip() if msg else ""


def _connect_integer(execution):
    """``cosim_execution_connect_integer_variables`` of libcosimc.

    libcosimpy 0.0.6's ``CosimExecution.connect_integer_variables`` refers to a wrapper its
    constructor never creates (``AttributeError``); this calls the C function with the
    execution pointer libcosimpy holds.
    """
    fn = _lib().cosim_execution_connect_integer_variables
    fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int,
                   ctypes.c_uint32]
    fn.restype = ctypes.c_int
    ptr = ctypes.cast(execution._CosimExecution__ptr, ctypes.c_void_p)

    def connect(src: int, src_vr: int, dst: int, dst_vr: int) -> int:
        return fn(ptr, src, src_vr, dst, dst_vr)

    return connect


def _columns(master: Master) -> list[tuple[str, str, Any]]:
    """(column, unit, variable) recorded: the master's layout (outputs, then unconnected
    inputs, by type) and column names (:func:`cosim.master.exchange.column_names`), Real and
    Integer only."""
    driven = master.driven_inputs
    picked: list[tuple[str, Any]] = []
    for u in master.units.values():
        for kind in RECORDED_KINDS:
            picked += [(u.name, v) for v in u.outputs() if v.type == kind]
        for kind in RECORDED_KINDS:
            picked += [(u.name, v) for v in u.inputs()
                       if v.type == kind and (u.name, v.name) not in driven]
    names = column_names([(unit, [v.name]) for unit, v in picked],
                         short_units(master.system, master.units))
    return [(name, unit, v) for name, (unit, v) in zip(names, picked, strict=True)]


def run_libcosim(system: SystemConfig, stop_time: float | None = None,
                 step: float | None = None, last_value_observer: bool = False,
                 ) -> LibcosimResult:
    """Run ``system`` under libcosim's fixed-step (Jacobi) algorithm.

    Parameters
    ----------
    system : SystemConfig
        Units, connections, start values (as for :class:`cosim.master.core.Master`).
    stop_time, step : float, optional
        Override the system's experiment (s); ``step`` must be whole nanoseconds.
    last_value_observer : bool
        Also attach libcosim's last-value observer (it reads every variable of every unit,
        from initialization mode on; a unit stricter than the FMI project's Reference-FMUs
        may refuse that); its last Real values are returned in ``last_values``.

    Returns
    -------
    LibcosimResult
        Also for a run that failed while stepping (``status == "failed"``, the results up to
        the last completed step, libcosim's error message).

    Raises
    ------
    ConfigError
        For what our master rejects too, a start time other than 0 and a step that is not
        whole nanoseconds.
    LibcosimError
        When libcosim cannot load a unit, set a start value or make a connection.
    """
    try:  # lazy: libcosimpy is an optional extra (quadcosim[interop])
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        raise ConfigError("libcosim is not installed: pip install 'quadcosim[interop]' "
                          "(PyPI libcosimpy, x86-64 Linux)") from None

    master = Master(system, stop_time=stop_time, step=step)
    master.check()
    fmi3 = [u.name for u in master.units.values() if u.fmi_version != "2.0"]
    if fmi3:
        raise ConfigError(f"unit(s) {', '.join(fmi3)}: FMI 3.0 FMUs; libcosim runs FMI 2.0 "
                          "FMUs only (quadcosim run runs both)")
    if master.t0 != 0.0:
        raise ConfigError(f"start time {master.t0} s: the libcosim runner starts at t = 0")
    if master.scheme.name not in LIBCOSIM_SCHEMES:
        raise ConfigError(f"scheme {master.scheme.name!r}: libcosim's fixed-step algorithm "
                          f"runs {', '.join(LIBCOSIM_SCHEMES)} only")
    if master.last_h != master.h:
        raise ConfigError(f"stop time {master.stop_time!r} s is not on the grid t0 + n h "
                          f"(h = {master.h!r} s): libcosim takes fixed steps only")
    h_ns = step_nanoseconds(master.h)
    n_steps = master.n_steps

    _lib().cosim_log_setup_simple_console_logging()  # FMU messages to stderr
    log_output_level(CosimLogLevel.WARNING)
    ssp = system.source if system.source and system.source.suffix.lower() == ".ssp" else None
    slaves, index = [], {}
    if ssp is not None:  # libcosim's own SSP loader: components, connections, .ssv values
        try:
            execution = CosimExecution.from_ssp_file(str(ssp), h_ns)
        except AssertionError:
            raise LibcosimError(f"libcosim cannot load the SSP {ssp}: {_last_error()}") from None
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        if set(index) != set(master.units):
            raise LibcosimError(f"libcosim loaded the components {sorted(index)} from {ssp}, "
                                f"expected {sorted(master.units)}")
    else:
        execution = CosimExecution.from_step_size(h_ns)
        for name, unit in master.units.items():
            slave = CosimLocalSlave(str(unit.path), name)
            k = execution.add_local_slave(slave) if slave.ptr() else -1
            if k < 0:
                raise LibcosimError(f"unit '{name}': libcosim cannot load {unit.path}: "
                                    f"{_last_error()}")
            slaves.append(slave)  # keep the slave objects alive as long as the execution
            index[name] = k

    setters = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
               "Boolean": execution.boolean_initial_value,
               "String": execution.string_initial_value}
    for name, cfg in system.units.items():
        unit = master.units[name]
        for var, value in cfg.start.items():
            v = unit.variable(var)
            kind = "Integer" if v.type == "Enumeration" else v.type
            if not setters[kind](index[name], v.valueReference, convert_start(name, v, value)):
                raise LibcosimError(f"unit '{name}': libcosim rejects the start value "
                                    f"{var} = {value!r}: {_last_error()}")

    connect = {"Real": execution.connect_real_variables,
               "Integer": _connect_integer(execution),
               "Boolean": execution.connect_boolean_variables,
               "String": execution.connect_string_variables}
    for c in () if ssp is not None else master.connections:
        sv = master.units[c.src_unit].variables[c.src_var]
        dv = master.units[c.dst_unit].variables[c.dst_var]
        kind = "Integer" if sv.type == "Enumeration" else sv.type
        if connect[kind](index[c.src_unit], sv.valueReference, index[c.dst_unit],
                         dv.valueReference) != 0:
            raise LibcosimError(f"libcosim rejects the connection {c}: {_last_error()}")

    columns = _columns(master)
    # unconnected inputs hold the start values the master knows; libcosim's observer would
    # read them in initialization mode, which FMI 2.0 allows for outputs only
    free = {(unit, name): float(value)
            for unit, kinds in free_inputs(system, master.units, master.driven_inputs).items()
            for kind, (names, values) in kinds.items() if kind != "String"
            for name, value in zip(names, values, strict=True)}
    held = {col: free[unit, v.name] for col, unit, v in columns if (unit, v.name) in free}
    order = [c for c, _, _ in columns]
    columns = [c for c in columns if c[0] not in held]
    omitted = [f"{u.name}.{v.name}" for u in master.units.values()
               for v in u.outputs() if v.type not in RECORDED_KINDS]
    if omitted:
        log.info("libcosim's time-series observer records Real and Integer variables only; "
                 "not recorded: %d Boolean output(s)", len(omitted))
    observer = CosimObserver.create_time_series(n_steps + 1)
    execution.add_observer(observer)
    # libcosim's usual observer, as its users attach it: it reads every variable of every
    # slave, parameters and locals included, from initialization mode on
    last_value = CosimObserver.create_last_value() if last_value_observer else None
    if last_value is not None:
        execution.add_observer(last_value)
    vtype = {"Real": CosimVariableType.REAL, "Integer": CosimVariableType.INTEGER}
    for _, unit, v in columns:
        if not observer.start_time_series(index[unit], v.valueReference, vtype[v.type]):
            raise LibcosimError(f"libcosim cannot observe {unit}.{v.name}: {_last_error()}")

    status, error = "completed", ""
    t_wall = _time.perf_counter()
    done = 0
    while done < n_steps:
        k = min(CHUNK_STEPS, n_steps - done)
        if not execution.step(k):
            status, error = "failed", _last_error()
            break
        done += k
    wall = _time.perf_counter() - t_wall
    end_ns = execution.status().current_time
    n_rows = end_ns // h_ns + 1
    results = repack_fields(_collect(observer, columns, index, n_rows, h_ns, held)
                            [["time", *order]])
    if status == "failed":
        log.debug("libcosim failed stepping from t = %.9g s: %s", end_ns * NANOSECOND, error)
    last_values = {}
    for name, unit in master.units.items() if last_value is not None else ():
        reals = [v for v in unit.variables.values() if v.type == "Real"]
        got = last_value.last_real_values(index[name], [v.valueReference for v in reals])
        last_values[name] = {v.name: float(x) for v, x in zip(reals, got, strict=True)}
    del execution  # terminates and frees the instances before the slaves go
    return LibcosimResult(results=results, status=status, end_time=end_ns / 1e9,
                          error=error, step_ns=h_ns, wall_time=wall, omitted=omitted,
                          last_values=last_values)


def _collect(observer, columns, index: dict[str, int], n_rows: int, h_ns: int,
             held: dict[str, float]) -> np.ndarray:
    """The observer's samples of every column as a structured array (rows t0 .. t_end), with
    the ``held`` columns (unconnected inputs) at their constant values."""
    lib = _lib()
    fns = {"Real": (lib.cosim_observer_slave_get_real_samples, ctypes.c_double),
           "Integer": (lib.cosim_observer_slave_get_integer_samples, ctypes.c_int)}
    names = ["time"] + [c for c, _, _ in columns] + list(held)
    out = np.zeros(n_rows, dtype=[(n, "f8") for n in names])
    for col, value in held.items():
        out[col] = value
    # libcosim's own conversion: integer nanoseconds / 1e9, correctly rounded
    out["time"] = (np.arange(n_rows, dtype=np.int64) * h_ns) / 1e9
    steps = (ctypes.c_int64 * n_rows)()
    times = (ctypes.c_int64 * n_rows)()
    for col, unit, v in columns:
        fn, ctype = fns[v.type]
        fn.restype = ctypes.c_int64
        values = (ctype * n_rows)()
        got = fn(observer.ptr(), index[unit], v.valueReference, 0, n_rows, values, steps, times)
        if got != n_rows or list(steps[:2]) != list(range(min(2, n_rows))):
            raise LibcosimError(f"libcosim's observer returned {got} samples of {unit}."
                                f"{v.name} from step {steps[0]}, expected {n_rows} from 0")
        out[col] = np.ctypeslib.as_array(values)
    # the observer's own time stamps (ns) are the grid: check rather than trust
    if n_rows and times[n_rows - 1] != (n_rows - 1) * h_ns:
        raise LibcosimError(f"libcosim's last sample is at {times[n_rows - 1]} ns, expected "
                            f"{(n_rows - 1) * h_ns} ns")
    return out


def write_results(result: LibcosimResult, out_dir: Path) -> Path:
    """Write ``results.csv`` (our layout, :data:`RESULT_DIGITS` digits) and ``summary.json``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    r = result.results
    names = r.dtype.names
    path = out_dir / RESULTS_FILE
    fmt = "%r" + f",%.{RESULT_DIGITS}g" * (len(names) - 1)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        f.writelines((fmt % tuple(row)) + "\n" for row in r.tolist())
    write_json(out_dir / SUMMARY_FILE, {
        "master": "libcosim", "status": result.status, "end_time": result.end_time,
        "steps": len(r) - 1, "step_ns": result.step_ns, "wall_time": result.wall_time,
        "error": result.error or None, "not_recorded": result.omitted,
        "last_values": result.last_values,
    })
    return path


@dataclass
class Comparison:
    """Column-wise difference of two runs on the same grid.

    Attributes
    ----------
    columns : list of str
        The columns compared (those both runs have, ``time`` excluded).
    max_abs : dict
        Column -> max |a - b| over the common rows.
    first_difference : float or None
        Earliest time at which any column differs at all (s); ``None``: bit-identical.
    rows : int
        Common rows compared.
    """

    columns: list[str]
    max_abs: dict[str, float]
    first_difference: float | None
    rows: int

    @property
    def identical(self) -> bool:
        """Every compared value is the same double."""
        return self.first_difference is None

    def worst(self, prefix: str = "") -> tuple[str, float]:
        """The column (starting with ``prefix``) with the largest difference, and that value."""
        cands = {c: d for c, d in self.max_abs.items() if c.startswith(prefix)}
        col = max(cands, key=cands.get)
        return col, cands[col]


def compare_results(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Compare two structured result arrays (``time`` first) row by row.

    Raises
    ------
    ValueError
        If the time grids of the common rows differ by more than 1e-12 s.
    """
    n = min(len(a), len(b))
    if n and np.max(np.abs(a["time"][:n] - b["time"][:n])) > 1e-12:
        raise ValueError("the runs are not on the same time grid")
    cols = [c for c in a.dtype.names if c != "time" and c in b.dtype.names]
    max_abs: dict[str, float] = {}
    first = math.inf
    for c in cols:
        x, y = np.asarray(a[c][:n], dtype=float), np.asarray(b[c][:n], dtype=float)
        diff = x != y
        max_abs[c] = float(np.max(np.abs(x - y))) if n else 0.0
        if diff.any():
            first = min(first, float(a["time"][np.argmax(diff)]))
    return Comparison(cols, max_abs, None if first == math.inf else first, n)


class ArrayRecorder:
    """A recorder for :meth:`cosim.master.core.Master.run` that keeps full-precision rows in memory.

    Parameters
    ----------
    columns : list of str
        Column names after ``time`` (:meth:`cosim.master.core.Master.record_layout`).
    sources : list of (start, stop, ndarray)
        The master's live buffers.
    rows : int
        Rows to allocate (communication points, t0 included).
    """

    def __init__(self, columns: list[str], sources, rows: int) -> None:
        self.names = ["time", *columns]
        self.sources = [(1 + a, 1 + b, arr) for a, b, arr in sources]
        self.data = np.zeros((rows, len(self.names)))
        self.rows = 0

    def record(self, t: float) -> None:
        """Store the current values at time ``t`` (s)."""
        row = self.data[self.rows]
        row[0] = t
        for a, b, arr in self.sources:
            row[a:b] = arr
        self.rows += 1

    def results(self) -> np.ndarray:
        """The recorded rows as a structured array (field ``time`` first)."""
        out = np.zeros(self.rows, dtype=[(n, "f8") for n in self.names])
        for k, n in enumerate(self.names):
            out[n] = self.data[:self.rows, k]
        return out


def run_master(system: SystemConfig, stop_time: float | None = None,
               step: float | None = None) -> tuple[np.ndarray, str]:
    """Run ``system`` with our master, every communication point kept at full precision.

    Returns
    -------
    results : numpy structured array
        As :attr:`LibcosimResult.results`, Booleans included.
    status : str
        The :class:`cosim.master.core.RunOutcome` status.
    """
    with Master(system, stop_time=stop_time, step=step) as m:
        m.initialize()
        columns, sources = m.record_layout()
        rec = ArrayRecorder(columns, sources, m.n_steps + 1)
        outcome = m.run(rec)
    return rec.results(), outcome.status
