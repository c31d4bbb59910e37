"""The thesis's disturbances (Figs. 4.1-4.4) through the FMUs: our targets, the thesis's gain sets
and the StandPD baseline on the same kick, with thesis-style comparison figures.

Each scenario kicks the plant state at t = 5 s (``kick_q``/``kick_dq``); the runs are
shared with the other scenario tests (:func:`scenario_runs.scenario_run`). Figures go to
``build/test-artifacts/scenarios/``.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from quadcosim.cosim.analysis.scenario_metrics import format_targets
from quadcosim.cosim.export.builder import ROOT
from scenario_runs import ARTIFACTS, comparison_figure, overlay_standard_figures, scenario_run

DISTURBANCE_TIME = 5.0  # s, as in the scenario files
#: scenario -> (its recovery target's name, the signal the thesis plotted, thesis figure)
DISTURBANCES: dict[str, tuple[str, str, str]] = {
    "roll-0.1": ("roll recovery", "roll", "4.1"),
    "pitch-0.1": ("pitch recovery", "pitch", "4.2"),
    "vx-0.1": ("vx recovery", "vx", "4.3"),
    "vy-0.1": ("vy recovery", "vy", "4.4"),
}
#: measured recovery times (s) of the tuned gains; a change beyond RECOVERY_TOL is a regression
TUNED_RECOVERY: dict[str, float] = {"roll-0.1": 1.144, "pitch-0.1": 1.139, "vx-0.1": 0.511,
                                    "vy-0.1": 0.504}
#: recovery times are starts of strides (0.62 s apart): allow a few samples of jitter
RECOVERY_TOL = 0.05
#: the kicks really disturb: the first stride after them leaves the band by at least this much
#: (rad for roll/pitch, m/s for vx/vy); the velocity kicks land mid-stride and are half braked
#: by the stance they hit, so their stride mean moves less
MIN_DEVIATION: dict[str, float] = {"roll-0.1": 0.08, "pitch-0.1": 0.08, "vx-0.1": 0.02,
                                   "vy-0.1": 0.04}

#: the thesis's empirical set (table 4.1) with our controller core: (met, recovery (s)). It
#: "meets" pitch-0.1 at once only because its own pitch oscillation (stride peaks 0.052 rad) is
#: as large as what the kick leaves: the band is around the level before the kick.
EMPIRICAL: dict[str, tuple[bool, float]] = {
    "roll-0.1": (False, 4.26), "pitch-0.1": (True, 0.0), "vx-0.1": (True, 0.56),
    "vy-0.1": (False, 2.45)}
#: the eigenvalue-optimized set (table 4.2) does not trot in place: it falls at this time (s),
#: before any disturbance (the thesis: "the angles still tend to oscillate heavily")
OPTIMIZED_FALL = 3.023


@pytest.mark.parametrize("name", DISTURBANCES)
def test_tuned_gains_recover_within_the_target(name):
    r = scenario_run(name)
    target, _, _ = DISTURBANCES[name]
    rec = r.targets[target]
    assert not r.fell
    assert r.all_met, format_targets(r.summary["metrics"]["targets"])
    assert rec["value"] == pytest.approx(TUNED_RECOVERY[name], abs=RECOVERY_TOL)
    assert rec["worst_deviation"] > MIN_DEVIATION[name]  # the kick was a real disturbance
    # the run was kicked once, at the disturbance time
    kicks = r.cols["kick_count"]
    assert kicks[r.cols["time"] < DISTURBANCE_TIME].max() == 0 and kicks[-1] == 1


@pytest.mark.parametrize("name", [n if n == "pitch-0.1" else pytest.param(n, marks=pytest.mark.long)
                                  for n in DISTURBANCES])
def test_thesis_gain_sets_and_standpd_against_the_tuned_set(name):
    """pitch-0.1 in the default suite, the other three kicks with QUADCOSIM_LONG_TESTS=1."""
    target, sig, fig = DISTURBANCES[name]
    runs = [scenario_run(name, v) for v in ("tuned", "empirical", "optimized", "standpd")]
    tuned, empirical, optimized, standpd = runs
    comparison_figure(runs, [sig, "z"], ARTIFACTS / f"{name}-gain-sets.png",
                      f"{name}: thesis Fig. {fig} again, tuned against the thesis's gain sets "
                      "and StandPD", marks=[DISTURBANCE_TIME])
    overlay_standard_figures([tuned, empirical], f"compare-{name}-tuned-empirical")
    met, rec = EMPIRICAL[name]
    e = empirical.targets[target]
    assert not empirical.fell and e["met"] is met
    assert e["value"] == pytest.approx(rec, abs=RECOVERY_TOL)
    # the thesis set trots less steadily: its level before the kick is farther from zero
    assert abs(e["level"]) > abs(tuned.targets[target]["level"])
    assert optimized.fell and optimized.fall_time == pytest.approx(OPTIMIZED_FALL, abs=0.01)
    assert optimized.fall_time < DISTURBANCE_TIME
    # StandPD stands through the kick (four feet down), but has no gait and no target met
    assert not standpd.fell and standpd.summary["metrics"]["gait"]["strides"] == 0


@pytest.mark.parametrize("name", ["roll-0.1", "pitch-0.1"])
def test_standpd_keeps_a_tilt_after_the_kick_that_the_trot_removes(name):
    """The kicked stand re-anchors its feet tilted; the trot returns to its level."""
    import numpy as np

    _, sig, _ = DISTURBANCES[name]
    idx = {"roll": "q[4]", "pitch": "q[5]"}[sig]
    stand, trot = scenario_run(name, "standpd"), scenario_run(name)
    late = stand.cols["time"] > 9.0
    stand_tilt = abs(float(np.mean(stand.cols[idx][late])))
    trot_tilt = abs(float(np.mean(trot.cols[idx][trot.cols["time"] > 9.0])))
    assert stand_tilt > 0.003  # rad: the stand does not come back level (0.004-0.009 rad)
    assert trot_tilt < 0.001  # rad: the trot does (its mean over the last second)


def test_cli_prints_the_targets_table(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", "--scenario", "vx-0.1",
                        "--no-plots", "--progress", "never", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert "scenario vx-0.1: targets" in lines
    row = next(line for line in lines if line.startswith("vx recovery"))
    assert row.split()[-1] == "yes" and f"{TUNED_RECOVERY['vx-0.1']:.2f} s" in row
    assert lines[-2] == "all targets met: yes"
    summary = json.loads((out / "summary.json").read_text())
    t = summary["metrics"]["targets"]
    assert t["all_met"] and [e["kind"] for e in t["targets"]] == ["no_fall", "recovery"]
