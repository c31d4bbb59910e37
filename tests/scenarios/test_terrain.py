"""Beyond the thesis's floor, through the FMUs: a 3 cm step, a 10 deg slope and mu = 0.3 at a
commanded 0.3 m/s for 20 s (params/scenarios/terrain-step, terrain-slope, low-friction).

The scenarios turn the controller's ``[terrain]`` switches on (params/raibert.toml); the same
runs without them and with the thesis's gain sets are compared in figures
(``build/test-artifacts/scenarios/<name>-terrain.png``, copied to ``docs/scenarios/`` with
``QUADCOSIM_DOCS_FIGURES=1``). The flat thesis scenarios must still meet their targets with the
switches on.
"""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.cosim.analysis.scenario_metrics import format_targets
from quadcosim.params.contract import contact_name
from scenario_runs import ARTIFACTS, comparison_figure, scenario_run

TERRAIN = ("terrain-step", "terrain-slope", "low-friction")
#: the targets every terrain scenario states (summary.json names)
TARGETS = ("never falls", "roll", "pitch", "vx tracking", "distance")
#: measured with the switches on (this machine; the runs are deterministic): stride-peak |pitch|
#: (rad) over the run; on the slope the body lies parallel to it (10 deg = 0.175 rad)
PITCH_PEAK = {"terrain-step": 0.089, "terrain-slope": 0.168, "low-friction": 0.041}
#: without the terrain switches (the thesis's flat floor in the controller): falls at (s)
FALLS_WITHOUT = {"terrain-step": 6.548, "terrain-slope": 5.431}
#: the thesis's gain sets with the switches on: fall time (s), None = meets every target
EMPIRICAL = {"terrain-step": None, "terrain-slope": 4.416, "low-friction": None}
OPTIMIZED = {"terrain-step": 3.063, "terrain-slope": 3.765, "low-friction": 3.065}


@pytest.mark.parametrize("name", TERRAIN)
def test_terrain_scenarios_meet_their_targets_with_the_terrain_switches(name):
    r = scenario_run(name)
    assert r.all_met, format_targets(r.summary["metrics"]["targets"])
    assert set(TARGETS) <= set(r.targets)
    assert r.targets["distance"]["value"] > 5.0  # m: 0.3 m/s for 18 s
    assert r.targets["vx tracking"]["value"] < 0.01  # m/s, stride means over the last 5 s
    assert r.targets["pitch"]["value"] == pytest.approx(PITCH_PEAK[name], abs=0.01)


def test_the_ground_in_the_runs_is_the_scenarios():
    step = scenario_run("terrain-step").cols
    x = np.asarray(step["p_foot[1]"])  # FL foot
    on_step = (x > 1.1) & (x < 2.4) & (np.asarray(step[contact_name(0)]) != 0)
    # the FL foot stands 3 cm up on the step (minus its sink into the ground, up to 6 mm)
    z = np.asarray(step["p_foot[3]"])[on_step]
    assert on_step.sum() > 500 and np.all((z > 0.023) & (z < 0.0301))
    slope, low = scenario_run("terrain-slope").cols, scenario_run("low-friction")
    last = np.asarray(slope["time"]) >= 15.0
    climbed = np.asarray(slope["q[3]"]) - np.tan(np.radians(10)) * np.asarray(slope["q[1]"])
    level = np.asarray(low.cols["q[3]"])[last]
    assert np.asarray(slope["q[3]"])[-1] > 0.9  # m climbed
    # the body trots as high above the slope as above level ground (m, last 5 s)
    assert climbed[last].mean() == pytest.approx(level.mean(), abs=0.02)
    assert any(low.cols[f"slipping[{i}]"].any() for i in range(1, 5))  # mu = 0.3 is felt
    slip = low.summary["metrics"]["basic"]["slip_distance"]
    assert 0.005 < min(slip) and max(slip) < 0.06  # m per foot over 20 s: touchdown slips


@pytest.mark.parametrize("name", [n if n == "terrain-step" else pytest.param(
    n, marks=pytest.mark.long) for n in TERRAIN])
def test_without_terrain_switches_and_with_the_thesis_gain_sets(name):
    runs = [scenario_run(name, v) for v in ("tuned", "no-terrain", "empirical", "optimized")]
    _, off, empirical, optimized = runs
    comparison_figure(runs, ["pitch", "z", "vx"], ARTIFACTS / f"{name}-terrain.png",
                      f"{name}: with and without the controller's terrain switches, and the "
                      "thesis's gain sets", commands={"vx": "vx_des"})
    if name in FALLS_WITHOUT:
        assert off.fell and off.fall_time == pytest.approx(FALLS_WITHOUT[name], abs=0.01)
    else:  # on level ground mu = 0.3 does not need them at 0.3 m/s
        assert off.all_met
    for run, falls in ((empirical, EMPIRICAL[name]), (optimized, OPTIMIZED[name])):
        if falls is None:
            assert run.all_met, format_targets(run.summary["metrics"]["targets"])
        else:
            assert run.fell and run.fall_time == pytest.approx(falls, abs=0.01)


@pytest.mark.parametrize("name", ["roll-0.1", "forward-0.2", *(pytest.param(
    n, marks=pytest.mark.long) for n in ("pitch-0.1", "vx-0.1", "vy-0.1"))])
def test_flat_thesis_scenarios_stay_within_their_targets_with_the_switches_on(name):
    on, off = scenario_run(name, "terrain"), scenario_run(name)
    assert on.all_met, format_targets(on.summary["metrics"]["targets"])
    for target, entry in off.targets.items():  # and within a stride of the thesis floor's
        if entry.get("unit") == "s" and entry["value"] is not None:
            assert on.targets[target]["value"] == pytest.approx(entry["value"], abs=0.65)
