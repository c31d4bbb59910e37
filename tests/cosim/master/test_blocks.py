"""Blocks of whole steps in C (``qc_steps``, :mod:`cosim.master.blocks`) against the master's
per-step path with the engine (``QUADCOSIM_BLOCKS=0``) and without it (``QUADCOSIM_ENGINE=0``):
the same results file byte for byte, the same events, progress, warnings and failures, and
Python taking over exactly where a step needs it."""

from __future__ import annotations

import json
import os
import signal
import threading

import pytest
from fmus import BUILD_DIR, SOURCES
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import InputEvent, Scenario
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.export.builder import FmuSpec, build_fmu
from quadcosim.cosim.master import blocks
from quadcosim.cosim.master.blocks import BLOCKS_ENV, R_END, R_STATUS, R_STOP, BlockRunner
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.engine import ENGINE_ENV
from quadcosim.cosim.master.monitors import FallMonitor
from quadcosim.cosim.results.run_folder import make_recorder
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run

#: the master's three ways of stepping
MODES = {"blocks": {}, "steps": {BLOCKS_ENV: "0"}, "python": {ENGINE_ENV: "0"}}


def in_modes(monkeypatch, fn):
    """``fn(mode)`` under each of :data:`MODES`."""
    out = {}
    for mode, env in MODES.items():
        for name in (BLOCKS_ENV, ENGINE_ENV):
            monkeypatch.delenv(name, raising=False)
        for name, value in env.items():
            monkeypatch.setenv(name, value)
        out[mode] = fn(mode)
    return out


class Counted:
    """Counts the master's Python steps and the C loop's calls and returns."""

    def __init__(self, monkeypatch):
        self.steps, self.reasons = 0, []
        step, run_to = Master.step, BlockRunner.run_to

        def counted_step(m):
            self.steps += 1
            return step(m)

        def counted_run_to(runner, n_end):
            reason = run_to(runner, n_end)
            self.reasons.append(reason)
            return reason

        monkeypatch.setattr(Master, "step", counted_step)
        monkeypatch.setattr(BlockRunner, "run_to", counted_run_to)


def test_trot_with_events_and_progress(plant_fmu, tmp_path, monkeypatch):
    """Input events off the grid, on it and 1e-13 s before a point (applied there), rows every
    third step, progress every 100 steps (the runner's)."""
    counts = {}

    def trot(mode):
        system = load_system("trot")
        system.output_interval = 3
        sc = Scenario("events", stop_time=0.4, step=1e-3, events=[
            InputEvent(0.1234, "plant", "F_ext[2]", 30.0),
            InputEvent(0.2, "plant", "F_ext[2]", -20.0),
            InputEvent(0.3 - 1e-13, "plant", "F_ext[2]", 0.0)])
        seen: list[float] = []
        counts[mode] = Counted(monkeypatch)
        result = run(RunRequest(system=system, scenario=sc, out_dir=tmp_path / mode,
                                plots=False), progress=seen.append)
        monkeypatch.undo()  # the counters (and the mode's environment: set again by in_modes)
        summary = result.summary
        return ((tmp_path / mode / "results.csv").read_bytes(), seen,
                summary["status"], summary["end_time"], summary["metrics"])

    out = in_modes(monkeypatch, trot)
    assert out["blocks"] == out["steps"] == out["python"]
    data, seen, status, end, _ = out["blocks"]
    assert status == "completed" and end == 0.4
    assert seen == [pytest.approx(0.1 * k, abs=1e-12) for k in range(1, 5)]
    assert data.count(b"\n") == 1 + 1 + 400 // 3  # header, t0, every third step
    # Python stepped only the steps that apply an event (to 0.124, 0.2 and 0.3 s); the C loop
    # all others
    assert counts["blocks"].steps == 3 and counts["steps"].steps == 400
    assert counts["blocks"].reasons.count(R_END) >= 4  # at each progress report at least


def test_results_npy_in_blocks(plant_fmu, tmp_path, monkeypatch):
    """The rows the C loop puts into the recorder's block are the cells ``record`` copies:
    results.npy (every bit of every cell) the same bytes."""
    def npy(mode):
        system = load_system("trot")
        system.output_format = "npy"
        run(RunRequest(system=system, stop_time=0.3, out_dir=tmp_path / mode, plots=False))
        return (tmp_path / mode / "results.npy").read_bytes()

    out = in_modes(monkeypatch, npy)
    assert out["blocks"] == out["steps"] == out["python"] and len(out["blocks"]) > 300 * 8


def test_a_fall_stops_the_run_at_the_same_step(plant_fmu, test_fmus, tmp_path, monkeypatch):
    limp = {f"K[{i + 1}]": 0.0 for i in range(12)} | {f"D[{i + 1}]": 0.0 for i in range(12)}

    def fall(mode):
        cfg = system_from_dict({"stop_time": 2.0, "step": 1e-3, "units": {
            "plant": {"fmu": str(plant_fmu), "role": "plant"},
            "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller",
                           "start": limp}}})
        s = run(RunRequest(cfg, out_dir=tmp_path / mode, plots=False)).summary
        return (tmp_path / mode / "results.csv").read_bytes(), s["status"], s["fall"], \
            s["end_time"]

    out = in_modes(monkeypatch, fall)
    assert out["blocks"] == out["steps"] == out["python"]
    _, status, event, end = out["blocks"]
    assert status == "stopped" and "body height q[3]" in event["message"]
    assert 0.05 < end < 2.0


def test_fall_monitor_bounds_say_when_it_would_report(plant_fmu):
    with Master(load_system("trot")) as m:
        m.initialize()
        mon = FallMonitor.for_master(m, m.system.fall)
        bounds = mon.bounds()
        assert [(i, lo, up) for _, i, lo, up in bounds] == [
            (mon.height[1], m.system.fall.min_height, float("inf")),
            *((i, float("-inf"), m.system.fall.max_tilt) for _, i in mon.tilts)]
        assert all(buf is mon.values for buf, *_ in bounds)
        mon.fell_at = 0.5
        assert mon.bounds() == []


def _status_run(status_fmu, tmp_path, name, status):
    cfg = system_from_dict({"stop_time": 0.2, "step": 1e-3, "units": {
        "st": {"fmu": str(status_fmu), "start": {"status": status, "fail_time": 0.05}}}})
    try:
        run(RunRequest(cfg, out_dir=tmp_path / name, plots=False))
        message = None
    except RunFailedError as exc:
        message = str(exc).replace(str(tmp_path / name), "DIR")
    summary = json.loads((tmp_path / name / "summary.json").read_text())
    return (message, summary.get("warnings"), summary.get("error"), summary["end_time"],
            (tmp_path / name / "results.csv").read_bytes())


@pytest.mark.parametrize("status", [1, 2, 3, 4])
def test_statuses_mid_block_are_handled_as_per_step(status_fmu, tmp_path, monkeypatch, status):
    """Warning (counted, the run goes on), Discard, Error, Fatal from fmi2DoStep at 0.05 s in
    the middle of a block of steps: Python takes that step over."""
    counts: dict = {}

    def counted(mode):
        counts[mode] = Counted(monkeypatch)
        out = _status_run(status_fmu, tmp_path, mode, status)
        monkeypatch.undo()
        return out

    out = in_modes(monkeypatch, counted)
    assert out["blocks"] == out["steps"] == out["python"]
    # in C but the steps with another status than OK, which Python took over
    assert counts["blocks"].steps == 0 and R_STATUS in counts["blocks"].reasons
    message, warnings, error, end, _ = out["blocks"]
    if status == 1:
        assert message is None and warnings == {"st.fmi2DoStep": 150} and end == 0.2
    else:
        assert message.startswith(f"unit 'st': fmi2DoStep at t = 0.05 s returned "
                                  f"{['', '', 'Discard', 'Error', 'Fatal'][status]}: ")
        assert error["call"] == "fmi2DoStep" and end == pytest.approx(0.05)


def test_messages_logged_mid_block_leave_the_error_its_own(status_fmu, tmp_path, monkeypatch):
    """QcStatus logs an Error message at every step from 0.05 s while returning OK, then
    returns Error at 0.1 s: the C loop hands back before each program after a message (the
    marks), so the error names the failing call's message only, as the per-step path does."""
    out = in_modes(monkeypatch, lambda mode: _status_run(status_fmu, tmp_path, mode, -3))
    assert out["blocks"] == out["steps"] == out["python"]
    message = out["blocks"][0]
    assert message.startswith("unit 'st': fmi2DoStep at t = 0.1 s returned Error: QcStatus "
                              "logs status 3 at t = 0.100000 s and returns it")
    assert "at t = 0.099000 s" not in message


@pytest.fixture(scope="module")
def status_py_fmu():
    """QcStatusPy (tests/fmus/qc_status_py_fmu.py): the status its input ``mode`` asks for."""
    return build_fmu(FmuSpec(SOURCES / "qc_status_py_fmu.py", ()), BUILD_DIR)


def _py_run(fmu, tmp_path, counts, monkeypatch, mode, stop_time, events=()):
    cfg = system_from_dict({"stop_time": stop_time, "step": 1e-3,
                            "units": {"st": {"fmu": str(fmu)}}})
    counts[mode] = Counted(monkeypatch)
    sc = Scenario("st", events=list(events))
    s = run(RunRequest(cfg, scenario=sc, out_dir=tmp_path / mode, plots=False)).summary
    monkeypatch.undo()
    return (tmp_path / mode / "results.csv").read_bytes(), s["status"], s["end_time"]


def test_a_unit_that_ends_the_simulation_mid_block(status_py_fmu, tmp_path, monkeypatch):
    """mode 6 from 0.3125 s (applied at 0.313 s): the next fmi2DoStep, in the C loop, returns
    Discard with fmi2Terminated; Python ends the run there."""
    counts: dict = {}
    out = in_modes(monkeypatch, lambda mode: _py_run(
        status_py_fmu, tmp_path, counts, monkeypatch, mode, 1.0,
        [InputEvent(0.3125, "st", "mode", 6)]))
    assert out["blocks"] == out["steps"] == out["python"]
    assert out["blocks"][1:] == ("terminated", 0.313)
    assert counts["blocks"].reasons[-1] == R_STATUS
    assert counts["blocks"].steps == 1  # the event's step


def test_a_shorter_last_step_is_python_s(status_py_fmu, tmp_path, monkeypatch):
    counts: dict = {}
    out = in_modes(monkeypatch, lambda mode: _py_run(
        status_py_fmu, tmp_path, counts, monkeypatch, mode, 0.1005))
    assert out["blocks"] == out["steps"] == out["python"]
    assert out["blocks"][1:] == ("completed", 0.1005)
    assert out["blocks"][0].splitlines()[-1].startswith(b"0.1005,")
    assert counts["blocks"].steps == 1 and counts["steps"].steps == 101


def test_the_stop_flag_ends_a_block(plant_fmu, tmp_path):
    """The C loop looks at the stop flag before every step: set, it returns at once; a stop
    requested from another thread ends a run in its C loop."""
    with Master(load_system("trot"), stop_time=0.2) as m:
        m.initialize()
        runner = BlockRunner.for_run(m, None, [])
        assert runner is not None
        assert runner.run_to(50) == R_END and m.n == 50
        m.request_stop("test")
        assert runner.run_to(100) == R_STOP and m.n == 50
        m.stop_flag.value = 0
        assert runner.run_to(100) == R_END and m.n == 100
        assert m.units["plant"].time == pytest.approx(0.1, abs=1e-15)
    with Master(load_system("trot"), stop_time=60.0) as m:
        m.initialize()
        threading.Timer(0.3, m.request_stop, ("from a thread",)).start()
        out = m.run()
    assert out.status == "interrupted" and 0 < out.steps < 60_000


def test_when_python_steps_instead(plant_fmu, strict_fmus, tmp_path, monkeypatch):
    """Input signals, a monitor without bounds, a recorder of strings or of variables read on
    request, or QUADCOSIM_BLOCKS=0: no C loop."""
    with Master(load_system("trot")) as m:
        m.initialize()
        columns, sources = m.record_layout()
        rec = make_recorder("csv", tmp_path, columns, sources)
        try:
            assert BlockRunner.for_run(m, rec, []) is not None
            assert BlockRunner.for_run(m, rec, [object()]) is None  # check() only
            monkeypatch.setenv(BLOCKS_ENV, "0")
            assert BlockRunner.for_run(m, rec, []) is None
        finally:
            rec.close()
    monkeypatch.delenv(BLOCKS_ENV)
    strings = system_from_dict({"stop_time": 0.1, "step": 0.01, "units": {
        "a": {"fmu": str(strict_fmus["QcStrict"])}}})
    with Master(strings) as m:
        m.initialize()
        columns, sources = m.record_layout()
        s_columns, s_sources = m.record_layout(("String",))
        assert s_columns
        (tmp_path / "s").mkdir()
        rec = make_recorder("csv", tmp_path / "s", columns, sources, string_columns=s_columns,
                            string_sources=s_sources)
        try:
            assert BlockRunner.for_run(m, rec, []) is None
        finally:
            rec.close()


def test_the_interface_names_every_phase_and_reason():
    assert blocks.PHASES == (0, 1, 2) and blocks.REASONS == (0, 1, 2, 3, 4, 5, 6)


def test_the_c_loop_yields_to_python(plant_fmu, monkeypatch):
    """Every YIELD_SECONDS of wall time the C loop hands back (and goes on), never before a
    step of its own: with 1 ns, after every step."""
    monkeypatch.setattr(blocks, "YIELD_SECONDS", 1e-9)
    with Master(load_system("trot"), stop_time=0.1) as m:
        m.initialize()
        runner = BlockRunner.for_run(m, None, [])
        calls = []
        steps = runner._steps
        runner._steps = lambda ref: calls.append(1) or steps(ref)
        assert runner.run_to(100) == R_END and m.n == 100
    assert len(calls) == 100  # a step a call; the last one ends at n_end


def test_sigint_stops_a_run_of_plain_c_units(tmp_path):
    """Units of plain C run no Python: SIGINT's handler runs when the C loop yields, and the run
    ends as interrupted, long before its stop time."""
    from quadcosim.cosim.export.builder import FMU_SPECS

    ctrl = build_fmu(FMU_SPECS["standpd"])
    system = system_from_dict({"stop_time": 2000.0, "step": 1e-3,
                               "units": {"c": {"fmu": str(ctrl)}}})
    with Master(system) as m:
        m.initialize()
        assert BlockRunner.for_run(m, None, []) is not None
        threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
        out = m.run()
    assert out.status == "interrupted" and 0 < out.steps < m.n_steps
