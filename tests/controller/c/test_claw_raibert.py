"""The Raibert law in C beyond the recordings: its parameter checks, its states from outside, and
the Python core's public API (properties, reset in a phase) on the same inputs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from claw_cases import LAWS
from quadcosim.controller.c import binding
from quadcosim.controller.params import load_raibert
from quadcosim.params import ParameterError
from reference.raibert.core import RaibertController
from test_claw_params import _init_error
from test_claw_vectors import c_law_at_window_start, load

from quadcosim import params as _params

CASE = LAWS["raibert"]
P = load_raibert()


@pytest.mark.parametrize("name,value,expected", [
    ("control.sample_period", 0.0, "control.sample_period = 0.0: expected a finite number > 0"),
    ("control.sample_period", -1.0, "control.sample_period = -1.0: expected a finite number > 0"),
    ("control.gain_set", 3, "control.gain_set = 3: expected 0 (empirical), 1 (optimized) or "
     "2 (tuned)"),
    ("control.gain_set", -1, "control.gain_set = -1: expected 0 (empirical)"),
    ("energy.mode", 2, "energy.mode = 2: expected 0 (extension) or 1 (stance)"),
    ("gains.tuned.k_pitch", -1.0, "gains.tuned.k_pitch = -1.0: expected a finite number >= 0 "
     "(N/rad)"),
    ("gains.empirical.d_roll", math.nan, "gains.empirical.d_roll = nan: expected a finite "
     "number >= 0 (N s/rad)"),
    ("swing.kp[3]", -40.0, "swing.kp[3] = -40.0: expected a finite number >= 0 (N m/rad)"),
    ("swing.retract_foot[2]", math.inf, "swing.retract_foot[2] = inf: expected a finite number"),
    ("stance.filter", 1.5, "stance.filter = 1.5: expected a number in [0, 1] (-)"),
    ("stance.filter", 0.0, "stance.filter = 0.0: the stance time would never be measured"),
    ("yaw.enabled", 2, "yaw.enabled = 2: expected 0 (false) or 1 (true)"),
    ("robot.hip_com", 0.06, "robot.hip_com = 0.06: the CoG must lie on the link, expected <= "
     "robot.hip_length = 0.05 m"),
    ("stance.t_initial", 0.1, "stance.t_initial = 0.1 s: expected within [stance.t_min, "
     "stance.t_max] = [0.15, 0.5] s"),
    ("guards.knee_liftoff", 1.0, "guards.knee_liftoff = 1.0 rad: expected < "
     "guards.knee_touchdown = 1.0 rad"),
    ("swing.torque_limit", 61.0, "swing.torque_limit = 61.0 N m: expected <= limits.torque = "
     "60.0 N m"),
    ("energy.max_error", 12.0, "energy.c * energy.max_error = 12000.0 N/m: expected < "
     "virtual_leg.stiffness = 12000.0 N/m"),
    ("placement.touchdown_height", 0.45, "placement.touchdown_height = 0.45 m: expected < the "
     "leg's reach 0.45 m"),
    ("swing.retract_foot[3]", -0.5, "swing.retract_foot[1..3] = [0.0, 0.0, -0.5] m is outside "
     "the leg's workspace"),
    ("swing.retract_foot[1]", 0.4, "swing.retract_foot[1..3] = [0.4, 0.0, -0.3] m is "
     "outside the leg's workspace"),
])
def test_init_refuses_what_the_schema_and_the_core_refuse(name, value, expected):
    assert _init_error(CASE, {name: value}).startswith(expected)


@pytest.mark.parametrize("name,value", [
    ("stance.t_initial", 0.1), ("guards.knee_liftoff", 1.0), ("swing.torque_limit", 61.0),
    ("energy.max_error", 12.0), ("placement.touchdown_height", 0.45), ("robot.hip_com", 0.06),
    ("swing.retract_foot[3]", -0.5)])
def test_the_same_values_are_refused_by_the_python_schema_or_core(name, value):
    with pytest.raises(ParameterError, match=name.split("[")[0].replace(".", r"\.")):
        RaibertController(_params.replace(P, {name: value}))


def test_class_refuses_retract_foot_outside_the_workspace():
    bad = dataclasses.replace(P, swing=dataclasses.replace(P.swing, retract_foot=(0, 0, -0.5)))
    with pytest.raises(ParameterError, match=r"swing\.retract_foot\[1\.\.3\]"):
        binding.RaibertController(bad)


BAD_STATES = [({"phase": 99}, "phase = 99"), ({"phase": -1}, "phase = -1"),
              ({"r0": math.nan}, "r0"), ({"t_touchdown": math.inf}, "t_touchdown"),
              ({"touched[2]": 2}, "touched"), ({"ik_clamped[4]": -1}, "ik_clamped"),
              ({"stance_time": math.nan}, "stance_time"), ({"stance_time": 0.0}, "stance_time"),
              ({"contact_points[12]": math.nan}, "contact_points"),
              ({"plane[1]": math.inf}, "plane"), ({"ready": 7}, "ready"),
              ({"has_energy_ref": 1, "energy_ref": math.nan}, "energy_ref"),
              ({"derived.mass": 1.0}, "derived")]


@pytest.mark.parametrize("fields,word", BAD_STATES)
def test_check_state_refuses_crafted_states(fields, word):
    c = c_law_at_window_start(load("push"))
    before = c.get_state()
    with pytest.raises(ValueError, match=word):
        c.set_fields(fields)
    assert c.get_state() == before


def test_outputs_of_the_last_step_may_be_anything():
    """Only what a step reads is checked: the diagnostics' sources may hold NaN."""
    c = c_law_at_window_start(load("push"))
    c.set_fields({"virtual_force[1]": math.nan, "joint_targets[3]": math.nan})


def _compare(py: RaibertController, c: binding.RaibertController) -> None:
    assert c.phase == py.phase and c.phase_name == py.phase_name
    assert c.stance_time == py.stance_time and c.energy_error == py.energy_error
    for name in ("virtual_force", "leg_forces", "com", "com_velocity"):
        assert np.array_equal(getattr(c, name), getattr(py, name)), name
    assert np.array_equal(c.joint_targets, py.joint_targets, equal_nan=True)
    assert np.array_equal(c.ik_clamped, py.ik_clamped)
    assert c.yaw_correction == py.yaw_correction


@pytest.mark.parametrize("phase", [0, 1, 2, 3])
@pytest.mark.parametrize("name", ["yaw-turn", "terrain-step", "empirical"])
def test_public_api_matches_the_python_core_from_a_reset_in_any_phase(name, phase):
    rec = load(name)
    import json

    p = _params.replace(P, {str(k): json.loads(str(v)) for k, v in
                            zip(rec["param_names"], rec["param_values"], strict=True)})
    py, c = RaibertController(p), binding.RaibertController(p)
    t0 = float(rec["t"][0])
    py.reset(t0, rec["q"][0], rec["dq"][0], phase=phase)
    c.reset(t0, rec["q"][0], rec["dq"][0], phase=phase)
    _compare(py, c)
    for k in range(len(rec["t"])):
        args = (float(rec["t"][k]), rec["q"][k], rec["dq"][k], rec["contact"][k],
                rec["command"][k])
        assert np.array_equal(c.step(*args), py.step(*args))
        _compare(py, c)


def test_errors_like_the_python_core():
    c = binding.RaibertController(P)
    q = np.zeros(18)
    with pytest.raises(binding.LawError, match=r"step\(\) before reset\(\)"):
        c.step(0.0, q, q, [0] * 4, [0.0] * 3)
    with pytest.raises(ValueError, match="phase = 4"):
        c.reset(0.0, q, q, phase=4)
    c.reset(1.0, q, q)
    with pytest.raises(binding.LawError, match=r"step\(t=0\.5\) after t=1\.0"):
        c.step(0.5, q, q, [0] * 4, [0.0] * 3)
    with pytest.raises(ValueError, match=r"q: expected 18 values"):
        c.step(1.0, q[:17], q, [0] * 4, [0.0] * 3)
    with pytest.raises(ValueError, match=r"contact: expected 4 flags"):
        c.step(1.0, q, q, [0] * 3, [0.0] * 3)


def test_buffers_of_other_dtypes_and_strides_are_copied():
    rec = load("push")
    a, b = c_law_at_window_start(rec), c_law_at_window_start(rec)
    q = np.asfortranarray(np.stack([rec["q"][0], rec["q"][0]], axis=1))[:, 0]  # strided
    ta = a.step(5.0, q, list(rec["dq"][0]), rec["contact"][0].astype(bool),
                tuple(rec["command"][0]))
    tb = b.step(5.0, rec["q"][0], rec["dq"][0], rec["contact"][0], rec["command"][0])
    assert np.array_equal(ta, tb)
