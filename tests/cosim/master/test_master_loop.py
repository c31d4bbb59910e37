"""The full loop: the plant FMU and a stand controller FMU through the master."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.run.runner import RunRequest, run
from quadcosim.params.contract import DQ_NAMES, Q_NAMES, T_NAMES

K = np.array([30.0, 60.0, 60.0] * 4)
D = np.array([1.0, 2.0, 2.0] * 4)
Q0 = np.array([0.0, -0.6, 1.2] * 4)


def stand_system(plant_fmu, controller_fmu, **start):
    return system_from_dict({"stop_time": 2.0, "step": 1e-3, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant"},
        "controller": {"fmu": str(controller_fmu), "role": "controller", "start": start}}})


@pytest.fixture(scope="module")
def stand_run(plant_fmu, test_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("stand")
    result = run(RunRequest(stand_system(plant_fmu, test_fmus["stand_pd"]), out_dir=out))
    return result, read_run(out)


def test_stands_on_its_weight(stand_run, robot_weight):
    result, data = stand_run
    r = data.results
    assert result.summary["status"] == "completed" and not result.summary["fell"]
    fz = sum(r[f"grf[{3 * k + 3}]"] for k in range(4))
    last = r["time"] >= 1.5
    assert np.mean(fz[last]) == pytest.approx(robot_weight, rel=0.01)
    assert np.all(np.abs(fz[last] - robot_weight) < 0.01 * robot_weight)
    z = r["q[3]"][last]
    assert 0.33 < z.mean() < 0.38 and np.ptp(z) < 2e-3  # steady body height (m)
    assert np.all(r[[f"contact[{k + 1}]" for k in range(4)]][last].tolist())
    mean_fz = result.summary["metrics"]["basic"]["mean_total_fz"]
    assert mean_fz == pytest.approx(robot_weight, rel=0.02)


def test_controller_acts_one_step_late(stand_run):
    """Jacobi: the torque recorded at t_{n+1} is the PD law of the state at t_n."""
    _, data = stand_run
    r = data.results
    q = np.column_stack([r[n] for n in Q_NAMES])[:, 6:]
    dq = np.column_stack([r[n] for n in DQ_NAMES])[:, 6:]
    t = np.column_stack([r[n] for n in T_NAMES])
    expected = K * (Q0 - q[:-1]) - D * dq[:-1]
    np.testing.assert_allclose(t[1:], expected, rtol=1e-9, atol=1e-9)
    assert np.all(t[0] == 0.0)  # the controller's initial output drives the first step
    assert not np.allclose(t[1:], K * (Q0 - q[1:]) - D * dq[1:], rtol=1e-6)


def test_run_folder_and_figures(stand_run):
    result, data = stand_run
    names = {p.name for p in data.path.iterdir()}
    assert {"results.csv", "summary.json", "system.toml", "height.png", "attitude.png",
            "velocity.png", "gait.png", "torques.png", "grf.png"} <= names
    assert all((data.path / f).stat().st_size > 10_000 for f in result.summary["figures"])
    assert result.summary["timing_us_per_step"]["plant.doStep"] > 0
    assert 1999 <= len(data.results) == result.summary["steps"] + 1


def test_fall_is_detected_and_stops_the_run(plant_fmu, test_fmus, tmp_path):
    limp = {f"K[{i + 1}]": 0.0 for i in range(12)} | {f"D[{i + 1}]": 0.0 for i in range(12)}
    cfg = stand_system(plant_fmu, test_fmus["stand_pd"], **limp)
    result = run(RunRequest(cfg, out_dir=tmp_path, plots=False))
    s = result.summary
    assert s["status"] == "stopped" and s["fell"] is True
    assert s["fall"]["kind"] == "fall" and "body height q[3]" in s["fall"]["message"]
    assert 0.05 < s["fall"]["time"] < 2.0 and s["end_time"] == pytest.approx(s["fall"]["time"])
    r = read_run(tmp_path).results
    assert r["q[3]"][-1] < 0.15 <= r["q[3]"][-2] and r["time"][-1] == pytest.approx(s["end_time"])
