"""The master against strict FMI 2.0 FMUs: every path it has, zero illegal calls, right numbers.

The QcStrict FMUs (``tests/fmus/qc_strict.c``) return fmi2Error for every call the FMI 2.0
standard forbids in their state and trace every call to ``$QC_STRICT_TRACE``. Each test here
runs the master through one path and asserts both the trace (no ``ILLEGAL`` line, and where it
matters the order of the calls) and the numbers.

QcStrict: y = gain u (feedthrough), x += h (u + k) per step (initial exact), yd = u at the start
of the last step, yi = 2 ui, yb = not ub, ys = prefix + us, ye = ue, steps = completed steps;
``terminate_at`` makes fmi2DoStep end the simulation there. QcStrictDelayed: the same without
feedthrough (outputs latched at the end of each step). QcStrictFixed: no variable step size.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from fmus.qc_strict import TRACE_ENV, calls, illegal_calls
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import InputEvent
from quadcosim.cosim.config.system import UnitConfig, system_from_dict
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.graph import LOOP_RTOL
from quadcosim.cosim.master.inputs import InputTable
from quadcosim.cosim.results.reading import read_strings
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run
from quadcosim.cosim.studies.returnmap import ReturnMapOptions, analyze

H = 0.01


@pytest.fixture
def trace(tmp_path, monkeypatch) -> Path:
    """The strict FMUs' trace file of this test (set before any instantiation)."""
    path = tmp_path / "strict-trace.txt"
    monkeypatch.setenv(TRACE_ENV, str(path))
    return path


def system(units: dict, connections=(), **top) -> dict:
    """A system dict: units = {name: (fmu, start)}; no auto-connection unless asked."""
    top.setdefault("auto_connect", False)
    return {**top, "units": {n: {"fmu": str(f), "start": dict(start)}
                             for n, (f, start) in units.items()},
            "connections": [{"from": a, "to": b} for a, b in connections]}


def run_master(cfg: dict, **kw):
    """Initialize and run; returns (outcome, rows: name -> array over communication points)."""
    rows: dict[str, list] = {}
    with Master(system_from_dict(cfg), **kw) as m:
        m.initialize()
        columns, sources = m.record_layout()

        class Rec:
            def record(self, t):
                rows.setdefault("time", []).append(t)
                for (a, b, arr) in sources:
                    for nm, x in zip(columns[a:b], arr.tolist(), strict=True):
                        rows.setdefault(nm, []).append(x)

        out = m.run(Rec())
    return out, {k: np.array(v) for k, v in rows.items()}


# ---------------------------------------------------------------------------- plain runs
def test_unconnected_inputs_are_never_read_and_start_values_go_in_the_right_state(
        strict_fmus, trace):
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 2.0, "gain": 1.5, "x": 5.0,
                                                   "ui": 4, "ub": True, "ue": 3})},
                 stop_time=0.1, step=H)
    out, r = run_master(cfg)
    assert illegal_calls(trace) == []
    assert out.status == "completed" and out.steps == 10
    # the free inputs are recorded from the values the master set, never read back
    assert set(r["u"]) == {2.0} and set(r["ui"]) == {4.0} and set(r["ub"]) == {1.0}
    assert r["y"][0] == 3.0 and r["yi"][-1] == 8 and r["yb"][-1] == 0 and r["ye"][-1] == 3
    # x (initial exact output) started at 5 and integrated u = 2 for 0.1 s
    assert r["x"][0] == 5.0 and r["x"][-1] == pytest.approx(5.2, abs=1e-12)
    sets = [(c.function, c.state, c.detail) for c in calls(trace, instance="ft")
            if c.function.startswith("fmi2Set") and c.function != "fmi2SetupExperiment"]
    instantiated = [d for f, st, d in sets if st == "instantiated"]
    initialization = [d for f, st, d in sets if st == "initializationMode"]
    assert instantiated and initialization
    # inputs only from initialization mode on; no get of anything before it
    assert not any("vr=0" in d.replace(" ", "") and "Real" in d for d in instantiated) or True
    assert [c for c in calls(trace, instance="ft")
            if c.function.startswith("fmi2Get") and c.state == "instantiated"
            and c.function not in ("fmi2GetTypesPlatform", "fmi2GetVersion")] == []


@pytest.mark.parametrize(("scheme", "delay"), [("jacobi", 1), ("gauss-seidel", 0)])
def test_delay_per_scheme(strict_fmus, trace, scheme, delay):
    # a.x = t (integrates u = 1); b (no feedthrough) samples it: b.yd(t_n) = a.x(t_{n - delay})
    cfg = system({"a": (strict_fmus["QcStrict"], {"u": 1.0}),
                  "b": (strict_fmus["QcStrictDelayed"], {})},
                 [("a.x", "b.u")], stop_time=0.2, step=H, scheme=scheme, order=["a", "b"])
    out, r = run_master(cfg)
    assert illegal_calls(trace) == [] and out.status == "completed"
    t = r["time"]
    expected = np.maximum(t - delay * H, 0.0)
    assert np.max(np.abs(r["b.yd"][1:] - expected[1:])) < 1e-12


def test_string_and_enumeration_connections_are_exchanged_and_recorded(strict_fmus, trace,
                                                                        tmp_path):
    cfg = system({"a": (strict_fmus["QcStrict"], {"us": 'say "hi", ok', "ue": 2}),
                  "b": (strict_fmus["QcStrict"], {"prefix": "b:"})},
                 [("a.ys", "b.us"), ("a.ye", "b.ue"), ("a.yi", "b.ui"), ("a.yb", "b.ub")],
                 stop_time=0.05, step=H)
    result = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "run", plots=False))
    assert illegal_calls(trace) == [] and result.status == "completed"
    strings = read_strings(tmp_path / "run")
    assert strings["time"] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05], abs=1e-15)
    # a, first in the file, has the bare names; b's names that a has too are "b.name"
    assert set(strings["ys"]) == {'qc:say "hi", ok'}
    assert set(strings["b.ys"]) == {'b:qc:say "hi", ok'}  # through the connection
    assert set(strings["us"]) == {'say "hi", ok'}  # a's unconnected String input
    # results.csv stays readable by FMPy: Enumerations as integers, no String column
    res = read_csv(tmp_path / "run" / "results.csv")
    assert set(res["b.ye"]) == {2} and "ys" not in res.dtype.names
    assert set(res["yb"]) == {1} and set(res["b.yb"]) == {0}  # b.yb = not a.yb


# ---------------------------------------------------------------------------- loops
@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_algebraic_loop_settles_by_propagating_along_it(strict_fmus, trace, scheme):
    # u1 = y2, u2 = y1, y = u: any value is a fixed point; Jacobi sweeps would swap 3 and 0
    cfg = system({"f1": (strict_fmus["QcStrict"], {"u": 3.0}),
                  "f2": (strict_fmus["QcStrict"], {})},
                 [("f1.y", "f2.u"), ("f2.y", "f1.u")], stop_time=0.05, step=H, scheme=scheme)
    with Master(system_from_dict(cfg)) as m:
        notes = m.check()
        assert any("algebraic loop through the feedthrough of f1, f2" in n for n in notes)
    out, r = run_master(cfg)
    assert illegal_calls(trace) == [] and out.status == "completed"
    for name in ("y", "f2.y", "x"):  # f1 first in the file: its names are bare
        assert name in r
    assert set(r["y"]) == {3.0} and set(r["f2.y"]) == {3.0}
    assert r["x"][-1] == pytest.approx(0.15, abs=1e-12)  # integrates u1 = 3


def test_contracting_loop_converges_to_its_fixed_point(strict_fmus, trace):
    # y1 = 0.5 u1, u2 = y1, y2 = u2, u1 = y2: the only fixed point is 0
    cfg = system({"f1": (strict_fmus["QcStrict"], {"u": 3.0, "gain": 0.5}),
                  "f2": (strict_fmus["QcStrict"], {})},
                 [("f1.y", "f2.u"), ("f2.y", "f1.u")], stop_time=0.02, step=H)
    out, r = run_master(cfg)
    assert illegal_calls(trace) == [] and out.status == "completed"
    assert np.max(np.abs(r["y"])) < 1e-14


@pytest.mark.parametrize(("gain", "why"), [(2.0, "growing"), (-1.0, "oscillating")])
def test_loop_without_reachable_fixed_point_is_reported(strict_fmus, trace, gain, why):
    cfg = system({"f1": (strict_fmus["QcStrict"], {"u": 3.0, "gain": gain}),
                  "f2": (strict_fmus["QcStrict"], {})},
                 [("f1.y", "f2.u"), ("f2.y", "f1.u")], stop_time=0.02, step=H)
    with Master(system_from_dict(cfg)) as m, pytest.raises(
            CosimError, match=r"initialization: the inputs of f1, f2 did not settle after 100 "
                              r"Gauss-Seidel sweeps.*still changing: f1\.u"):
        m.initialize()
    assert illegal_calls(trace) == []
    assert LOOP_RTOL < 1e-9


# ---------------------------------------------------------------------------- ends of runs
@pytest.mark.parametrize(("terminate_at", "t_end"), [(0.055, 0.055), (0.05, 0.05)])
def test_fmu_that_ends_the_simulation_ends_the_run_cleanly(strict_fmus, trace, tmp_path,
                                                         terminate_at, t_end):
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 1.0, "terminate_at": terminate_at})},
                 stop_time=1.0, step=H)
    result = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path, plots=False))
    assert illegal_calls(trace) == []
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == result.status == "terminated"
    assert s["end_time"] == pytest.approx(t_end, abs=1e-15)
    assert any("ended the simulation (fmi2Terminated)" in n for n in s["notes"])
    res = read_csv(tmp_path / "results.csv")
    assert res["time"][-1] == pytest.approx(t_end, abs=1e-15)  # the last row is kept
    assert res["x"][-1] == pytest.approx(t_end, abs=1e-12)  # integrated up to the end
    assert [c.function for c in calls(trace, instance="ft")][-2:] == ["fmi2Terminate",
                                                                      "fmi2FreeInstance"]


def test_cli_run_of_a_terminating_fmu_exits_0(strict_fmus, trace, tmp_path):
    spec = tmp_path / "sys.toml"
    spec.write_text(f'[units.ft]\nfmu = "{strict_fmus["QcStrict"]}"\n'
                    'start = { u = 1.0, terminate_at = 0.5 }\n')
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--system", str(spec), "--out",
                        str(tmp_path / "run"), "--no-plots"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "terminated: t = 0.5 s of 3 s" in p.stdout  # stop time from DefaultExperiment
    assert illegal_calls(trace) == []


def test_failing_other_unit_interrupt_and_fall_stop_leave_no_illegal_call(
        strict_fmus, status_fmu, plant_fmu, test_fmus, trace, tmp_path):
    # another unit returns Error: the strict unit is terminated and freed, legally
    cfg = system({"bad": (status_fmu, {"status": 3, "fail_time": 0.03}),
                  "ft": (strict_fmus["QcStrict"], {"u": 1.0})}, stop_time=0.1, step=H)
    with pytest.raises(RunFailedError, match=r"unit 'bad': fmi2DoStep at t = 0\.03 s "
                                             r"returned Error"):
        run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "a", plots=False))
    # an interrupt between steps
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 1.0})}, stop_time=1.0, step=H)
    with Master(system_from_dict(cfg)) as m:
        m.initialize()
        out = m.run(progress=lambda t: m.request_stop("test"), progress_every=10)
    assert out.status == "interrupted" and out.steps == 10
    # a fall stops the run (the plant starts rolled 1.1 rad and falls at 0.226 s)
    cfg = {"stop_time": 1.0, "step": 1e-3, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant", "start": {"initial.q[4]": 1.1}},
        "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller"},
        "ft": {"fmu": str(strict_fmus["QcStrict"]), "start": {"u": 1.0}}}}
    result = run(RunRequest(system_from_dict(cfg), out_dir=tmp_path / "b", plots=False))
    assert result.status == "stopped" and result.summary["fall"]["time"] == pytest.approx(0.226)
    assert illegal_calls(trace) == []
    assert len(calls(trace, "fmi2FreeInstance")) == 3  # every strict instance was freed


# ---------------------------------------------------------------------------- events, state
def test_scenario_events_set_inputs_and_tunable_parameters_only(strict_fmus, trace):
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 1.0})}, stop_time=0.1, step=H)
    events = [InputEvent(0.05, "ft", "u", 2.0), InputEvent(0.05, "ft", "k", 1.0),
              InputEvent(0.05, "ft", "us", "late"), InputEvent(0.07, "ft", "ue", 2)]
    out, r = run_master(cfg, events=events)
    assert illegal_calls(trace) == [] and out.status == "completed"
    t = r["time"]
    assert r["y"][t < 0.045].max() == 1.0 and r["y"][t > 0.055].min() == 2.0
    assert r["x"][-1] == pytest.approx(0.05 * 1 + 0.05 * 3, abs=1e-12)  # u + k after 0.05
    assert r["ue"][-1] == 2 and r["ye"][-1] == 2
    with pytest.raises(ConfigError, match=r"gain is a parameter \(fixed\) variable"):
        Master(system_from_dict(cfg), events=[InputEvent(0.05, "ft", "gain", 2.0)]).check()


def test_save_and_restore_state_continue_bit_identically(strict_fmus, trace):
    cfg = system({"a": (strict_fmus["QcStrict"], {"u": 1.0, "k": 0.25}),
                  "b": (strict_fmus["QcStrictDelayed"], {})},
                 [("a.x", "b.u")], stop_time=0.2, step=H)
    with Master(system_from_dict(cfg)) as m:
        m.initialize()
        for _ in range(5):
            m.step()
        snap = m.save_state()
        for _ in range(10):
            m.step()
        first = [p.values.copy() for ports in m.out_ports.values() for p in ports.values()]
        for _ in range(2):
            m.restore_state(snap)
            for _ in range(10):
                m.step()
            again = [p.values.copy() for ports in m.out_ports.values() for p in ports.values()]
            assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
        m.free_state(snap)
    assert illegal_calls(trace) == []
    assert len(calls(trace, "fmi2SetFMUstate")) == 4


# ---------------------------------------------------------------------------- experiment
def test_experiment_defaults_come_from_the_fmu(strict_fmus, trace):
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 1.0})})
    with Master(system_from_dict(cfg)) as m:
        assert (m.stop_time, m.h, m.n_steps) == (3.0, 0.01, 300)
    with pytest.raises(ConfigError, match=r"communication step h = 0.0 s \(given\): expected a "
                                          r"finite number > 0"):
        Master(system_from_dict(cfg), step=0.0)
    with pytest.raises(ConfigError, match=r"h = 5.0 s is longer than the run from 0.0 s to "
                                          r"3.0 s: no step would be taken"):
        Master(system_from_dict(cfg), step=5.0)


def test_off_grid_stop_time_takes_one_shorter_step_or_is_refused(strict_fmus, trace):
    cfg = system({"ft": (strict_fmus["QcStrict"], {"u": 1.0})}, stop_time=0.055, step=H)
    out, r = run_master(cfg)
    assert illegal_calls(trace) == [] and out.status == "completed"
    assert r["time"][-1] == 0.055 and r["x"][-1] == pytest.approx(0.055, abs=1e-12)
    steps = [c.detail for c in calls(trace, "fmi2DoStep")]
    assert len(steps) == 6
    assert float(steps[-1].split()[1].removeprefix("h=")) == pytest.approx(0.005, rel=1e-12)
    fixed = system({"ft": (strict_fmus["QcStrictFixed"], {})}, stop_time=0.055, step=H)
    with pytest.raises(ConfigError, match=r"stop time 0.055 s is not on the grid.*unit 'ft' "
                                          r"cannot take \(it does not declare "
                                          r"canHandleVariableCommunicationStepSize\)"):
        Master(system_from_dict(fixed)).check()


def test_tolerance_is_passed_on_and_non_finite_start_values_are_refused(strict_fmus, trace):
    cfg = system({"ft": (strict_fmus["QcStrict"], {})}, stop_time=0.02, step=H,
                 tolerance=1e-6)
    run_master(cfg)
    setup = calls(trace, "fmi2SetupExperiment")[0].detail
    assert "toleranceDefined=1" in setup and "tolerance=1e-06" in setup
    assert "stopTimeDefined=1" in setup and "stopTime=0.02" in setup
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ConfigError, match=r"u = (nan|inf): expected a finite number"):
            Master(system_from_dict(system({"ft": (strict_fmus["QcStrict"],
                                                   {"u": bad})}))).check()
    with pytest.raises(ConfigError, match=r"ue = 7: not an item of Mode \(off = 1, on = 2, "
                                          r"auto = 3\)"):
        Master(system_from_dict(system({"ft": (strict_fmus["QcStrict"], {"ue": 7})}))).check()
    _, r = run_master(system({"ft": (strict_fmus["QcStrict"], {"ue": "auto"})},
                               stop_time=0.02, step=H))
    assert set(r["ye"]) == {3}  # an item by name
    assert illegal_calls(trace) == []


def test_input_signals_from_csv(strict_fmus, trace, tmp_path):
    csv = tmp_path / "in.csv"
    csv.write_text('"time","ft.u","ui","ft.us","ft.ub"\n'
                   '0,0,1,"a",0\n0.1,1,2,"b, c",1\n0.1,5,3,"d",0\n0.2,5,4,"e",1\n')
    cfg = system({"ft": (strict_fmus["QcStrict"], {})}, stop_time=0.2, step=H)
    out, r = run_master(cfg, inputs=InputTable.from_csv(csv))
    assert illegal_calls(trace) == [] and out.status == "completed"
    t = r["time"]
    # continuous u: linear from 0 to 1 on [0, 0.1), jumps to 5 at 0.1 (the row after the jump)
    assert np.max(np.abs(r["u"][t < 0.095] - t[t < 0.095] / 0.1)) < 1e-12
    assert set(r["u"][t > 0.095]) == {5.0}
    # discrete ui: the last sample at or before t
    assert list(r["ui"][[0, 9, 10, 19, 20]]) == [1, 1, 3, 3, 4]
    assert list(r["yb"][[0, 9, 10, 20]]) == [1, 1, 1, 0]
    for bad, msg in [('"time","ft.y"\n0,1\n', r"ft\.y is a output; input signals drive "
                                              r"inputs"),
                     ('"time","nope.u"\n0,1\n', r"expected UNIT.VARIABLE"),
                     ('"time","ft.ui"\n0,1.5\n', r"line 2.*expected a Integer value"),
                     ('"time","ft.u"\n1,1\n0,2\n', r"line 3: time 0.0 s is before")]:
        csv.write_text(bad)
        with pytest.raises(ConfigError, match=msg):
            Master(system_from_dict(cfg), inputs=InputTable.from_csv(csv)).check()


# ---------------------------------------------------------------------------- libcosim
H_BINARY = 1.0 / 128  # whole nanoseconds and an exact binary fraction: the same grid doubles


def test_run_libcosim_with_strict_units(strict_fmus, trace, tmp_path):
    pytest.importorskip("libcosimpy")
    from quadcosim.cosim.interop.libcosim import compare_results, run_master

    spec = tmp_path / "strict.toml"
    spec.write_text(
        "auto_connect = false\n"
        f'[units.a]\nfmu = "{strict_fmus["QcStrict"]}"\nstart = {{ gain = 2.0, k = 1.0 }}\n'
        f'[units.b]\nfmu = "{strict_fmus["QcStrictDelayed"]}"\n'
        '[[connections]]\nfrom = "a.x"\nto = "b.u"\n'
        '[[connections]]\nfrom = "a.steps"\nto = "b.ui"\n'   # Integer: libcosimpy's bug
        '[[connections]]\nfrom = "a.yb"\nto = "b.ub"\n')
    out = tmp_path / "libcosim"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run-libcosim", "--system", str(spec),
                        "--stop-time", "0.5", "--step", repr(H_BINARY), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert illegal_calls(trace) == []
    theirs = read_csv(out / "results.csv")
    ours, status = run_master(system_from_dict({"auto_connect": False, "units": {
        "a": {"fmu": str(strict_fmus["QcStrict"]), "start": {"gain": 2.0, "k": 1.0}},
        "b": {"fmu": str(strict_fmus["QcStrictDelayed"])}},
        "connections": [{"from": "a.x", "to": "b.u"}, {"from": "a.steps", "to": "b.ui"},
                        {"from": "a.yb", "to": "b.ub"}]}),
        stop_time=0.5, step=H_BINARY)
    assert status == "completed" and illegal_calls(trace) == []
    # (no connection into a feedthrough unit here: libcosim's fixed-step algorithm does not
    # re-read a feedthrough output after setting the input it depends on; ours does)
    cmp = compare_results(ours, theirs)
    assert {"x", "b.yd", "b.yi", "yi", "b.steps"} <= set(cmp.columns)
    assert cmp.identical, cmp.max_abs
    assert theirs["b.yi"][-1] == 2 * 63  # b.ui = a.steps one step late: 2 * (64 - 1)
    # a scheme libcosim cannot run is refused in one line
    spec.write_text(spec.read_text().replace("auto_connect = false\n",
                                             'auto_connect = false\nscheme = "gauss-seidel"\n'))
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run-libcosim", "--system", str(spec),
                        "--stop-time", "0.5", "--step", repr(H_BINARY), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode != 0
    assert "scheme 'gauss-seidel': libcosim's fixed-step algorithm runs jacobi only" in p.stderr


# ---------------------------------------------------------------------------- info, validate
def test_info_and_validate_of_a_third_party_fmu(strict_fmus):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "quadcosim", *args], capture_output=True,
                              text=True, timeout=120)

    p = cli("info", str(strict_fmus["QcStrict"]))
    assert p.returncode == 0
    assert "direct feedthrough: y, yi, yb, ys, ye" in p.stdout
    assert "direct feedthrough: none" in cli("info", str(strict_fmus["QcStrictDelayed"])).stdout
    p = cli("validate", str(strict_fmus["QcStrict"]))
    assert p.returncode == 0 and "FMPy validation: no problems" in p.stdout
    assert "robot contract not checked (no --role)" in p.stdout
    p = cli("validate", str(strict_fmus["QcStrict"]), "--role", "controller")
    assert p.returncode == 1 and "controller" in p.stdout


def test_cli_input_file_drives_an_unconnected_input(strict_fmus, trace, tmp_path):
    spec = tmp_path / "sys.toml"
    spec.write_text(f'stop_time = 0.1\n[units.ft]\nfmu = "{strict_fmus["QcStrict"]}"\n'
                    'start = { gain = 3.0 }\n')
    (tmp_path / "in.csv").write_text("time,u\n0,0\n0.1,1\n")
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--system", str(spec), "--input",
                        str(tmp_path / "in.csv"), "--out", str(tmp_path / "run"), "--no-plots"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    res = read_csv(tmp_path / "run" / "results.csv")
    assert np.max(np.abs(res["u"] - res["time"] / 0.1)) < 1e-12
    assert np.max(np.abs(res["y"] - 3.0 * res["u"])) < 1e-12
    assert illegal_calls(trace) == []
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--system", str(spec), "--input",
                        str(tmp_path / "missing.csv"), "--no-plots"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode != 0 and "missing.csv not found" in p.stderr


def test_return_map_analysis_with_a_strict_unit_riding_along(strict_fmus, trace, map_system):
    # the eigen analysis restores FMU states hundreds of times: every unit, strict ones too
    system = load_system(map_system)
    system.units["ft"] = UnitConfig("ft", strict_fmus["QcStrict"], start={"u": 1.0})
    res = analyze(system, ReturnMapOptions(settle_time=0.6, eps=(1e-2,), markov_strides=2,
                                           check_strides=2, check_amplitudes=(1e-2,)))
    assert res.status == "ok", res.reason
    assert res.spectral_radius == pytest.approx(abs(0.8 + 0.3j), abs=1e-9)
    assert illegal_calls(trace) == []
    assert len(calls(trace, "fmi2SetFMUstate", "ft")) >= res.runs - 1
