"""A minute of trotting in place through the FMUs (thesis §4.1: "stable for an arbitrary long
time"), and the heading held over it (yaw control, eq. 3.6 finished).

These are the suite's two longest runs (60 simulated seconds each, about 10 s of wall time on
a quiet machine), so they run with ``QUADCOSIM_LONG_TESTS=1`` (CI sets it); the default suite's
stand-in is the same check over the first 15 s.
"""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.cosim.analysis.scenario_metrics import format_targets
from scenario_runs import ARTIFACTS, TROT_STRIDE_PERIOD, comparison_figure, scenario_run

#: measured with the tuned gains (regression values; the targets are in the scenario files)
DRIFT = 0.044  # m, largest distance from the start over 60 s (target < 0.10 m)
STRIDE_PEAK_ROLL = 0.0038  # rad (target < 0.03 rad)
STRIDE_PEAK_PITCH = 0.0044  # rad (target < 0.03 rad)
HEADING_ERROR_DEG = 0.52  # deg over 60 s (target <= 2 deg)


@pytest.mark.long
def test_trot_in_place_for_a_minute():
    r = scenario_run("trot-in-place")
    t = r.targets
    assert not r.fell
    assert r.all_met, format_targets(r.summary["metrics"]["targets"])
    assert t["horizontal drift over 60 s"]["value"] == pytest.approx(DRIFT, abs=0.01)
    assert t["apex heights after 2 s"]["value"] < 0.002  # m, 5x inside the +-0.01 m target
    assert t["steady stride-peak |roll|"]["value"] == pytest.approx(STRIDE_PEAK_ROLL, abs=0.001)
    assert t["steady stride-peak |pitch|"]["value"] == pytest.approx(STRIDE_PEAK_PITCH,
                                                                     abs=0.001)
    gait = r.summary["metrics"]["gait"]
    assert gait["stride_period_median"] == pytest.approx(TROT_STRIDE_PERIOD, abs=0.005)
    assert gait["strides"] >= 95  # 60 s / 0.624 s
    # no slow drift: after the first 10 s the CoG stays within 1 cm of where it was (2.7 mm)
    late = r.cols["time"] >= 10.0
    x, y = r.cols["q[1]"][late], r.cols["q[2]"][late]
    assert float(np.max(np.hypot(x - x[0], y - y[0]))) < 0.01
    comparison_figure([r], ["z", "roll", "pitch", "vx"], ARTIFACTS / "trot-in-place.png",
                      "trot in place, 60 s (thesis §4.1)")


@pytest.mark.long
def test_heading_held_for_a_minute():
    r = scenario_run("yaw-hold")
    err = r.targets["heading error over 60 s"]
    assert not r.fell and r.all_met
    assert err["value"] == pytest.approx(HEADING_ERROR_DEG, abs=0.1)
    # the largest error is the standing start; after 2 s it stays within a tenth of a degree
    yaw = np.degrees(np.abs(r.cols["q[6]"][r.cols["time"] > 2.0]))
    assert float(yaw.max()) < 0.1


# ------------------------------------------------------------ the default suite's stand-in
#: simulated seconds of the stand-in runs (the scenarios' own 60 s with QUADCOSIM_LONG_TESTS=1)
SHORT_STOP = 15.0


def _short(name: str):
    """Scenario ``name`` through the master, stopped at :data:`SHORT_STOP`."""
    import copy

    from quadcosim.cosim.config.load import load_system
    from quadcosim.cosim.config.scenario import load_scenario
    from quadcosim.cosim.results.reading import read_run
    from quadcosim.cosim.run.runner import RunRequest, run
    from scenario_runs import ensure_fmus

    ensure_fmus()
    sc = copy.deepcopy(load_scenario(name))
    sc.stop_time = SHORT_STOP
    res = run(RunRequest(system=load_system(sc.system), scenario=sc,
                         out_dir=ARTIFACTS / f"{name}-short", plots=False))
    return res.summary, read_run(res.run_dir)


def test_first_quarter_minute_of_trotting_in_place_and_holding_the_heading():
    """The two checks above over the first 15 s: targets met, the stride, level and heading."""
    summary, data = _short("trot-in-place")
    assert not summary["fell"]
    targets = {t["name"]: t for t in summary["metrics"]["targets"]["targets"]}
    assert summary["metrics"]["targets"]["all_met"], targets
    assert targets["horizontal drift over 60 s"]["value"] < DRIFT + 0.01  # m, drift so far
    assert targets["steady stride-peak |roll|"]["value"] == pytest.approx(STRIDE_PEAK_ROLL,
                                                                         abs=0.001)
    gait = summary["metrics"]["gait"]
    assert gait["stride_period_median"] == pytest.approx(TROT_STRIDE_PERIOD, abs=0.005)
    assert gait["strides"] >= 22  # 15 s / 0.626 s, less the standing start
    summary, data = _short("yaw-hold")
    assert not summary["fell"] and summary["metrics"]["targets"]["all_met"]
    cols = data.results
    yaw = np.degrees(np.abs(cols["q[6]"][cols["time"] > 2.0]))
    assert float(yaw.max()) < 0.1  # deg after the standing start, as over the minute
