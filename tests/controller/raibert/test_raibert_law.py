"""The Raibert law (C, controller/c/raibert.c, through the binding) with constructed inputs:
state machine, stance time, forces, targets. Expected values by hand, with the recorded
reference's kinematics (tests/controller/reference/kinematics.py) where a foot or CoM is
needed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from quadcosim.controller.c.binding import LawError, RaibertController
from quadcosim.controller.params import load_raibert
from quadcosim.params.contract import LEG_SIGNS, N_JOINTS, N_LEGS, joint_index
from reference.kinematics import body_to_world, chain_fk, chain_fk_jacobian, rotation_matrix

from quadcosim import params

P = load_raibert()
R = P.robot
NOMINAL_Z = 0.05 + 0.4 * math.cos(0.6)
Q0 = np.array([0.0, 0.0, NOMINAL_Z, 0.0, 0.0, 0.0] + [0.0, -0.6, 1.2] * N_LEGS)
DQ0 = np.zeros(18)
ALL = [True] * N_LEGS
NONE = [False] * N_LEGS
STILL = (0.0, 0.0, 0.0)
FL, FR, RL, RR = range(N_LEGS)
#: the phases (Fig. 3.7) and the pair in stance in each stance phase
STANCE_FLRR, FLIGHT_FLRR, STANCE_FRRL, FLIGHT_FRRL = range(4)
PAIRS = ((FL, RR), (FR, RL))
LATE = 0.05  # s, after the stance dwell guards.min_stance = 0.04 s


def knee(leg: int) -> int:
    return joint_index(leg, 2)


def with_joints(q: np.ndarray, leg: int, joints) -> np.ndarray:
    q = q.copy()
    q[joint_index(leg, 0):joint_index(leg, 0) + 3] = joints
    return q


def controller(phase: int = STANCE_FLRR, q: np.ndarray = Q0, dq: np.ndarray = DQ0,
               p=P) -> RaibertController:  # fmt: skip
    c = RaibertController(p)
    c.reset(0.0, q, dq, phase=phase)
    return c


def com_by_links(q: np.ndarray) -> np.ndarray:
    """Whole-robot CoM summed link by link, independently of Robot.com_chain."""
    rot = rotation_matrix(q[3:6])
    total = R.body_mass * q[:3]
    for i, hip in enumerate(R.hip_offsets):
        a, b, c = q[joint_index(i, 0):joint_index(i, 0) + 3]
        for mass, lengths in (
            (R.hip_mass, (R.hip_com, 0.0, 0.0)),
            (R.thigh_mass, (R.hip_length, R.thigh_com, 0.0)),
            (R.shank_mass, (R.hip_length, R.thigh_length, R.shank_com)),
        ):
            total = total + mass * (q[:3] + rot @ (np.array(hip) + chain_fk(a, b, c, *lengths)))
    return total / R.total_mass


def foot_world(q: np.ndarray, leg: int) -> np.ndarray:
    a, b, c = q[joint_index(leg, 0):joint_index(leg, 0) + 3]
    return body_to_world(q[:3], q[3:6], np.array(R.hip_offsets[leg])
                         + chain_fk(a, b, c, *R.foot_chain))  # fmt: skip


def jacobian(q: np.ndarray, leg: int) -> np.ndarray:
    a, b, c = q[joint_index(leg, 0):joint_index(leg, 0) + 3]
    return np.array(chain_fk_jacobian(a, b, c, *R.foot_chain)[1]).reshape(3, 3)


# --- the phase table -----------------------------------------------------------------------


def test_phase_mapping_is_the_documented_one():
    assert RaibertController.PHASE_NAMES == ("stanceFLRR", "flightFLRR", "stanceFRRL",
                                             "flightFRRL")
    # the stance pair carries the robot (virtual-leg forces), the others swing (none)
    for phase in (STANCE_FLRR, STANCE_FRRL):
        c = controller(phase, p=THESIS)
        c.step(0.0, compressed(PAIRS[phase // 2]), DQ0, ALL, STILL)
        for leg in range(N_LEGS):
            assert (np.abs(c.leg_forces[leg]).max() > 1.0) == (leg in PAIRS[phase // 2])
            assert np.isnan(c.joint_targets[leg]).all() == (leg in PAIRS[phase // 2])


# --- guard 3.9 through the controller, each condition on its own ---------------------------


def test_stance_holds_without_a_guard():
    c = controller()
    for t in (0.0, 0.02, LATE, 0.3):
        c.step(t, Q0, DQ0, ALL, STILL)
    assert c.phase == STANCE_FLRR


def test_liftoff_on_an_extended_knee():
    c = controller()
    c.step(0.0, Q0, DQ0, ALL, STILL)
    # FL extended to the threshold, RR flexed so that the spring is compressed (F_z > 0)
    q = with_joints(with_joints(Q0, FL, (0.0, -0.45, 0.9)), RR, (0.0, -0.8, 1.6))
    c.step(LATE, q, DQ0, ALL, STILL)
    assert c.phase == STANCE_FLRR and c.virtual_force[2] > 10.0
    q[knee(FL)] = 0.899
    c.step(LATE + 0.001, q, DQ0, ALL, STILL)
    assert c.phase == FLIGHT_FLRR


def test_liftoff_on_a_negative_leg_force():
    c = controller()
    c.step(0.0, Q0, DQ0, ALL, STILL)
    q = Q0.copy()
    q[[knee(FL), knee(RR)]] = 1.19  # legs 1.3 mm longer than at touchdown, knees >> 0.9
    c.step(LATE, q, DQ0, ALL, STILL)
    assert c.phase == FLIGHT_FLRR


#: the guard 3.9 and VMC 3.7 as printed (extensions tested on their own below)
THESIS = params.replace(P, {"extensions.liftoff_all_feet_lost": False,
                            "extensions.carry_leg_weight": False}, source="tests")


def test_liftoff_on_lost_contact_only_after_touching():
    c = controller(p=THESIS)
    c.step(0.0, Q0, DQ0, [True, True, True, False], STILL)  # RR has not landed yet
    c.step(LATE, Q0, DQ0, [True, True, True, False], STILL)
    assert c.phase == STANCE_FLRR  # RR never touched: it has not lost contact
    c.step(LATE + 0.001, Q0, DQ0, [False, True, True, False], STILL)
    assert c.phase == FLIGHT_FLRR  # FL touched and lost contact


def test_with_all_feet_lost_one_foot_off_the_ground_is_no_flight():
    c = controller()
    assert P.extensions.liftoff_all_feet_lost
    c.step(0.0, Q0, DQ0, ALL, STILL)
    c.step(LATE, Q0, DQ0, [False, True, True, True], STILL)
    assert c.phase == STANCE_FLRR  # FL off, RR still carries the robot
    c.step(LATE + 0.001, Q0, DQ0, [False, True, True, False], STILL)
    assert c.phase == FLIGHT_FLRR


def test_liftoff_waits_for_the_dwell():
    c = controller()
    c.step(0.0, Q0, DQ0, ALL, STILL)
    c.step(0.02, Q0, DQ0, NONE, STILL)
    assert c.phase == STANCE_FLRR
    c.step(P.guards.min_stance, Q0, DQ0, NONE, STILL)
    assert c.phase == FLIGHT_FLRR


# --- guard 3.10 through the controller -----------------------------------------------------


def flight_knees(fr: float, rl: float) -> np.ndarray:
    q = Q0.copy()
    q[knee(FR)], q[knee(RL)] = fr, rl
    return q


def test_touchdown_needs_a_preparing_foot_in_contact_and_a_flexed_preparing_knee():
    c = controller(FLIGHT_FLRR)  # FR and RL prepare
    c.step(0.0, flight_knees(0.95, 0.95), DQ0, [False, True, True, False], STILL)
    assert c.phase == FLIGHT_FLRR  # contact, but no knee >= 1.0
    c.step(0.001, flight_knees(1.2, 1.2), DQ0, NONE, STILL)
    assert c.phase == FLIGHT_FLRR  # knees flexed, no contact
    c.step(0.002, flight_knees(1.2, 1.2), DQ0, [True, False, False, True], STILL)
    assert c.phase == FLIGHT_FLRR  # only the retracting legs touch
    c.step(0.003, flight_knees(1.0, 0.95), DQ0, [False, False, True, False], STILL)
    assert c.phase == STANCE_FRRL  # FR's knee, RL's contact: any and any


def test_the_cycle_visits_the_phases_in_order():
    c = controller(FLIGHT_FRRL)
    seen = [c.phase]
    t = 0.0
    for _ in range(2):
        for pair in PAIRS:
            contact = [i in pair for i in range(N_LEGS)]
            t += 0.1
            c.step(t, Q0, DQ0, contact, STILL)  # touchdown of the preparing pair
            seen.append(c.phase)
            t += 0.1
            c.step(t, Q0, DQ0, NONE, STILL)  # lift-off: lost contact
            seen.append(c.phase)
    assert seen == [3, 0, 1, 2, 3, 0, 1, 2, 3]


# --- stance-time measurement (§3.2.3) ------------------------------------------------------


def test_stance_time_is_measured_from_touchdown_to_liftoff():
    c = controller(FLIGHT_FLRR)
    assert c.stance_time == P.stance.t_initial == 0.2
    c.step(1.0, Q0, DQ0, ALL, STILL)  # touchdown of FR, RL
    assert c.phase == STANCE_FRRL and c.stance_time == 0.2
    c.step(1.25, Q0, DQ0, NONE, STILL)  # lift-off after 0.25 s
    w = P.stance.filter
    assert c.stance_time == pytest.approx((1 - w) * 0.2 + w * 0.25)
    c.step(2.0, Q0, DQ0, ALL, STILL)
    c.step(2.9, Q0, DQ0, NONE, STILL)  # 0.9 s, clipped to t_max = 0.5 s
    assert c.stance_time == pytest.approx((1 - w) * ((1 - w) * 0.2 + w * 0.25) + w * 0.5)


def test_a_low_touchdown_does_not_shorten_the_spring():
    """extensions.rest_length_floor: |r0| of eq. 3.12 is at least placement.touchdown_height."""
    rv = com_by_links(Q0) - (foot_world(Q0, FR) + foot_world(Q0, RL)) / 2
    r = np.linalg.norm(rv)
    assert r == pytest.approx(0.3224, abs=1e-4) and r < P.placement.touchdown_height  # 0.335 m
    for floor, r0 in ((True, P.placement.touchdown_height), (False, r)):
        c = controller(FLIGHT_FLRR, p=params.replace(
            P, {"extensions.rest_length_floor": floor}, source="tests"))
        c.step(1.0, Q0, DQ0, ALL, STILL)  # touchdown of FR, RL with the CoM at rest
        assert c.phase == STANCE_FRRL
        expected = P.virtual_leg.stiffness * (r0 - r) * rv / r  # 3.13, 154 N up with the floor
        np.testing.assert_allclose(c.virtual_force, expected, atol=1e-9)
    assert expected[2] == pytest.approx(0.0, abs=1e-12)


def test_the_stance_begun_at_reset_is_not_measured():
    c = controller()
    c.step(0.0, Q0, DQ0, ALL, STILL)
    c.step(0.3, Q0, DQ0, NONE, STILL)
    assert c.phase == FLIGHT_FLRR and c.stance_time == 0.2


# --- virtual leg 3.12-3.13, VMC 3.7, energy 3.18-3.19, attitude 3.14-3.17 -------------------


def compressed(legs=(FL, RR)) -> np.ndarray:
    q = Q0.copy()
    for leg in legs:
        q = with_joints(q, leg, (0.0, -0.65, 1.3))
    return q


def test_virtual_leg_force_and_vmc_torques_by_hand():
    c = controller(p=THESIS)
    q = compressed()
    tau = c.step(0.001, q, DQ0, ALL, STILL)
    r0 = np.linalg.norm(com_by_links(Q0) - (foot_world(Q0, FL) + foot_world(Q0, RR)) / 2)
    r = com_by_links(q) - (foot_world(q, FL) + foot_world(q, RR)) / 2
    f = P.virtual_leg.stiffness * (r0 - np.linalg.norm(r)) * r / np.linalg.norm(r)
    assert f[2] == pytest.approx(12000 * 0.0111, rel=0.01)  # 1.1 cm compression
    np.testing.assert_allclose(c.virtual_force, f, atol=1e-9)
    for leg in (FL, RR):
        np.testing.assert_allclose(c.leg_forces[leg], f / 2, atol=1e-9)
        j0 = joint_index(leg, 0) - 6
        np.testing.assert_allclose(tau[j0:j0 + 3], -jacobian(q, leg).T @ (f / 2), atol=1e-9)
    for leg in (FR, RL):
        np.testing.assert_array_equal(c.leg_forces[leg], 0.0)


def test_energy_error_is_bounded_and_shapes_the_force_while_extending():
    c = controller()
    e_ref = R.total_mass * R.gravity * (P.placement.touchdown_height + P.energy.hop_height)
    e0 = R.total_mass * R.gravity * com_by_links(Q0)[2]
    # CoM 0.32220 m high in the nominal stand: 21.312 * 9.81 * (0.335 + 0.02 - 0.32220) = 6.857 J
    assert com_by_links(Q0)[2] == pytest.approx(0.32220, abs=1e-5)
    assert e_ref - e0 == pytest.approx(6.857, abs=1e-3)
    q = compressed()
    c.step(0.001, q, DQ0, ALL, STILL)
    assert c.energy_error == P.energy.max_error == 5.0  # bounded
    spring_z = c.virtual_force[2]  # CoM at rest: not extending, no energy force
    dq = DQ0.copy()
    dq[2] = 0.1  # the body moves up: the virtual leg extends
    c.step(0.002, q, dq, ALL, STILL)
    r0 = np.linalg.norm(com_by_links(Q0) - (foot_world(Q0, FL) + foot_world(Q0, RR)) / 2)
    r = np.linalg.norm(com_by_links(q) - (foot_world(q, FL) + foot_world(q, RR)) / 2)
    assert c.virtual_force[2] - spring_z == pytest.approx(P.energy.c * 5.0 * (r0 - r), abs=1e-9)


def test_energy_error_within_the_bound():
    z_com = com_by_links(Q0)[2]
    p = params.replace(P, {"placement.touchdown_height": z_com + 0.01, "energy.hop_height": 0.0})
    c = controller(p=p)
    c.step(0.001, Q0, DQ0, ALL, STILL)
    assert c.energy_error == pytest.approx(21.312 * 9.81 * 0.01, abs=1e-9)  # 2.0907 J


@pytest.mark.parametrize("phase", [STANCE_FLRR, STANCE_FRRL])
def test_attitude_forces_and_compensating_hip_torques_by_hand(phase):
    g = P.active_gains
    q = Q0.copy()
    q[3], q[4] = 0.04, 0.05  # roll, pitch
    dq = DQ0.copy()
    dq[3], dq[4] = 0.5, -0.2  # their rates
    c = controller(phase, q, dq, p=THESIS)
    tau = c.step(0.0, q, dq, ALL, STILL)  # spring at its rest length: attitude terms only
    f_pitch = g.k_pitch * 0.05 + g.d_pitch * -0.2  # 3.14: 450 * 0.05 - 60 * 0.2 = 10.5 N
    f_roll = g.k_roll * 0.04 + g.d_roll * 0.5  # 3.15: 300 * 0.04 + 50 * 0.5 = 37 N
    assert (f_pitch, f_roll) == pytest.approx((10.5, 37.0))
    np.testing.assert_array_equal(c.virtual_force, 0.0)
    rot = rotation_matrix(q[3:6])
    for leg in PAIRS[phase // 2]:
        sx, sy = LEG_SIGNS[leg]
        fz = sx * f_pitch - sy * f_roll
        np.testing.assert_allclose(c.leg_forces[leg], (0.0, 0.0, fz), atol=1e-12)
        expected = -jacobian(q, leg).T @ rot.T @ np.array([0.0, 0.0, fz])
        expected[0] += sx * sy * R.body_width * f_pitch / 2  # 3.16
        expected[1] += sx * sy * R.body_length * f_roll / 2  # 3.17
        j0 = joint_index(leg, 0) - 6
        np.testing.assert_allclose(tau[j0:j0 + 3], expected, atol=1e-9)


# --- swing legs: retract target and foot placement (3.1, 3.4-3.6, Fig. 3.8, 3.11) ---------


def test_retracting_legs_follow_the_swing_pd():
    kp, lim = P.swing.kp, P.swing.torque_limit
    assert (P.swing.kp, P.swing.kd) == ((80.0, 80.0, 40.0), (4.0, 2.0, 1.0))  # used by hand below
    c = controller()
    tau = c.step(0.0, Q0, DQ0, ALL, STILL)
    q_r = c.joint_targets[FR]
    assert chain_fk(*q_r, *R.foot_chain) == pytest.approx(P.swing.retract_foot, abs=1e-12)
    for leg in (FR, RL):
        j0 = joint_index(leg, 0) - 6
        expected = [max(-lim, min(lim, kp[j] * (q_r[j] - Q0[6 + j0 + j]))) for j in range(3)]
        np.testing.assert_allclose(tau[j0:j0 + 3], expected, atol=1e-12)
    assert tau[joint_index(FR, 1) - 6] == -lim  # HFE error 0.30 rad: limited
    # small errors, with rates: T = kp (q_r - q) - kd dq
    q = with_joints(Q0, FR, q_r + np.array([0.01, 0.02, -0.03]))
    dq = DQ0.copy()
    dq[joint_index(FR, 0):joint_index(FR, 0) + 3] = (0.1, 0.2, 0.3)
    tau = c.step(0.001, q, dq, ALL, STILL)
    j0 = joint_index(FR, 0) - 6
    np.testing.assert_allclose(tau[j0:j0 + 3], (-80 * 0.01 - 4 * 0.1, -80 * 0.02 - 2 * 0.2,
                                                40 * 0.03 - 1 * 0.3), atol=1e-12)  # fmt: skip


def target_world(c: RaibertController, q: np.ndarray, leg: int) -> np.ndarray:
    a, b, k = c.joint_targets[leg]
    return body_to_world(q[:3], q[3:6], np.array(R.hip_offsets[leg])
                         + chain_fk(a, b, k, *R.foot_chain))  # fmt: skip


def test_foot_placement_in_world_coordinates_same_height_for_the_pair():
    q = Q0.copy()
    q[2] += 0.05
    q[4], q[5] = 0.1, 0.5  # pitched (the two hips at different heights) and yawed
    dq = DQ0.copy()
    v_heading = np.array([0.2, -0.05])
    dq[0:2] = rotation_matrix((0.0, 0.0, 0.5))[:2, :2] @ v_heading
    c = controller(FLIGHT_FLRR, q, dq)
    c.step(0.0, q, dq, NONE, (0.1, 0.0, 0.5))  # yaw at its target: beta = 0
    assert c.yaw_correction == 0.0
    t_st, k_foot = P.stance.t_initial, P.active_gains.k_foot
    dx = v_heading[0] * t_st / 2 + k_foot * (v_heading[0] - 0.1)  # 3.1: 0.02 + 0.008
    dy = v_heading[1] * t_st / 2 + k_foot * v_heading[1]  # -0.005 - 0.004
    com = com_by_links(q)
    heading = rotation_matrix((0.0, 0.0, 0.5))
    for leg in (FR, RL):
        hx, hy, _ = R.hip_offsets[leg]
        expected = com + heading @ np.array([hx + dx, hy + dy, 0.0])
        expected[2] = com[2] - P.placement.touchdown_height  # Fig. 3.8
        np.testing.assert_allclose(target_world(c, q, leg), expected, atol=1e-9)
    assert not c.ik_clamped.any()


def test_yaw_rotates_the_touchdown_points_about_the_virtual_hip():
    c = controller(FLIGHT_FLRR)
    c.step(0.0, Q0, DQ0, NONE, (0.0, 0.0, 0.2))
    beta = -P.yaw.k * 0.2  # 3.6 with the sign the physics needs
    assert c.yaw_correction == pytest.approx(beta)
    com = com_by_links(Q0)
    for leg in (FR, RL):
        hip = np.array(R.hip_offsets[leg])
        expected = com + rotation_matrix((0.0, 0.0, beta)) @ hip
        expected[2] = com[2] - P.placement.touchdown_height
        np.testing.assert_allclose(target_world(c, Q0, leg), expected, atol=1e-9)
    off = controller(FLIGHT_FLRR, p=params.replace(P, {"yaw.enabled": False}))
    off.step(0.0, Q0, DQ0, NONE, (0.0, 0.0, 0.2))
    assert off.yaw_correction == 0.0


def test_com_velocity_is_the_rate_of_the_com():
    rng = np.random.default_rng(8)
    h = 1e-7
    for _ in range(5):
        q = Q0 + rng.normal(0, 0.2, 18)
        dq = rng.normal(0, 1.0, 18)
        c = controller(q=q, dq=dq)
        fd = (com_by_links(q + h * dq) - com_by_links(q - h * dq)) / (2 * h)
        np.testing.assert_allclose(c.com_velocity, fd, atol=1e-7)
        np.testing.assert_allclose(c.com, com_by_links(q), atol=1e-14)


# --- robustness, determinism, errors -------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
moderate = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    phase=st.integers(0, 3),
    q=st.lists(finite, min_size=18, max_size=18),
    dq=st.lists(finite, min_size=18, max_size=18),
    contact=st.lists(st.booleans(), min_size=4, max_size=4),
    command=st.lists(finite, min_size=3, max_size=3),
    t=st.floats(min_value=0.0, max_value=1e6),
)
def test_outputs_are_finite_and_bounded_for_any_finite_input(phase, q, dq, contact, command, t):
    c = controller(phase, np.array(q), np.array(dq))
    for k in range(3):
        tau = c.step(t + 0.05 * k, np.array(q), np.array(dq), contact, command)
        assert tau.shape == (N_JOINTS,)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= P.limits.torque)
        contact = [not x for x in contact]


@settings(max_examples=200, deadline=None)
@given(
    q=st.lists(moderate, min_size=18, max_size=18),
    dq=st.lists(moderate, min_size=18, max_size=18),
    contact=st.lists(st.booleans(), min_size=4, max_size=4),
)
def test_diagnostics_are_finite_for_moderate_inputs(q, dq, contact):
    c = controller(STANCE_FRRL, np.array(q), np.array(dq))
    c.step(0.0, np.array(q), np.array(dq), contact, STILL)
    for value in (c.virtual_force, c.leg_forces, c.com, c.com_velocity):
        assert np.all(np.isfinite(value))
    assert math.isfinite(c.stance_time) and math.isfinite(c.energy_error)


def random_run(c: RaibertController, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c.reset(0.0, Q0, DQ0)
    out = []
    for k in range(400):
        q = Q0 + rng.normal(0, 0.05, 18)
        dq = rng.normal(0, 0.5, 18)
        contact = list(rng.random(4) < 0.5)
        out.append(c.step(k * 1e-3, q, dq, contact, (0.1, 0.0, 0.0)))
        out.append([c.phase, c.stance_time, c.energy_error, *c.virtual_force])
    return np.concatenate([np.ravel(x) for x in out])


def test_same_inputs_give_the_same_outputs():
    a, b = RaibertController(P), RaibertController(P)
    first = random_run(a, 11)
    np.testing.assert_array_equal(first, random_run(b, 11))
    np.testing.assert_array_equal(first, random_run(a, 11))  # reset restores everything
    assert not np.array_equal(first, random_run(a, 12))


def test_misuse_is_reported():
    c = RaibertController(P)
    with pytest.raises(LawError, match=r"step\(\) before reset\(\)"):
        c.step(0.0, Q0, DQ0, ALL, STILL)
    c.reset(1.0, Q0, DQ0)
    with pytest.raises(LawError, match=r"step\(t=0\.5\) after t=1\.0"):
        c.step(0.5, Q0, DQ0, ALL, STILL)
    with pytest.raises(ValueError, match=r"q: expected 18 values, got shape \(12,\)"):
        c.step(1.0, Q0[:12], DQ0, ALL, STILL)
    with pytest.raises(ValueError, match=r"contact: expected 4 flags, got shape \(2,\)"):
        c.step(1.0, Q0, DQ0, [True, True], STILL)
    with pytest.raises(ValueError, match=r"command: expected 3 values, got shape \(2,\)"):
        c.step(1.0, Q0, DQ0, ALL, (0.0, 0.0))
    with pytest.raises(ValueError, match="phase = 4"):
        c.reset(0.0, Q0, DQ0, phase=4)


def test_the_binding_does_not_import_the_plant():
    import subprocess
    import sys

    code = ("import sys, controller.c.binding, controller.params, controller.hopper.params; "
            "print([m for m in sys.modules if m == 'plant' or m.startswith('plant.')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
