"""The master against a unit with a known discrete solution: grid, closed form, results files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import InputEvent
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.run.runner import RunRequest, run


def linear_system(fmu: Path, **top) -> dict:
    return {"units": {"lin": {"fmu": str(fmu), "start": {"a": 0.9, "b": 0.5, "x0": 1.0,
                                                          "u": 2.0}}}, **top}


def closed_form(n: np.ndarray, a=0.9, b=0.5, x0=1.0, u=2.0) -> np.ndarray:
    return a**n * x0 + b * u * (1 - a**n) / (1 - a)


def test_closed_form_on_exact_grid(test_fmus, tmp_path):
    t0, h = 0.3, 0.1
    cfg = system_from_dict(linear_system(test_fmus["linear"], start_time=t0, stop_time=t0 + 5.0,
                                         step=h))
    result = run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    r = read_csv(tmp_path / "results.csv")
    n = np.arange(51)
    assert result.summary["status"] == "completed"
    assert result.summary["steps"] == 50
    # the time column is t0 + n h computed from n (not accumulated), written exactly
    assert np.array_equal(r["time"], t0 + n * h)
    assert r["time"][-1] == t0 + 50 * h
    assert not np.array_equal(np.cumsum(np.r_[t0, np.full(50, h)]), r["time"])  # accumulating
    # ... and the FMU was driven on that grid: do_step(t_n, h) with t_n + h == t_{n+1}
    assert np.allclose(r["t_seen"][1:], r["time"][1:], rtol=1e-12, atol=0)
    assert np.array_equal(r["steps"], n)
    np.testing.assert_allclose(r["y"], closed_form(n), rtol=1e-11)
    assert r["y"][-1] == pytest.approx(10.0 - 9.0 * 0.9**50, rel=1e-11)


def test_results_files(test_fmus, tmp_path):
    cfg = system_from_dict(linear_system(test_fmus["linear"], stop_time=1.0, step=0.01))
    result = run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    r = read_csv(tmp_path / "results.csv")
    assert r.dtype.names == ("time", "y", "t_seen", "steps", "u")
    assert len(r) == 101 and r["u"][0] == 2.0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stop_time"] == 1.0 and summary["step"] == 0.01
    assert summary["end_time"] == pytest.approx(1.0, abs=1e-15)
    assert summary["real_time_factor"] > 1.0
    assert summary["fell"] is False and summary["metrics"] == {"basic": {}}
    cost = summary["timing_us_per_step"]
    assert {"lin.doStep", "lin.get", "lin.set", "record", "master", "total"} <= set(cost)
    assert 0 < cost["lin.doStep"] < cost["total"]
    # the resolved system reads back to the same run
    again = load_system(tmp_path / "system.toml")
    assert again.units["lin"].start == {"a": 0.9, "b": 0.5, "x0": 1.0, "u": 2.0}
    assert (again.step, again.stop_time) == (0.01, 1.0)
    assert result.run_dir == tmp_path


def test_deterministic(test_fmus, tmp_path):
    texts = []
    for k in range(2):
        cfg = system_from_dict(linear_system(test_fmus["linear"], stop_time=0.5, step=0.01))
        run(RunRequest(cfg, out_dir=tmp_path / str(k), plots=False))
        texts.append((tmp_path / str(k) / "results.csv").read_text())
    assert texts[0] == texts[1] and texts[0].count("\n") == 52


def test_events_change_inputs_on_the_grid(test_fmus):
    cfg = system_from_dict(linear_system(test_fmus["linear"], stop_time=1.0, step=0.1))
    # 0.45 s is between grid points: applied at 0.5 s, the first point >= 0.45 s
    with Master(cfg, events=[InputEvent(0.45, "lin", "u", 0.0)]) as m:
        m.initialize()
        ys = {}
        while m.n < m.n_steps:
            m.step()
            ys[m.n] = m.out_ports["lin"]["Real"].values[0]
    y5 = closed_form(5)
    assert ys[5] == pytest.approx(y5, rel=1e-12)  # step 4->5 still with u = 2
    assert ys[10] == pytest.approx(0.9**5 * y5, rel=1e-12)  # then u = 0: y decays


def test_stop_time_off_grid_takes_one_shorter_last_step(test_fmus):
    # as FMPy does for an FMU with canHandleVariableCommunicationStepSize (pythonfmu's are)
    cfg = system_from_dict(linear_system(test_fmus["linear"], stop_time=0.55, step=0.1))
    with Master(cfg) as m:
        m.initialize()
        assert (m.n_full, m.n_steps) == (5, 6) and m.last_h == pytest.approx(0.05, rel=1e-12)
        out = m.run()
    assert out.status == "completed" and out.steps == 6
    assert out.end_time == 0.55


def test_stepping_a_finished_or_unready_master_raises(test_fmus):
    cfg = system_from_dict(linear_system(test_fmus["linear"], stop_time=0.2, step=0.1))
    with Master(cfg) as m:
        with pytest.raises(CosimError, match="call initialize"):
            m.step()
        m.initialize()
        assert m.run().status == "completed"
        with pytest.raises(CosimError, match="ended"):
            m.step()
    assert m.units["lin"].state == "freed"


@pytest.mark.parametrize(("start", "match"), [
    ({"y": 1.0}, r"unit 'lin': start value y cannot be set \(causality output"),
    ({"a": "fast"}, r"unit 'lin': start value \(from .*\[units.lin\] start\) a = 'fast': "
                    r"expected a number \(Real\)"),
    ({"x_0": 1.0}, r"unit 'lin'.*has no variable 'x_0'; did you mean x0\?"),
])
def test_bad_start_values_are_rejected(test_fmus, start, match):
    cfg = system_from_dict({"units": {"lin": {"fmu": str(test_fmus["linear"]), "start": start}}})
    with Master(cfg) as m, pytest.raises(ConfigError, match=match):
        m.check()


def test_bad_system_files_name_file_and_key(tmp_path, test_fmus):
    p = tmp_path / "s.toml"
    p.write_text(f'stepsize = 0.1\n[units.lin]\nfmu = "{test_fmus["linear"]}"\n')
    with pytest.raises(ConfigError, match=r"s\.toml: unknown key\(s\) stepsize"):
        load_system(p)
    p.write_text('[units.lin]\nfmu = "Nowhere.fmu"\n')
    with pytest.raises(ConfigError, match=r"unit 'lin': FMU file .*Nowhere\.fmu not found"):
        Master(load_system(p))
    with pytest.raises(ConfigError, match="no such file, and no system of that name"):
        load_system("no-such-system")


def test_scenario_file_sets_start_values_events_and_experiment(test_fmus, tmp_path, capsys):
    from quadcosim.cosim.cli.main import main

    system = tmp_path / "lin.toml"
    system.write_text(f'[units.lin]\nfmu = "{test_fmus["linear"]}"\n')
    scenario = tmp_path / "decay.toml"
    scenario.write_text(
        'description = "u = 2 until 0.5 s, then 0"\nsystem = "lin.toml"\nstop_time = 1.0\n'
        'step = 0.1\nmetrics = ["basic", "nonsense"]\n[set]\n"lin.x0" = 3.0\n'
        '[[events]]\ntime = 0.5\nset = { "lin.u" = 0.0 }\n')
    out = tmp_path / "run"
    assert main(["run", "--scenario", str(scenario), "--system", str(system), "--out", str(out),
                 "--no-plots", "--progress", "never"]) == 0
    assert f"results: {out}" in capsys.readouterr().out
    r = read_csv(out / "results.csv")
    y5 = closed_form(5, x0=3.0)
    assert r["y"][5] == pytest.approx(y5, rel=1e-11)
    assert r["y"][10] == pytest.approx(0.9**5 * y5, rel=1e-11)
    np.testing.assert_array_equal(r["u"], [2.0] * 5 + [0.0] * 6)  # recorded from t = 0.5 s
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "decay" and s["stop_time"] == 1.0 and s["step"] == 0.1
    assert "unknown metric 'nonsense'" in s["metrics"]["nonsense"]["error"]
