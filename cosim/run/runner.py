"""One co-simulation run from configuration to run folder: what ``quadcosim run`` does.

A run folder holds

* ``system.toml``: the resolved system (absolute FMU paths, every connection explicit, all
  start values), which ``quadcosim run --system`` reads back;
* ``results.csv`` (or ``results.npy`` with ``[output] format = "npy"``; see
  :mod:`cosim.results.run_folder`), written as the run goes;
* ``summary.json``: written with ``"status": "running"`` before the first step and replaced
  at the end: scenario, experiment, wall time, real-time factor, fall event, metrics, per-step
  cost and, for a failed run, the error with unit, call and time;
* the figures of :mod:`cosim.viz.plots` (``*.png``).
"""

from __future__ import annotations

import json
import logging
import platform
import signal
import sys
import time as _time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from quadcosim.cosim.analysis.metrics import compute_metrics
from quadcosim.cosim.config.scenario import Scenario
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.errors import CosimError, FmuCallError
from quadcosim.cosim.fmi.contract_check import CONTRACTS, unit_contract
from quadcosim.cosim.master.core import Master, RunOutcome
from quadcosim.cosim.master.interrupts import install_stop_handler
from quadcosim.cosim.master.monitors import FallMonitor
from quadcosim.cosim.paths import results_dir
from quadcosim.cosim.results.reading import RunData, read_run
from quadcosim.cosim.results.run_folder import (
    SUMMARY_FILE,
    SYSTEM_FILE,
    BlockRecorder,
    make_recorder,
    write_json,
)

log = logging.getLogger(__name__)



class RunFailedError(CosimError):
    """The run failed after its folder was created; ``result`` tells where it is."""

    def __init__(self, message: str, result: RunResult) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class RunRequest:
    """What to run.

    Attributes
    ----------
    system : SystemConfig
        The system (with ``--plant``/``--controller``/``--set`` already applied).
    scenario : Scenario, optional
        Start values, events, metrics; its stop time and step apply unless given here.
    stop_time, step : float, optional
        Command-line overrides (s).
    out_dir : Path, optional
        Run folder (default ``results/<date>-<time>-<name>``).
    plots : bool
        Write the standard figures.
    overrides : dict
        ``UNIT.NAME -> value`` start values applied after the scenario's (``--set``: the
        command line wins over the scenario file).
    """

    system: SystemConfig
    scenario: Scenario | None = None
    stop_time: float | None = None
    step: float | None = None
    out_dir: Path | None = None
    plots: bool = True
    inputs: Any = None  # an InputTable (cosim.master.inputs) for unconnected inputs
    extra_summary: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)


@dataclass
class RunResult:
    """A run's folder, its summary and how it ended."""

    run_dir: Path
    summary: dict[str, Any]
    outcome: RunOutcome | None

    @property
    def status(self) -> str:
        return self.summary["status"]


def default_run_dir(name: str) -> Path:
    """``results/YYYYmmdd-HHMMSS-name`` (suffixed if it exists)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = results_dir() / f"{stamp}-{name}"
    p, i = base, 1
    while p.exists():
        i += 1
        p = base.with_name(f"{base.name}-{i}")
    return p


def run(request: RunRequest, progress: Callable[[float], None] | None = None) -> RunResult:
    """Check, initialize and run a system; write its run folder.

    Returns
    -------
    RunResult
        For completed, stopped (fall) and interrupted runs.

    Raises
    ------
    ConfigError
        Before anything is written, for every configuration problem.
    RunFailedError
        When an FMU call or a check during the run failed; the summary and the results up to
        the failure are in ``error.result.run_dir``.
    """
    sc = request.scenario
    system = request.system
    if sc is not None:
        sc.apply(system)
    for target, value in request.overrides.items():
        system.set_start(target, value, "--set")
    stop = request.stop_time if request.stop_time is not None else (
        sc.stop_time if sc else None)
    step = request.step if request.step is not None else (sc.step if sc else None)
    master = Master(system, stop_time=stop, step=step, events=sc.events if sc else (),
                    inputs=request.inputs)
    with master:
        master.check()
        for note in step_notes(master):  # said once, in the log and the summary's notes
            log.warning("%s", note)
            master.notes.append(note)
        name = sc.name if sc else system.name
        run_dir = Path(request.out_dir) if request.out_dir else default_run_dir(name)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / SYSTEM_FILE).write_text(_resolved(system, master).to_toml(), encoding="utf-8")
        summary = _summary_head(request, master, name)
        summary["status"] = "running"
        write_json(run_dir / SUMMARY_FILE, summary)
        result = RunResult(run_dir, summary, None)
        recorder = None
        wall0 = _time.perf_counter()
        try:
            try:
                with _deferred_signals() as pending:
                    master.initialize()
                if pending:
                    raise KeyboardInterrupt
            except KeyboardInterrupt:
                _finish(result, "interrupted", master, None, wall0, None, "initialization")
                return result
            except CosimError as exc:
                _finish(result, "failed", master, None, wall0, exc, "initialization")
                raise RunFailedError(f"{exc} (during initialization; summary in "
                                     f"{run_dir / SUMMARY_FILE})", result) from None
            columns, sources = master.record_layout()
            s_columns, s_sources = master.record_layout(("String",))
            summary["columns"] = master.column_table()
            write_json(run_dir / SUMMARY_FILE, summary)
            recorder = make_recorder(system.output_format, run_dir, columns, sources,
                                     string_columns=s_columns, string_sources=s_sources,
                                     keep=True)  # metrics and figures from memory
            monitors = [m for m in (FallMonitor.for_master(master, system.fall),) if m]
            if hasattr(progress, "set_span"):  # a progress bar learns the experiment
                progress.set_span(master.t0, master.stop_time)
            outcome = master.run(recorder, monitors, progress)
        finally:
            if recorder is not None:
                recorder.close()
    # instances are terminated and freed here
    result.outcome = outcome
    _finish(result, outcome.status, master, outcome, wall0, outcome.error, "stepping")
    if outcome.status != "failed" or recorder.rows > 1:
        _post(result, request, recorder)
    if outcome.status == "failed":
        last = recorder.last_time
        where = (f"results up to t = {last:.9g} s are in {recorder.path}"
                 if last is not None else f"no results; summary in {run_dir / SUMMARY_FILE}")
        raise RunFailedError(f"{outcome.error}; {where}", result)
    return result


@contextmanager
def _deferred_signals():
    """SIGINT and SIGTERM during the block are only noted (the yielded list gets them).

    The master handles both only while it steps. During initialization the FMUs' Python code
    runs on this thread, so a KeyboardInterrupt raised there would surface as an FMU that
    returned Fatal, and a SIGTERM ended the process with the summary still "running"; noted
    instead, the caller ends the run as interrupted once initialization is over.
    """
    pending: list[str] = []
    restore = install_stop_handler(lambda signum, frame: pending.append(
        signal.Signals(signum).name))
    try:
        yield pending
    finally:
        restore()


def _resolved(system: SystemConfig, master: Master) -> SystemConfig:
    import copy

    r = copy.deepcopy(system)
    r.connections = list(master.connections)
    r.auto_connect = False
    r.step, r.stop_time = master.h, master.stop_time
    return r


def _summary_head(request: RunRequest, master: Master, name: str) -> dict[str, Any]:
    sc = request.scenario
    ctrl = master.unit_with_role("controller")
    return {
        "name": name,
        "label": f"{name}: {ctrl.model_identifier}" if ctrl else name,
        "scenario": sc.name if sc else None,
        "scenario_file": str(sc.path) if sc and sc.path else None,
        "system": str(request.system.source) if request.system.source else None,
        "scheme": master.scheme.name,
        "scheme_description": master.scheme.description,
        "start_time": master.t0,
        "stop_time": master.stop_time,
        "step": master.h,
        "units": {u.name: {"fmu": str(u.path), "sha256": u.sha256, "role": u.role,
                           "model": u.model_identifier, "contract": _contract(u)}
                  for u in master.units.values()},
        "notes": list(master.notes),
        "host": _host(),
        "started": datetime.now().isoformat(timespec="seconds"),
        **request.extra_summary,
    }


def step_notes(master: Master) -> list[str]:
    """One note per unit whose ``DefaultExperiment`` step differs from the communication step
    the run uses."""
    out = []
    for u in master.units.values():
        h = u.default_step
        if h is not None and abs(h - master.h) > 1e-12 * max(h, master.h):
            out.append(f"unit '{u.name}' ({u.path.name}): its DefaultExperiment stepSize "
                       f"{h!r} s differs from the communication step {master.h!r} s of this "
                       "run (the system's, the scenario's or --step)")
    return out


def _contract(unit) -> str | None:
    """The robot contract (docs/contract.md) a role unit meets, by name."""
    robot = unit_contract(unit.md, unit.role) if unit.role in CONTRACTS else None
    return robot.name if robot else None


def _host() -> dict[str, str]:
    """Python, machine and, when an in-process FMU loaded it, which Exudyn module ran."""
    host = {"python": platform.python_version(), "machine": platform.machine()}
    exudyn = sys.modules.get("exudyn")
    if exudyn is not None:
        host["exudyn"] = (f"{getattr(exudyn, '__version__', '?')} "
                          f"({getattr(exudyn, '_compiledModuleName', 'exudynCPP')})")
    return host


def _finish(result: RunResult, status: str, master: Master, outcome: RunOutcome | None,
            wall0: float, error: BaseException | None, phase: str) -> None:
    s = result.summary
    loop = outcome.wall_time if outcome else 0.0
    sim = master.time - master.t0
    fall = next((e for e in (outcome.events if outcome else []) if e["kind"] == "fall"), None)
    s.update({
        "status": status,
        "end_time": master.time,
        "steps": master.n,
        "wall_time": _time.perf_counter() - wall0,
        "loop_wall_time": loop,
        "real_time_factor": sim / loop if loop > 0 else None,
        "fell": fall is not None,
        "fall": fall,
        "events": outcome.events if outcome else [],
        "timing_us_per_step": master.timing() if master.n else {},
        "notes": list(master.notes),
        "warnings": {f"{u.name}.{k}": n for u in master.units.values()
                     for k, n in u.stats.warnings.items()},
        "metrics": s.get("metrics", {}),
    })
    if error is not None:
        err: dict[str, Any] = {"message": str(error), "phase": phase,
                               "type": type(error).__name__}
        if isinstance(error, FmuCallError):
            err.update(unit=error.unit, call=error.call, time=error.time,
                       status=error.status_name)
        s["error"] = err
    if status == "interrupted":
        s["message"] = f"interrupted at t = {master.time:.9g} s"
    write_json(result.run_dir / SUMMARY_FILE, s)


def _post(result: RunResult, request: RunRequest, recorder: BlockRecorder | None = None,
          ) -> None:
    """Metrics and figures from the written results (each failure logged, not fatal): the
    rows the recorder kept, which are what reading the file back gives
    (:meth:`BlockRecorder.results`), else the file read back."""
    try:
        data = _results_in_memory(result.run_dir, recorder) or read_run(result.run_dir)
    except (OSError, ValueError) as exc:
        log.error("cannot read back %s: %s", result.run_dir, exc)
        return
    sc = request.scenario
    names = sc.metrics if sc else ["basic"]
    result.summary["metrics"] = compute_metrics(data, names, sc.metric_options if sc else {})
    data.summary = result.summary
    if request.plots:
        try:
            from quadcosim.cosim.viz.plots import plot_runs

            result.summary["figures"] = [p.name for p in plot_runs([data], result.run_dir)]
        except Exception as exc:  # a figure must never cost the results
            log.error("plots failed: %s", exc)
    write_json(result.run_dir / SUMMARY_FILE, result.summary)


def _results_in_memory(run_dir: Path, recorder: BlockRecorder | None) -> RunData | None:
    """The run as :func:`read_run` reads it, from the rows the recorder kept (None when it
    kept none: no C formatter, or a recorder that cannot)."""
    rows = recorder.results() if recorder is not None else None
    if rows is None:
        return None
    if len(rows) == 0:
        raise ValueError(f"{recorder.path}: no data rows")
    summary_path = run_dir / SUMMARY_FILE
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    return RunData(run_dir, rows, summary)
