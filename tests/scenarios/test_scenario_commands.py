"""Commanded motion through the FMUs: the thesis's forward trot (Fig. 4.8), faster trots beyond
it, and the 30 degree turn that the unfinished yaw control of the thesis could not do."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadcosim.cosim.analysis.scenario_metrics import format_targets
from scenario_runs import ARTIFACTS, comparison_figure, scenario_run

#: measured largest stride-mean speed errors (m/s) in the tracking windows, tuned gains
TRACKING = {"forward-0.2": 0.003, "forward-0.5": 0.001, "forward-1.0": 0.007}
TRACKING_TOL = 0.004  # m/s
#: the thesis's empirical gains on forward-0.2: the bias the thesis reports (m/s)
EMPIRICAL_FORWARD_ERROR = 0.076
TURN_SETTLE = 1.42  # s, 30 deg turn into the +-2 deg band
TURN = math.radians(30.0)


@pytest.mark.parametrize("name", sorted(TRACKING))
def test_forward_trot_tracks_the_command(name):
    r = scenario_run(name)
    e = r.targets["vx tracking"]
    assert not r.fell
    assert r.all_met, format_targets(r.summary["metrics"]["targets"])
    assert e["value"] == pytest.approx(TRACKING[name], abs=TRACKING_TOL)
    for w in e["windows"]:
        assert w["strides"] >= 5 and w["mean"] == pytest.approx(w["command"], abs=0.01)
    assert r.targets.get("sideways drift", {"met": True})["met"]


def test_forward_0_2_against_the_thesis_gains():
    """Thesis Fig. 4.8: with the empirical gains the trot runs with a bias; ours tracks."""
    tuned, emp = scenario_run("forward-0.2"), scenario_run("forward-0.2", "empirical")
    comparison_figure([tuned, emp], ["vx", "vy"], ARTIFACTS / "forward-0.2-gain-sets.png",
                      "forward-0.2: thesis Fig. 4.8 again (0 / 0.2 / 0 m/s)",
                      marks=[2.0, 12.0], commands={"vx": "vx_des"})
    e = emp.targets["vx tracking"]
    assert not emp.fell and not e["met"]
    assert e["value"] == pytest.approx(EMPIRICAL_FORWARD_ERROR, abs=0.01)
    # "the longer the quadruped trots forward, the higher the velocity": above the command at
    # 0.2 m/s, and still walking at 0.075 m/s when asked to stop
    fast, stop = e["windows"]
    assert fast["mean"] == pytest.approx(0.2145, abs=0.005)
    assert stop["mean"] == pytest.approx(EMPIRICAL_FORWARD_ERROR, abs=0.01)
    assert tuned.targets["vx tracking"]["value"] < e["value"] / 10


def test_faster_trots_figure_and_the_pitch_they_cost():
    runs = [scenario_run(n) for n in ("forward-0.2", "forward-0.5", "forward-1.0")]
    comparison_figure(runs, ["vx", "pitch"], ARTIFACTS / "forward-speeds.png",
                      "forward trots at 0.2, 0.5 and 1.0 m/s (tuned gains)",
                      commands={"vx": "vx_des"})
    peaks = [r.summary["metrics"]["gait"]["stride_peak_abs_pitch_max"] for r in runs]
    # the swinging legs pitch the body more the faster it goes (rad)
    assert peaks[0] < peaks[1] < peaks[2] < 0.12


def test_thirty_degree_turn():
    r = scenario_run("yaw-turn")
    e = r.targets["30 deg turn"]
    assert not r.fell and r.all_met
    assert e["value"] == pytest.approx(TURN_SETTLE, abs=0.1)
    assert e["overshoot_deg"] < 0.5
    yaw = r.cols["q[6]"]
    t = r.cols["time"]
    assert float(np.max(np.abs(yaw[t < 5.0]))) < math.radians(0.6)  # held before the command
    assert float(yaw[-1]) == pytest.approx(TURN, abs=math.radians(0.3))
    comparison_figure([r], ["yaw", "vx", "vy"], ARTIFACTS / "yaw-turn.png",
                      "yaw-turn: 30 deg heading step at 5 s (eq. 3.6 finished)", marks=[5.0],
                      commands={})
