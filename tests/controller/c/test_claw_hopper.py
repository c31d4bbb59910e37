"""The hopper law in C beyond the recording: its parameter checks and the Python core's public
API (properties, kinematics) on the same inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from claw_cases import LAWS
from quadcosim.controller.c import binding
from quadcosim.controller.hopper.params import load_hopper
from quadcosim.params import ParameterError
from reference.hopper.core import Hopper, vmc_torques
from test_claw_params import _init_error
from test_claw_vectors import load

from quadcosim import params as _params

CASE = LAWS["hopper"]
P = load_hopper()


@pytest.mark.parametrize("name,value,expected", [
    ("control.sample_period", 0.0, "control.sample_period = 0.0: expected a finite number > 0"),
    ("hop.apex_gain", 1.5, "hop.apex_gain = 1.5: expected a number in [0, 1] (-)"),
    ("gains.k_pitch", -20.0, "gains.k_pitch = -20.0: expected a finite number >= 0 (N m/rad)"),
    ("swing.kd[2]", math.nan, "swing.kd[2] = nan: expected a finite number >= 0"),
    ("robot.shank_com", 0.3, "robot.shank_com = 0.3: the CoG must lie on the link"),
    ("stance.t_initial", 0.5, "stance.t_initial = 0.5 s: expected within [stance.t_min, "
     "stance.t_max] = [0.05, 0.4] s"),
    ("swing.torque_limit", 100.0, "swing.torque_limit = 100.0 N m: expected <= limits.torque"),
    ("placement.touchdown_height", 0.4, "placement.touchdown_height = 0.4 m: expected < the "
     "leg's reach 0.4 m"),
    ("swing.clearance", 0.5, "swing.clearance = 0.5 m: expected < placement.touchdown_height"),
])
def test_init_refuses_what_the_schema_refuses(name, value, expected):
    assert _init_error(CASE, {name: value}).startswith(expected)


@pytest.mark.parametrize("name,value", [("swing.torque_limit", 100.0), ("swing.clearance", 0.5),
                                        ("placement.touchdown_height", 0.4),
                                        ("stance.t_initial", 0.5), ("hop.apex_gain", 1.5)])
def test_the_same_values_are_refused_by_the_python_schema(name, value):
    with pytest.raises(ParameterError, match=name.replace(".", r"\.")):
        _params.replace(P, {name: value})


def test_public_api_matches_the_python_core():
    rec = load("hop")
    py, c = Hopper(P), binding.Hopper(P)
    t0 = float(rec["t"][0])
    py.reset(t0, rec["q"][0], rec["dq"][0])
    c.reset(t0, rec["q"][0], rec["dq"][0])
    for k in range(len(rec["t"])):
        args = (float(rec["t"][k]), rec["q"][k], rec["dq"][k], rec["contact"][k],
                rec["command"][k])
        assert np.array_equal(c.step(*args), py.step(*args))
        assert (c.phase, c.phase_name, c.stance_time, c.apex, c.thrust, c.apex_bias) == (
            py.phase, py.phase_name, py.stance_time, py.apex, py.thrust, py.apex_bias)
        kp, kc = py.kinematics(rec["q"][k], rec["dq"][k]), c.kinematics(rec["q"][k], rec["dq"][k])
        for name in ("com", "v_com", "foot", "jac", "cos_p", "sin_p"):
            assert tuple(np.ravel(getattr(kc, name))) == tuple(np.ravel(getattr(kp, name)))
        assert vmc_torques(kc, 10.0, 50.0) == vmc_torques(kp, 10.0, 50.0)


def test_errors_like_the_python_core():
    c = binding.Hopper(P)
    q = np.zeros(5)
    with pytest.raises(binding.LawError, match=r"step\(\) before reset\(\)"):
        c.step(0.0, q, q, [0], [0.0, 0.45])
    c.reset(1.0, q, q)
    with pytest.raises(binding.LawError, match=r"time must not decrease"):
        c.step(0.5, q, q, [0], [0.0, 0.45])
    with pytest.raises(ValueError, match=r"command: expected 2 values"):
        c.step(1.0, q, q, [0], [0.0, 0.45, 1.0])
