"""StandPD (C, controller/c/standpd.c, through the binding): the baseline controller holds the
nominal stand with joint PD."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.controller.c.binding import LawError, StandPD
from quadcosim.controller.params import load_standpd
from quadcosim.params.contract import N_JOINTS

from quadcosim import params

S = load_standpd()
Q0 = np.array([0.0, 0.0, 0.38, 0.0, 0.0, 0.0, *S.pose.joints])


def make() -> StandPD:
    c = StandPD(S)
    c.reset(0.0, Q0, np.zeros(18))
    return c


def test_zero_torque_at_the_pose():
    c = make()
    tau = c.step(0.0, Q0, np.zeros(18), [True] * 4, (0.3, 0.0, 1.0))
    np.testing.assert_array_equal(tau, np.zeros(N_JOINTS))


def test_joint_pd_by_hand_and_limit():
    c = make()
    q, dq = Q0.copy(), np.zeros(18)
    q[6 + 4] = -0.65  # FR HFE 0.05 rad behind the pose
    dq[6 + 5] = 1.5  # FR KFE flexing at 1.5 rad/s
    q[6 + 9] = 1.0  # RR HAA 1 rad off: saturates
    tau = c.step(0.001, q, dq, [False] * 4, (0.0, 0.0, 0.0))
    expected = np.zeros(N_JOINTS)
    expected[4] = 100.0 * 0.05  # kp (q_pose - q) = 5 N m
    expected[5] = -2.0 * 1.5  # -kd dq = -3 N m
    expected[9] = -S.gains.torque_limit
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_gains_come_from_the_file():
    s = params.replace(S, {"gains.kp": [10.0, 20.0, 30.0]})
    c = StandPD(s)
    c.reset(0.0, Q0, np.zeros(18))
    tau = c.step(0.0, Q0 - np.r_[np.zeros(6), np.full(12, 0.1)], np.zeros(18), [True] * 4,
                 (0.0, 0.0, 0.0))  # fmt: skip
    np.testing.assert_allclose(tau, np.tile([1.0, 2.0, 3.0], 4), atol=1e-12)


def test_misuse_is_reported():
    c = StandPD(S)
    with pytest.raises(LawError, match=r"step\(\) before reset\(\)"):
        c.step(0.0, Q0, np.zeros(18), [True] * 4, (0.0, 0.0, 0.0))
    c.reset(0.0, Q0, np.zeros(18))
    with pytest.raises(ValueError, match=r"dq: expected 18 values, got shape \(3,\)"):
        c.step(0.0, Q0, np.zeros(3), [True] * 4, (0.0, 0.0, 0.0))
