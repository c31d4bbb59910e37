"""Scenario metrics and scenario files on constructed signals (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadcosim.cosim.analysis.columns import contract_of
from quadcosim.cosim.analysis.scenario_metrics import (
    MIN_AIRBORNE,
    TARGETS,
    Strides,
    evaluate_targets,
    format_targets,
    recovery_time,
    signal,
    step_peak_heights,
    stride_values,
    touchdowns,
)
from quadcosim.cosim.config.scenario import RAMP_INTERVAL, SCENARIOS_DIR, load_scenario
from quadcosim.cosim.errors import ConfigError
from quadcosim.params import contract_leg2d
from quadcosim.params.contract import (
    BASE_DQ_NAMES,
    BASE_Q_NAMES,
    DQ_NAMES,
    F_EXT_NAMES,
    FL,
    FR,
    GRF_Z_NAMES,
    Q_NAMES,
    QUADRUPED,
    RR,
    YAW,
    Z,
    contact_name,
    dq_name,
    grf_name,
    q_name,
    torque_name,
    vector_span,
)
from quadcosim.params.contract_leg2d import LEG2D

H = 1e-3  # s, sample spacing of the constructed signals
#: the trot's scenario files (the folder also holds the hopper's)
TROT_SCENARIOS = ("trot-in-place", "roll-0.1", "pitch-0.1", "vx-0.1", "vy-0.1", "forward-0.2",
                  "forward-0.5", "forward-1.0", "yaw-hold", "yaw-turn", "push")
#: recorded columns by their signal name in the module docstring of scenario_metrics
Z_COL, ROLL_COL, YAW_COL = BASE_Q_NAMES["z"], BASE_Q_NAMES["roll"], BASE_Q_NAMES["yaw"]
X_COL, VX_COL = BASE_Q_NAMES["x"], BASE_DQ_NAMES["x"]


def gait(duration: float, period: float = 0.6, stance: float = 0.2) -> dict[str, np.ndarray]:
    """Columns of a fake trot: FL down for ``stance`` every ``period``, FR half a period later."""
    t = np.arange(0.0, duration + H / 2, H)
    phase = (t % period) / period
    cols = {"time": t, contact_name(FL): (phase < stance / period).astype(float),
            contact_name(FR): (((phase + 0.5) % 1.0) < stance / period).astype(float)}
    for name in Q_NAMES + DQ_NAMES:
        cols[name] = np.zeros_like(t)
    cols[Z_COL] = 0.38 + 0.02 * np.cos(2 * np.pi * 2 * t / period)
    for n in ("vx_des", "vy_des", "yaw_des", *F_EXT_NAMES):
        cols[n] = np.zeros_like(t)
    return cols


def test_contract_names_and_which_contract_columns_meet():
    assert (q_name(Z), dq_name(YAW), contact_name(RR)) == ("q[3]", "dq[6]", "contact[4]")
    assert (torque_name(RR, 2), grf_name(FL, 2), vector_span(Q_NAMES)) == (
        "T[12]", "grf[3]", "q[1..18]")
    assert GRF_Z_NAMES == ("grf[3]", "grf[6]", "grf[9]", "grf[12]")
    assert list(BASE_Q_NAMES.values()) == Q_NAMES[:6]
    assert contract_of(gait(0.1)) == QUADRUPED
    assert contract_of([*contract_leg2d.Q_NAMES, *contract_leg2d.CONTACT_NAMES]) == LEG2D
    assert contract_of(Q_NAMES[:6]) is None  # neither a whole quadruped q nor a 2D one
    assert contract_of(["time"]) is None


def test_step_peaks_lie_between_pair_touchdowns():
    cols = gait(3.0)
    t, peaks = step_peak_heights(cols)
    # touchdowns every 0.3 s from 0.3 s (FR) on; z peaks at each, so one peak per step
    np.testing.assert_allclose(t, 0.3 + 0.3 * np.arange(9), atol=1e-9)
    np.testing.assert_allclose(peaks, 0.40, atol=1e-9)


def test_touchdowns_skip_bounces_and_the_standing_start():
    t = np.arange(0.0, 1.0, H)
    c = np.zeros_like(t)
    c[:100] = 1  # standing start: not a touchdown
    c[300:310] = 1  # touchdown at 0.300 s ...
    c[312:400] = 1  # ... with a 2 ms bounce: still one touchdown
    c[430:500] = 1  # only 30 ms after lift-off: a bounce, not a touchdown
    c[600:700] = 1  # 100 ms off the ground: a touchdown
    assert MIN_AIRBORNE == 0.05
    np.testing.assert_allclose(touchdowns(t, c), [0.3, 0.6])


def test_stride_peak_and_mean():
    t = np.arange(0.0, 2.0, H)
    x = np.where(t < 1.0, -0.3, 0.1) + 0.0 * t
    st = Strides.from_touchdowns(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(stride_values(t, x, st, "peak"), [0.3, 0.1])
    np.testing.assert_allclose(stride_values(t, x, st, "mean"), [-0.3, 0.1])
    with pytest.raises(ValueError, match="expected 'peak' or 'mean'"):
        stride_values(t, x, st, "median")


def test_heading_frame_velocity():
    cols = {YAW_COL: np.array([0.0, math.pi / 2]), VX_COL: np.array([1.0, 1.0]),
            BASE_DQ_NAMES["y"]: np.array([0.0, 0.0])}
    np.testing.assert_allclose(signal(cols, "vx"), [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(signal(cols, "vy"), [0.0, -1.0], atol=1e-15)  # world +x = right
    with pytest.raises(ValueError, match="unknown signal 'speed'"):
        signal(cols, "speed")


def test_recovery_time_is_the_start_of_the_first_stride_that_stays_in_the_band():
    st = Strides.from_touchdowns(np.arange(0.0, 10.01, 0.5))
    values = np.full(len(st), 0.01)
    values[10:13] = [0.1, 0.05, 0.025]  # strides starting at 5.0, 5.5, 6.0
    values[15] = 0.025  # out again at 7.5 s: the band must hold to the end
    rec, level, worst = recovery_time(st, values, 5.2, tolerance=0.01)
    assert level == pytest.approx(0.01)
    assert worst == pytest.approx(0.09)
    assert rec == pytest.approx(8.0 - 5.2)
    values[-1] = 0.5
    assert recovery_time(st, values, 5.2, 0.01)[0] == math.inf  # still out at the end
    values[:] = 0.01
    assert recovery_time(st, values, 5.2, 0.01)[0] == 0.0  # never left the band


def test_targets_of_a_steady_fake_trot():
    cols = gait(10.0)
    cols[X_COL] = 0.004 * cols["time"]  # 4 cm in 10 s
    cols[ROLL_COL] = 0.02 * np.sin(2 * np.pi * cols["time"] / 0.6)
    opts = {"targets": [
        {"kind": "drift", "max": 0.05}, {"kind": "apex_band", "tolerance": 0.01},
        {"kind": "stride_peak", "signal": "roll", "max": 0.03},
        {"kind": "stride_peak", "signal": "pitch", "max": 0.03},
        {"kind": "heading_hold", "max_error_deg": 2.0}]}
    res = evaluate_targets(cols, opts)
    by_kind = {e["kind"]: e for e in res["targets"]}
    assert res["all_met"], format_targets(res)
    assert by_kind["no_fall"]["met"]
    assert by_kind["drift"]["value"] == pytest.approx(0.04, abs=1e-6)
    assert by_kind["apex_band"]["value"] == pytest.approx(0.0, abs=1e-5)  # sampled apexes
    assert [e["value"] for e in res["targets"] if e["kind"] == "stride_peak"] == pytest.approx(
        [0.02, 0.0], abs=1e-4)
    res = evaluate_targets(cols, opts, fell=True, fall_time=3.2)
    assert not res["all_met"] and "fell at 3.200 s" in format_targets(res)


def test_tracking_turn_and_push_targets():
    cols = gait(12.0)
    t = cols["time"]
    cols["vx_des"] = np.where(t >= 2.0, 0.2, 0.0)
    cols[VX_COL] = np.where(t >= 3.0, 0.205, 0.0)  # 5 mm/s above the command from 3 s on
    cols[F_EXT_NAMES[1]] = np.where((t >= 5.0 - 1e-9) & (t < 5.1 - 1e-9), 100.0, 0.0)
    opts = {"targets": [
        {"kind": "tracking", "signal": "vx", "command": "vx_des", "tolerance": 0.01,
         "windows": [[4.0]]},
        {"kind": "push", "min_impulse": 10.0}]}
    res = {e["kind"]: e for e in evaluate_targets(cols, opts)["targets"]}
    assert res["tracking"]["value"] == pytest.approx(0.005, abs=1e-9) and res["tracking"]["met"]
    assert res["tracking"]["strides"] == 13  # the strides wholly after 4 s
    assert res["push"]["value"] == pytest.approx(10.0, abs=1e-9) and res["push"]["met"]
    assert res["push"]["duration"] == pytest.approx(0.1, abs=1e-9)

    # the turn: heading error = yaw - yaw_des
    cols["yaw_des"] = np.where(t >= 5.0, math.radians(30.0), 0.0)
    cols[YAW_COL] = np.radians(np.clip((t - 5.0) * 20.0, 0.0, 33.0))  # 33 deg from 6.65 s
    cols[YAW_COL][t > 8.0] = math.radians(30.5)  # settles 0.5 deg above at 8 s
    opts = {"targets": [{"kind": "turn", "command_time": 5.0, "band_deg": 2.0,
                         "max_settle_time": 5.0, "max_overshoot_deg": 5.0}]}
    turn = evaluate_targets(cols, opts)["targets"][1]
    # 33 deg from 6.65 s to 8 s: out of the +-2 deg band until 8 s
    assert turn["value"] == pytest.approx(3.0, abs=2e-3) and turn["met"]
    assert turn["overshoot_deg"] == pytest.approx(3.0, abs=1e-6)


def test_a_run_that_fell_before_the_command_has_no_turn():
    opts = {"targets": [{"kind": "turn", "command_time": 5.0, "band_deg": 2.0,
                         "max_settle_time": 5.0, "max_overshoot_deg": 5.0}]}
    res = evaluate_targets(gait(3.6), opts, fell=True, fall_time=3.6)
    turn = res["targets"][1]
    assert turn["value"] is None and not turn["met"] and "error" not in turn
    assert "ended before the command" in format_targets(res)


def test_unknown_target_kind_and_missing_key_are_reported_not_raised():
    res = evaluate_targets(gait(3.0), {"targets": [{"kind": "teleport"},
                                                   {"kind": "drift", "name": "d"}]})
    assert not res["all_met"]
    assert "unknown target kind 'teleport'" in res["targets"][1]["error"]
    assert "missing key 'max'" in res["targets"][2]["error"]


@pytest.mark.parametrize("name", TROT_SCENARIOS)
def test_scenario_files_load_and_name_known_targets(name):
    sc = load_scenario(name)
    assert sc.system == "trot" and sc.step == 1e-3
    assert {"gait", "targets"} <= set(sc.metrics)
    kinds = [t["kind"] for t in sc.metric_options["targets"]]
    assert kinds and all(k in TARGETS for k in kinds)
    assert (SCENARIOS_DIR / f"{name}.toml").is_file()


def test_ramps_expand_to_events(tmp_path):
    sc = load_scenario("forward-0.5")
    ev = [e for e in sc.events if e.variable == "vx_des"]
    assert len(ev) == round(1.0 / RAMP_INTERVAL) + 1
    assert (ev[0].time, ev[0].value) == (2.0, 0.0)
    assert (ev[-1].time, ev[-1].value) == pytest.approx((3.0, 0.5))
    assert ev[50].value == pytest.approx(0.25)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[ramps]]\nstart = 3.0\nend = 2.0\nset = { "controller.vx_des" = [0, 1] }\n')
    with pytest.raises(ConfigError, match=r"ramps\[0\]: expected start < end"):
        load_scenario(str(bad))
    bad.write_text('[[ramps]]\nstart = 1.0\nend = 2.0\nset = { "controller.vx_des" = 1.0 }\n')
    with pytest.raises(ConfigError, match=r"expected \[from, to\]"):
        load_scenario(str(bad))
