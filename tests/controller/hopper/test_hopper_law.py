"""The hopper law (C, controller/c/hopper.c, through the binding) without FMI: parameters, foot
placement, phases and checks of its inputs. Its single laws (attitude, thrust, virtual model
control) are tested on the recorded reference, tests/controller/test_reference_hopper.py."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.controller.c.binding import Hopper
from quadcosim.controller.hopper.params import load_hopper
from quadcosim.params import ParameterError
from quadcosim.params.contract_leg2d import HIP, KNEE, N_Q, Z
from quadcosim.plant.leg2d.params import load_leg2d

from quadcosim import params

HOP = load_hopper()
LEG = load_leg2d()
Q0 = np.array(LEG.initial.q)
FLIGHT, COMPRESSION, THRUST = range(len(Hopper.PHASE_NAMES))


def test_robot_copy_agrees_with_the_plant_parameters():
    rb, leg = HOP.robot, LEG
    assert rb.body_mass == leg.body.mass
    for link in ("hip", "thigh", "shank"):
        for field in ("mass", "length", "com"):
            assert getattr(rb, f"{link}_{field}") == getattr(getattr(leg, link), field)
    assert rb.gravity == leg.environment.gravity
    assert rb.total_mass == pytest.approx(leg.total_mass)


def test_cross_checks_reject_inconsistent_files():
    with pytest.raises(ParameterError, match=r"swing\.torque_limit"):
        params.replace(HOP, {"swing.torque_limit": 100.0})
    with pytest.raises(ParameterError, match=r"swing\.clearance"):
        params.replace(HOP, {"swing.clearance": 0.5})
    with pytest.raises(ParameterError, match=r"hop\.apex_gain"):
        params.replace(HOP, {"hop.apex_gain": 1.5})


def test_flight_places_the_foot_by_eq_3_1_below_the_com():
    """The swing PD drives the foot towards x_f of eq. 3.1 (through IK) at the touchdown
    height below the CoM; at the target the PD torque is (almost) zero."""
    ctl = Hopper(HOP)
    q = Q0.copy()
    q[Z] = 0.6
    dq = np.zeros(N_Q)
    dq[0], dq[1] = 0.4, -0.5  # moving forward, falling: past the apex
    ctl.reset(0.0, q, dq)
    x_f = 0.5 * 0.4 * HOP.stance.t_initial + HOP.gains.k_foot * (0.4 - 0.3)  # eq. 3.1
    for _ in range(50):  # fixed-point: the CoM moves with the leg
        k = ctl.kinematics(q, dq)
        tau = ctl.step(0.0, q, dq, [False], (0.3, 0.45))
        foot_target = (k.com[0] + x_f, k.com[1] - HOP.placement.touchdown_height)
        q[HIP] += tau[0] / HOP.swing.kp[0]
        q[KNEE] += tau[1] / HOP.swing.kp[1]
    k = ctl.kinematics(q, dq)
    np.testing.assert_allclose(k.foot, foot_target, atol=1e-6)
    assert ctl.phase == FLIGHT


def test_input_checks():
    ctl = Hopper(HOP)
    with pytest.raises(RuntimeError, match="before reset"):
        ctl.step(0.0, Q0, np.zeros(N_Q), [True], (0.0, 0.45))
    ctl.reset(1.0, Q0, np.zeros(N_Q))
    with pytest.raises(RuntimeError, match="time must not decrease"):
        ctl.step(0.5, Q0, np.zeros(N_Q), [True], (0.0, 0.45))
    with pytest.raises(ValueError, match="q: expected 5 values"):
        ctl.step(1.0, np.zeros(18), np.zeros(N_Q), [True], (0.0, 0.45))
    with pytest.raises(ValueError, match="command: expected 2 values"):
        ctl.step(1.0, Q0, np.zeros(N_Q), [True], (0.0, 0.0, 0.0))


def test_phases_follow_touchdown_bottom_and_lift_off():
    """A scripted stance: contact starts compression, the CoM turning upwards starts the
    thrust (with a positive thrust when energy is missing), the leg back at |r0| lifts off."""
    ctl = Hopper(HOP)
    q = Q0.copy()
    ctl.reset(0.0, q, np.zeros(N_Q))
    t = HOP.guards.min_flight
    down = np.zeros(N_Q)
    down[1] = -0.5
    ctl.step(t, q, down, [True], (0.0, 0.45))
    assert ctl.phase == COMPRESSION
    q_low = q.copy()
    q_low[Z] -= 0.03
    q_low[KNEE] += 0.2
    q_low[HIP] -= 0.1
    up = np.zeros(N_Q)
    up[1] = 0.01
    ctl.step(t + 0.05, q_low, up, [True], (0.0, 0.45))
    assert ctl.phase == THRUST and ctl.thrust > 0.0
    ctl.step(t + 0.1, q, up, [True], (0.0, 0.45))  # the touchdown pose again: |r| = |r0|
    assert ctl.phase == FLIGHT and ctl.thrust == 0.0
    assert ctl.stance_time == pytest.approx(0.5 * HOP.stance.t_initial + 0.5 * 0.1)
