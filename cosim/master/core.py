"""The fixed-step co-simulation master.

:class:`Master` turns a :class:`~cosim.config.system.SystemConfig` into running FMU instances:

1. :meth:`Master.check` (before any FMU is instantiated): connections, contracts, driven
   inputs, start values, the communication step and events (:mod:`cosim.master.checks`), and
   the propagation order with its algebraic loops (:mod:`cosim.master.graph`).
2. :meth:`Master.initialize`: fmi2Instantiate, fmi2SetupExperiment(t0, stop), start values,
   fmi2EnterInitializationMode, outputs propagated to the connected inputs until nothing
   changes, fmi2ExitInitializationMode, one more exchange at t0 (a unit may compute its
   outputs only on exit); the t0 values are the first recorded row (FMI 3.0 units: their
   standard's calls, :mod:`cosim.fmi.unit3`).
3. :meth:`Master.step`: one communication step on the grid t_n = t0 + n h (computed from n,
   never accumulated) by the coupling scheme (:mod:`cosim.master.schemes`), then scheduled input
   events at t_{n+1} and the exchange (:mod:`cosim.master.exchange`).
4. :meth:`Master.run`: the loop with recording, monitors, progress and interruption (SIGINT
   and SIGTERM set a flag that the loop checks between steps, so an FMU is never interrupted
   inside a call; :mod:`cosim.master.loop`), blocks of steps in C where it can
   (:mod:`cosim.master.blocks`); :meth:`Master.close` terminates and frees every instance (see
   :meth:`cosim.fmi.unit.Unit.close`) and is called on every path by the context manager.
5. :meth:`Master.save_state` / :meth:`Master.restore_state` / :meth:`Master.free_state`:
   snapshots of a communication point to continue from (:mod:`cosim.master.snapshot`); the
   return map (:mod:`cosim.studies.returnmap`) restarts its perturbed runs from one.
"""

from __future__ import annotations

import ctypes
import logging
import math
import signal
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from quadcosim.cosim.config.scenario import InputEvent
from quadcosim.cosim.config.system import Connection, SystemConfig
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.fmi.port import Port, value_kind
from quadcosim.cosim.fmi.unit import Unit
from quadcosim.cosim.fmi.unit3 import open_unit
from quadcosim.cosim.master import checks
from quadcosim.cosim.master.engine import Engine
from quadcosim.cosim.master.exchange import (
    NUMERIC_KINDS,
    FreeInputs,
    Gather,
    InputGroup,
    column_names,
    free_inputs,
    input_groups,
    make_port,
    make_ports,
    non_finite_outputs,
    record_layout,
    recorded_blocks,
    recorded_variables,
    short_units,
)
from quadcosim.cosim.master.graph import dependencies, propagation_actions, settle
from quadcosim.cosim.master.loop import RunLoop, RunOutcome
from quadcosim.cosim.master.schemes import make_scheme
from quadcosim.cosim.master.snapshot import (
    MasterSnapshot,
    free_fmu_states,
    get_fmu_states,
    set_fmu_states,
)
from quadcosim.cosim.master.values import convert_start
from quadcosim.cosim.results.run_folder import column_dtype

log = logging.getLogger(__name__)

#: default experiment when neither system, scenario nor command line says (s)
DEFAULT_STOP_TIME = 10.0
DEFAULT_STEP = 1e-3


class Master:
    """Fixed-step co-simulation of the FMI 2.0 and 3.0 units of a system.

    Parameters
    ----------
    system : SystemConfig
        Units, connections, experiment.
    stop_time, step : float, optional
        Override the system's experiment (s). Without either, the stop time is the
        smallest ``DefaultExperiment stopTime`` of the units (else 10 s) and the step the
        smallest ``stepSize`` (else 1 ms).
    events : sequence of InputEvent, optional
        Scheduled input changes (scenario command profiles, pushes).
    inputs : InputTable, optional
        Input signals for unconnected inputs (``--input FILE.csv``, :mod:`cosim.master.inputs`),
        set at every communication point.

    Notes
    -----
    Use as a context manager (``with Master(cfg) as m: m.initialize(); m.run(...)``) so that
    every instance is terminated and freed however the run ends.
    """

    def __init__(self, system: SystemConfig, stop_time: float | None = None,
                 step: float | None = None, events: Sequence[InputEvent] = (),
                 inputs: Any = None) -> None:
        self.system = system
        self.units: dict[str, Unit] = {}
        for cfg in system.units.values():
            self.units[cfg.name] = open_unit(cfg.name, cfg.fmu, cfg.role)
        self.notes: list[str] = []
        self.t0 = float(system.start_time)
        self.h = checks.experiment_value(self.units, step, system.step, "stepSize",
                                         "communication step h", DEFAULT_STEP, self.notes)
        self.stop_time = checks.experiment_value(self.units, stop_time, system.stop_time,
                                                 "stopTime", "stop time", DEFAULT_STOP_TIME,
                                                 self.notes)
        self.tolerance = system.tolerance
        if self.stop_time <= self.t0:
            raise ConfigError(f"stop time {self.stop_time!r} s must be after the start time "
                              f"{self.t0!r} s")
        span = (self.stop_time - self.t0) / self.h
        if span < 1.0 - 1e-9:
            raise ConfigError(f"communication step h = {self.h!r} s is longer than the run "
                              f"from {self.t0!r} s to {self.stop_time!r} s: no step would be "
                              "taken")
        #: steps of length h; an off-grid stop time adds one shorter last step
        self.n_full = math.floor(span + 1e-9)
        rest = self.stop_time - (self.t0 + self.n_full * self.h)
        self.last_h = rest if rest > 1e-9 * self.h else self.h
        self.n_steps = self.n_full + (self.last_h != self.h)
        self.events = sorted(events, key=lambda e: e.time)
        self.inputs = inputs
        # set by check(): the resolved connections, the inputs they drive, start values, the
        # propagation order and the bound input signals
        self.connections: list[Connection] = []
        self.driven_inputs: checks.Driven = set()
        self._start: checks.StartValues = {}
        self._blocks: list[list[Unit]] = []
        self._loops: list[list[str]] = []
        self._loop_units: set[str] = set()
        self._feedthrough: dict[str, bool] = {}
        self.algebraic_loop = False
        self.has_feedthrough = False
        self._engine: Engine | None = None  # the exchange engine, when it can run this system
        self._input_specs: list[tuple] = []
        # set by initialize(): the exchange buffers (cosim.master.exchange)
        self.out_ports: dict[str, dict[str, Port]] = {}
        self.in_ports: dict[str, dict[str, Port]] = {}
        self._gathers: dict[str, tuple[list[Gather], list[Port]]] = {}
        self.free_inputs: FreeInputs = {}
        self._input_groups: list[InputGroup] = []
        self._recorded: dict[str, dict[str, list[str]]] = {}  # set by check()
        self.record_ports: dict[str, dict[str, Port]] = {}
        self.n = 0
        self.end_time: float | None = None  # set when a unit ends the simulation early
        self.state = "created"
        self.scheme = make_scheme(system.scheme, self, system.order)
        self._stop_requested: str | None = None
        #: set with _stop_requested, where the C loop of whole steps looks (blocks.py)
        self.stop_flag = ctypes.c_int(0)
        self._next_event = 0
        self.loop_time = 0.0
        self.record_time = 0.0

    # ================================================================ queries
    @property
    def time(self) -> float:
        """Current communication point t0 + n h (s); the stop time after a shorter last
        step; the end time the units reported when one of them ended the simulation."""
        if self.end_time is not None:
            return self.end_time
        return self.grid_time(self.n)

    def grid_time(self, n: int) -> float:
        """Communication point ``n``: t0 + n h, the stop time for a shorter last step (s)."""
        return self.t0 + n * self.h if n <= self.n_full else self.stop_time

    def unit_with_role(self, role: str) -> Unit | None:
        """The unit with ``role``, if any."""
        for u in self.units.values():
            if u.role == role:
                return u
        return None

    # ================================================================ checks
    def check(self) -> list[str]:
        """All checks before the first FMI call (:mod:`cosim.master.checks`); returns the
        notes it logged.

        Raises
        ------
        ConfigError, ContractError
            The first problem found, naming unit and variable.
        """
        system, units, notes = self.system, self.units, self.notes
        for u in units.values():  # a binary that cannot load here is named before anything
            u.check_binary()
        self.connections = checks.resolve_connections(system, units, notes)
        self.driven_inputs = driven = checks.driven_inputs(self.connections)
        checks.check_contracts(units)
        checks.check_driven(system, units, driven, notes)
        self._start = checks.start_values(system, units, driven, notes)
        checks.check_step(system, units, notes, h=self.h, last_h=self.last_h,
                          t_last=self.grid_time(self.n_full), stop_time=self.stop_time)
        checks.check_events(self.events, units, driven)
        self._recorded = self._resolve_records()
        deps = dependencies(units, self.connections)
        self._blocks, self._loops, self._feedthrough = deps.blocks, deps.loops, deps.feedthrough
        for loop in self._loops:
            notes.append(f"algebraic loop through the feedthrough of {', '.join(loop)}: "
                         "solved by Gauss-Seidel sweeps at every communication point")
        self.algebraic_loop = bool(self._loops)
        self.has_feedthrough = any(self._feedthrough.values())
        self._loop_units = {n for loop in self._loops for n in loop}
        self._input_specs = self.inputs.bind(self) if self.inputs is not None else []
        for note in notes:
            log.info("%s", note)
        self.state = "checked"
        return notes

    # ================================================================ initialization
    def initialize(self) -> None:
        """Instantiate, set up and initialize every unit (see the module docstring).

        The FMI 2.0 calling sequence: fmi2Instantiate; fmi2SetupExperiment; start values of
        variables with initial exact/approx; fmi2EnterInitializationMode; start values of
        inputs and the input signals at t0; outputs propagated to connected inputs until they
        settle (outputs are the only variables read in initialization mode);
        fmi2ExitInitializationMode; outputs read and propagated once more.
        """
        if self.state == "created":
            self.check()
        if self.state != "checked":
            raise CosimError(f"initialize() in state {self.state!r}")
        self.state = "initializing"
        units = list(self.units.values())
        for u in units:
            u.instantiate()
        for u in units:
            u.setup_experiment(self.t0, self.stop_time, self.tolerance)
            self._set_start_values(u, "instantiated")
        self._make_ports()
        for u in units:
            u.enter_initialization_mode()
            self._set_start_values(u, "initialization")
        self._apply_inputs(self.t0)
        self._settle([u for block in self._blocks for u in block], "initialization")
        for u in units:
            u.exit_initialization_mode()
        for u in units:
            self.get_outputs(u)
        self._apply_events(self.t0)
        self.propagate()  # inputs at t0 from the outputs after initialization, any scheme
        for u in units:
            u.stats.__init__()
        self._engine = Engine.for_master(self)
        self.n = 0
        self.state = "ready"

    def _set_start_values(self, u: Unit, phase: str) -> None:
        for kind, items in self._start[u.name][phase].items():
            u.set_values(kind, [vr for vr, _ in items], [val for _, val in items])

    def _resolve_records(self) -> dict[str, dict[str, list[str]]]:
        """The variables recorded on request (``[output] record``, ``--record``) that the
        default set does not hold already; unknown names are refused here."""
        system = self.system
        picked = recorded_variables(system, self.units, system.record)
        if not system.record_default:
            return picked
        out: dict[str, dict[str, list[str]]] = {}
        for unit, kinds in picked.items():
            u = self.units[unit]
            default = {v.name for v in u.outputs()} | {
                v.name for v in u.inputs() if (unit, v.name) not in self.driven_inputs}
            for kind, names in kinds.items():
                rest = [n for n in names if n not in default]
                if rest:
                    out.setdefault(unit, {})[kind] = rest
        return out

    def _make_ports(self) -> None:
        """Resolve value references once and build the buffers for the exchange (no FMI
        call: the free inputs start from their start values)."""
        self.out_ports, self.in_ports, self._gathers = make_ports(self.units, self.connections)
        self.free_inputs = free_inputs(self.system, self.units, self.driven_inputs)
        self._input_groups = input_groups(self._input_specs, self.free_inputs)
        #: unit -> call kind -> port of the variables recorded on request (read at each row)
        self.record_ports = {
            unit: {kind: make_port(self.units[unit], kind, names, "out")
                   for kind, names in kinds.items()}
            for unit, kinds in self._recorded.items()}

    def _settle(self, units: list[Unit], where: str) -> int:
        """Gauss-Seidel sweeps over ``units`` until their connected inputs settle
        (:func:`cosim.master.graph.settle`); returns the number of sweeps."""
        ports = [p for u in units for p in self.in_ports[u.name].values()]
        return settle(units, ports, self.set_inputs, self.get_outputs, where)

    # ================================================================ exchange
    def get_outputs(self, u: Unit) -> None:
        """Read all outputs of ``u`` into its output buffers; reject non-finite Reals."""
        for kind, port in self.out_ports[u.name].items():
            port.get()
            # v.v is finite iff every v is finite (or |v| > 1e154: then check element-wise)
            if kind == "Real" and not math.isfinite(port.values.dot(port.values)) and not (
                    np.isfinite(port.values).all()):
                raise non_finite_outputs(u, port)

    def set_inputs(self, u: Unit) -> None:
        """Copy connected outputs into the input buffers of ``u`` and set them."""
        gathers, ports = self._gathers[u.name]
        for src, src_idx, dst, dst_idx, check in gathers:
            if check is not None:  # inputs of a narrower type: values out of range raise
                check(src)
            if dst_idx is None:
                dst[:] = src[src_idx]  # (np.take with out= costs 5x more for these sizes)
            else:  # several sources of one type: scatter into the positions
                dst[dst_idx] = src[src_idx]
        for port in ports:
            port.set()

    def propagate(self) -> None:
        """Set every unit's connected inputs from the current outputs (dependency order).

        A feedthrough unit re-reads its outputs after its inputs are set; an algebraic loop is
        swept until its inputs settle (:meth:`_settle`).
        """
        ft = self._feedthrough
        for block in self._blocks:
            if len(block) == 1 and block[0].name not in self._loop_units:
                u = block[0]
                self.set_inputs(u)
                if ft[u.name]:
                    self.get_outputs(u)
            else:
                self._settle(block, f"t = {self.time:.9g} s")

    def propagate_actions(self) -> list[tuple[str, Unit]] | None:
        """:meth:`propagate` as actions for the exchange engine; None with algebraic loops."""
        return propagation_actions(self._blocks, self._loop_units, self._feedthrough)

    def _apply_events(self, t: float) -> bool:
        """Apply the input events due at communication point ``t``; whether any was."""
        applied = False
        tol = 1e-9 * self.h
        while self._next_event < len(self.events) and self.events[self._next_event].time <= t + tol:
            e = self.events[self._next_event]
            self._next_event += 1
            u = self.units[e.unit]
            v = u.variables[e.variable]
            value = convert_start(e.unit, v, e.value, "event")
            u.set_values(v.type, [v.valueReference], [value])
            free = self.free_inputs[e.unit].get(value_kind(v))
            if free and e.variable in free[0]:
                free[1][free[0].index(e.variable)] = value
            log.info("t = %.9g s: %s.%s = %r", t, e.unit, e.variable, value)
            applied = True
        return applied

    def _apply_inputs(self, t: float) -> None:
        """Set the input signals (``--input``) at communication point ``t``."""
        for u, kind, names, idx, signal_ in self._input_groups:
            values = signal_(t)
            u.set_values(kind, [u.variables[nm].valueReference for nm in names], values)
            buf = self.free_inputs[u.name][kind][1]
            for k, x in zip(idx, values, strict=True):
                buf[k] = x

    # ================================================================ stepping
    def step(self) -> float:
        """Take one communication step t_n -> t_{n+1}; returns t_{n+1} (s).

        Raises
        ------
        CosimError
            If the master is not ready or already failed/finished, or a check fails.
        FmuCallError
            If an FMU call returns Discard, Error or Fatal.
        """
        if self.state != "ready":
            raise CosimError(f"step() in state {self.state!r}: "
                             + ("call initialize() first" if self.state in ("created", "checked")
                                else "the run has ended"))
        if self.n >= self.n_steps:
            self.state = "finished"
            raise CosimError(f"step() past the stop time {self.stop_time} s")
        n, n_full = self.n, self.n_full
        t = self.t0 + n * self.h if n <= n_full else self.stop_time  # grid_time(n), inlined
        try:
            (self._engine or self.scheme).advance(t, self.h if n < n_full else self.last_h)
            return self._advanced()
        except Exception:
            self.state = "failed"
            raise

    def _advanced(self) -> float:
        """The rest of a step after the scheme's advance: the units' time, the input events
        and signals at t_{n+1}, the exchange; returns t_{n+1} (or where a unit ended the
        simulation)."""
        n = self.n + 1
        self.n = n
        t_next = self.t0 + n * self.h if n <= self.n_full else self.stop_time
        units = self.scheme.units
        for u in units:
            if u.terminated:
                return self._end_by_unit([v for v in units if v.terminated], t_next)
        for u in units:
            u.time = t_next
        self._apply_events(t_next)
        if self._input_groups:
            self._apply_inputs(t_next)
        (self._engine or self.scheme).exchange()
        return t_next

    def _end_by_unit(self, ended: list[Unit], t_next: float) -> float:
        """A unit ended the simulation (FMI 2.0: Discard with fmi2Terminated): the run ends
        at the earliest time such a unit reached; no input is set any more (the unit is in
        its stepFailed state, where FMI 2.0 allows only reading it and fmi2Terminate)."""
        first = min(ended, key=lambda u: u.last_successful_time)
        t_end = first.last_successful_time
        if math.isclose(t_end, t_next, rel_tol=0.0, abs_tol=1e-9 * self.h):
            t_end = t_next
        self.end_time = t_end
        self.state = "terminated"
        others = "" if t_end == t_next else (
            f"; the other units' values in the last row are those at t = {t_next:.9g} s")
        self.notes.append(f"unit(s) {', '.join(u.name for u in ended)} ended the simulation "
                          f"(fmi2Terminated) at t = {t_end:.9g} s{others}")
        log.info("%s", self.notes[-1])
        return t_end

    def run(self, recorder=None, monitors: Sequence = (),
            progress: Callable[[float], None] | None = None,
            progress_every: int = 100) -> RunOutcome:
        """Step to the stop time.

        Parameters
        ----------
        recorder : object with ``record(t)``, optional
            Called at t0 and every ``output_interval`` steps (see :mod:`cosim.results.run_folder`).
        monitors : sequence of objects with ``check(t) -> dict | None``
            Called after every step; a returned event dict with ``"stop": True`` ends the run.
            A monitor that also has ``bounds()`` (a list of ``(float64 buffer, index, lower,
            abs_upper)``: nothing to report while ``lower <= buffer[index]`` and
            ``|buffer[index]| <= abs_upper``) is called only after steps that leave them, and
            the steps in between may run in C (:mod:`cosim.master.blocks`).
        progress : callable, optional
            Called with the time every ``progress_every`` steps.

        Returns
        -------
        RunOutcome
            Never raises for a failed run: the error is in ``outcome.error``.
        """
        if self.state != "ready":
            raise CosimError(f"run() in state {self.state!r}")
        return RunLoop(self, recorder, monitors, progress, progress_every).run()

    def _on_stop_signal(self, signum: int, frame: Any) -> None:
        """SIGINT/SIGTERM set a stop flag (a second SIGINT raises KeyboardInterrupt)."""
        if self._stop_requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self._stop_requested = signal.Signals(signum).name
        self.stop_flag.value = 1

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to stop after the current step (thread-safe)."""
        self._stop_requested = reason
        self.stop_flag.value = 1

    def record_layout(self, kinds: Sequence[str] = NUMERIC_KINDS,
                      ) -> tuple[list[str], list[tuple[int, int, np.ndarray]]]:
        """Columns of the results (after ``time``) and the live buffers they come from.

        Every unit's outputs and unconnected inputs of the ``kinds`` (default: the numeric
        ones of results.csv; ``("String",)`` for strings.csv: Strings and Binaries; none with
        ``[output] record_default = false``), then the variables recorded on request; named
        by :func:`cosim.master.exchange.column_names`: bare FMI names for the units of
        :func:`cosim.master.exchange.short_units`, ``unit.name`` for the others.
        """
        return record_layout(self._recorded_blocks(kinds), short_units(self.system, self.units))

    def _recorded_blocks(self, kinds: Sequence[str]) -> list[tuple[str, list[str], np.ndarray]]:
        return recorded_blocks(self.units, self.out_ports, self.free_inputs, kinds,
                               self.record_ports, self.system.record_default)

    def column_table(self) -> list[dict[str, Any]]:
        """Every recorded column (results and strings) with its unit, FMI variable, type (an
        FMI 3.0 variable's FMI 3.0 type) and unit of measure; Enumerations with their items
        (``{value: name}``); a results column that is not float64 with its NumPy ``dtype``
        (:func:`cosim.results.run_folder.column_dtype`: integers, Booleans ``int64``, UInt64
        ``uint64``), by which :func:`~cosim.results.reading.read_run` reads it exactly."""
        out = []
        for kinds, file in ((NUMERIC_KINDS, "results"), (("String",), "strings")):
            blocks = self._recorded_blocks(kinds)
            columns = column_names([(u, names) for u, names, _ in blocks],
                                   short_units(self.system, self.units))
            pairs = [(u, nm, values.dtype) for u, names, values in blocks for nm in names]
            for column, (unit, name, dtype) in zip(columns, pairs, strict=True):
                v = self.units[unit].variables[name]
                entry = {"column": column, "file": file, "unit": unit, "variable": name,
                         "type": getattr(v, "fmi3_type", None) or v.type,
                         "causality": v.causality}
                if file == "results" and column_dtype(dtype) != "float64":
                    entry["dtype"] = column_dtype(dtype)
                if getattr(v, "unit", None):
                    entry["measure"] = v.unit
                items = getattr(getattr(v, "declaredType", None), "items", None)
                if v.type == "Enumeration" and items:
                    entry["items"] = {str(it.value): it.name for it in items}
                out.append(entry)
        return out

    def read_records(self) -> None:
        """Read the variables recorded on request into their ports (before each row)."""
        for ports in self.record_ports.values():
            for port in ports.values():
                port.get()

    # ================================================================ snapshots
    def _buffers(self) -> list[np.ndarray]:
        """Every exchange buffer of the master, in a fixed order."""
        out = [p.values for ports in self.out_ports.values() for p in ports.values()]
        out += [p.values for ports in self.in_ports.values() for p in ports.values()]
        out += [vals for kinds in self.free_inputs.values() for _, vals in kinds.values()]
        return out

    def save_state(self) -> MasterSnapshot:
        """Save the current communication point: every unit's FMU state and the buffers.

        Returns
        -------
        MasterSnapshot
            Restore it with :meth:`restore_state` (any number of times), release it with
            :meth:`free_state`. Continuing from a restored snapshot is bit-identical to
            continuing from the point where it was taken.

        Raises
        ------
        CosimError
            Before :meth:`initialize`, or when a unit does not declare
            ``canGetAndSetFMUstate``.
        FmuCallError
            When ``fmi2GetFMUstate`` fails.
        """
        if self.state not in ("ready", "finished"):
            raise CosimError(f"save_state() in state {self.state!r}: initialize() first")
        states = get_fmu_states(self.units.values())
        return MasterSnapshot(self.n, states, [b.copy() for b in self._buffers()],
                              self._next_event)

    def restore_state(self, snap: MasterSnapshot) -> None:
        """Return every unit and the master to ``snap`` (also after a failed step).

        A unit that returned Fatal cannot be restored (FMI 2.0 forbids any further call);
        one that returned Discard or Error is set back and may step again.
        """
        set_fmu_states(self.units.values(), snap.fmu_states, self.grid_time(snap.n))
        self.end_time = None
        for dst, src in zip(self._buffers(), snap.buffers, strict=True):
            dst[:] = src
        self.n = snap.n
        self._next_event = snap.next_event
        self._stop_requested = None
        self.stop_flag.value = 0
        self.state = "ready"

    def free_state(self, snap: MasterSnapshot) -> None:
        """Release the FMU states of ``snap`` (``fmi2FreeFMUstate``; never raises)."""
        free_fmu_states(self.units, snap.fmu_states)

    # ================================================================ cost
    def timing(self) -> dict[str, float]:
        """Mean wall time per communication step (microseconds), by unit and call."""
        n = max(self.n, 1)
        out: dict[str, float] = {}
        fmu_total = 0.0
        for u in self.units.values():
            s = u.stats
            for key, val in (("doStep", s.do_step), ("get", s.get), ("set", s.set)):
                out[f"{u.name}.{key}"] = 1e6 * val / n
                fmu_total += val
        out["record"] = 1e6 * self.record_time / n
        out["master"] = 1e6 * max(self.loop_time - fmu_total - self.record_time, 0.0) / n
        out["total"] = 1e6 * self.loop_time / n
        return out

    # ================================================================ clean-up
    def close(self) -> None:
        """Terminate and free every instance (never raises; see Unit.close)."""
        for u in self.units.values():
            u.close()
        if self.state not in ("failed",):
            self.state = "closed"

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
