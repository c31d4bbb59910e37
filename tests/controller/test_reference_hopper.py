"""The single laws of the recorded reference hopper (``reference/hopper/core.py``, the Python
twin of ``controller/c/hopper.c``; the C law meets it bit for bit, tests/controller/c/):
attitude eq. 3.3, the thrust, and the virtual model control against the work it does."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.controller.hopper.params import load_hopper
from quadcosim.params.contract_leg2d import HIP, KNEE, N_Q
from quadcosim.plant.leg2d.params import load_leg2d
from reference.hopper.core import Hopper, attitude_torque, thrust_force, vmc_torques

HOP = load_hopper()
Q0 = np.array(load_leg2d().initial.q)


def test_attitude_torque_is_eq_3_3_and_corrects_the_pitch():
    # eq. 3.3 with the desired pitch 0: tau_y = k (0 - pitch) - d dpitch, on the body
    assert attitude_torque(0.1, 0.5, 20.0, 2.0) == pytest.approx(-20.0 * 0.1 - 2.0 * 0.5)
    assert attitude_torque(-0.2, 0.0, 20.0, 2.0) > 0.0  # nose up (pitch < 0): push it down


def test_thrust_adds_the_missing_energy_over_the_stroke_bounded():
    assert thrust_force(3.0, 0.06, 200.0) == pytest.approx(50.0)
    assert thrust_force(-3.0, 0.06, 200.0) == pytest.approx(-50.0)  # braking a too-high hop
    assert thrust_force(30.0, 0.06, 200.0) == 200.0
    assert thrust_force(3.0, 0.0, 200.0) == 0.0  # no stroke, no thrust


def test_vmc_torques_do_the_work_of_the_leg_force_on_the_foot():
    """T = -J^T R^T F (3.7): over a small joint motion the torques do the work -F . dp_foot,
    the foot moving relative to the body and F the force the leg exerts on the body."""
    ctl = Hopper(HOP)
    q = Q0.copy()
    q[2] = 0.15  # a pitched body: the body-frame mapping matters
    force = (-40.0, 120.0)
    tau = vmc_torques(ctl.kinematics(q, np.zeros(N_Q)), *force)
    eps = 1e-6
    for j, idx in enumerate((HIP, KNEE)):
        feet = []
        for sign in (1.0, -1.0):  # central differences of the foot position
            qs = q.copy()
            qs[idx] += sign * eps
            feet.append(ctl.kinematics(qs, np.zeros(N_Q)).foot)
        dp = ((feet[0][0] - feet[1][0]) / (2 * eps), (feet[0][1] - feet[1][1]) / (2 * eps))
        assert tau[j] == pytest.approx(-(force[0] * dp[0] + force[1] * dp[1]), rel=1e-8)
