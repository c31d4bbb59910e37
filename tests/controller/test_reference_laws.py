"""The control laws of thesis ch. 3 in the recorded reference (``reference/laws.py``, the
Python twin of ``controller/c/laws.c``; the C laws meet it bit for bit, tests/controller/c/)
against hand-computed values, one equation at a time."""

from __future__ import annotations

import math

import pytest
from reference import laws

KNEE_OFF, KNEE_ON = 0.9, 1.0
DWELL = 0.04
NOMINAL = dict(knees=(1.2, 1.2), force_z=50.0, touched=(True, True), contact=(True, True),
               knee_liftoff=KNEE_OFF, elapsed=0.1, min_stance=DWELL)


def liftoff(**changes) -> bool:
    return laws.guard_liftoff(**{**NOMINAL, **changes})


# --- guards 3.9 and 3.10, each condition on its own -------------------------------------


def test_liftoff_guard_is_false_in_a_normal_stance():
    assert not liftoff()


def test_liftoff_guard_knee_extended():
    assert liftoff(knees=(1.2, 0.89))
    assert liftoff(knees=(0.5, 1.2))
    assert not liftoff(knees=(0.9, 0.9))  # "smaller than 0.9"


def test_liftoff_guard_negative_vertical_force():
    assert liftoff(force_z=-1e-9)
    assert not liftoff(force_z=0.0)


def test_liftoff_guard_lost_contact():
    assert liftoff(contact=(True, False))
    assert liftoff(contact=(False, True))
    # a leg that has not touched down yet in this stance has not lost contact
    assert not liftoff(touched=(True, False), contact=(True, False))


def test_liftoff_guard_lost_contact_of_all_feet():
    # extensions.liftoff_all_feet_lost: one foot off the ground is not a flight
    assert not liftoff(contact=(True, False), all_lost=True)
    assert not liftoff(contact=(False, True), all_lost=True)
    assert liftoff(contact=(False, False), all_lost=True)
    # a foot that never touched down does not count as lost
    assert not liftoff(touched=(True, False), contact=(False, False), all_lost=True)
    # the knee and force conditions are unchanged
    assert liftoff(knees=(1.2, 0.89), all_lost=True)
    assert liftoff(force_z=-1.0, all_lost=True)


def test_liftoff_guard_waits_for_the_dwell():
    for change in (dict(knees=(0.5, 0.5)), dict(force_z=-100.0), dict(contact=(False, False))):
        assert not liftoff(elapsed=DWELL - 1e-6, **change), change
        assert liftoff(elapsed=DWELL, **change), change
    assert liftoff(elapsed=0.0, min_stance=0.0, force_z=-1.0)  # min_stance = 0: the thesis


def test_touchdown_guard_needs_any_flexed_knee_and_any_contact():
    g = laws.guard_touchdown
    assert g((1.0, 0.5), (False, True), KNEE_ON)  # knee of one leg, contact of the other
    assert g((1.3, 1.3), (True, True), KNEE_ON)
    assert not g((0.99, 0.99), (True, True), KNEE_ON)  # no knee flexed enough
    assert not g((1.3, 1.3), (False, False), KNEE_ON)  # no contact


# --- stance time ---------------------------------------------------------------------------


def test_stance_time_update():
    assert laws.measure_stance_time(0.2, 0.25, 1.0, 0.05, 0.5) == 0.25  # thesis: last stance
    assert laws.measure_stance_time(0.2, 0.25, 0.5, 0.05, 0.5) == pytest.approx(0.225)
    assert laws.measure_stance_time(0.2, 0.9, 1.0, 0.05, 0.5) == 0.5  # clipped
    assert laws.measure_stance_time(0.2, 0.001, 0.5, 0.05, 0.5) == pytest.approx(0.125)
    assert laws.measure_stance_time(0.2, math.nan, 0.5, 0.05, 0.5) == 0.2


# --- virtual leg 3.12-3.13, energy 3.18-3.19 ---------------------------------------------


def test_virtual_leg_force():
    # r = (0.03, 0, 0.3): |r| = 0.301496..., r0 = 0.32, k = 12000
    r = (0.03, 0.0, 0.3)
    f, length = laws.virtual_leg_force(r, 0.32, 12000.0)
    n = math.sqrt(0.03**2 + 0.3**2)
    assert length == pytest.approx(n, abs=1e-15)
    mag = 12000.0 * (0.32 - n)  # 222.04 N
    assert mag == pytest.approx(222.0447, abs=1e-3)
    assert f == pytest.approx((mag * 0.03 / n, 0.0, mag * 0.3 / n), abs=1e-12)
    # extended beyond the rest length the signed force points to the foot
    f, _ = laws.virtual_leg_force((0.0, 0.0, 0.33), 0.32, 12000.0)
    assert f == pytest.approx((0.0, 0.0, -120.0), abs=1e-9)
    assert laws.virtual_leg_force((0.0, 0.0, 0.0), 0.32, 12000.0)[0] == (0.0, 0.0, 0.0)


def test_leg_thrust_is_along_the_line():
    f = laws.leg_thrust((3.0, 0.0, 4.0), 100.0)
    assert f == pytest.approx((60.0, 0.0, 80.0), abs=1e-12)
    assert laws.leg_thrust((0.0, 0.0, 0.0), 100.0) == (0.0, 0.0, 0.0)


def test_energy():
    # E = m g z + m/2 |v|^2 = 21.312 * 9.81 * 0.33 + 10.656 * (0.04 + 0.01 + 0.25)
    e = laws.energy(21.312, 9.81, 0.33, (0.2, -0.1, 0.5))
    assert e == pytest.approx(68.9937 + 3.1968, abs=1e-3)


def test_energy_force_with_bounded_error():
    # F_E = dE (|r0| - |r|) c = 3 J * 0.02 m * 1000 1/m^2 = 60 N
    assert laws.energy_force(3.0, 5.0, 0.34, 0.32, 1000.0) == pytest.approx(60.0)
    # dE beyond the bound is clipped to 5 J: 100 N, not 400 N
    assert laws.energy_force(20.0, 5.0, 0.34, 0.32, 1000.0) == pytest.approx(100.0)
    assert laws.energy_force(-20.0, 5.0, 0.34, 0.32, 1000.0) == pytest.approx(-100.0)


# --- attitude 3.14-3.17 --------------------------------------------------------------------


def test_attitude_force():
    assert laws.attitude_force(0.1, -0.5, 300.0, 40.0) == pytest.approx(30.0 - 20.0)


def test_attitude_forces_push_the_low_side_up():
    f = 10.0
    # pitch > 0 is nose down: front hips up, rear hips down
    assert laws.stance_hip_force(+1, +1, f, 0.0) == f
    assert laws.stance_hip_force(-1, -1, f, 0.0) == -f
    # roll > 0 is the left side up: left hips down, right hips up
    assert laws.stance_hip_force(+1, +1, 0.0, f) == -f
    assert laws.stance_hip_force(-1, -1, 0.0, f) == f


def test_compensation_torques_cancel_the_cross_moment():
    L, W, fp, fr = 0.5, 0.3, 10.0, 4.0
    # 3.16: M_pitch = b F / 2 = 0.3 * 10 / 2 = 1.5 N m; 3.17: M_roll = l F / 2 = 0.5 * 4 / 2 = 1
    assert laws.compensation_torques(+1, +1, fp, fr, L, W) == pytest.approx((1.5, 1.0))
    assert laws.compensation_torques(+1, -1, fp, fr, L, W) == pytest.approx((-1.5, -1.0))
    # the moment balance of a diagonal pair: hips (sx L/2, sy W/2), vertical forces from
    # stance_hip_force, the body receives minus the hip torques (HAA about x, HFE about y)
    for pair in (((+1, +1), (-1, -1)), ((+1, -1), (-1, +1))):
        mx = my = 0.0
        for sx, sy in pair:
            fz = laws.stance_hip_force(sx, sy, fp, fr)
            t_haa, t_hfe = laws.compensation_torques(sx, sy, fp, fr, L, W)
            mx += sy * W / 2 * fz - t_haa
            my += -sx * L / 2 * fz - t_hfe
        assert mx == pytest.approx(-W * fr)  # the roll moment only from the roll force
        assert my == pytest.approx(-L * fp)  # the pitch moment only from the pitch force


# --- foot placement 3.1, 3.4-3.6 -----------------------------------------------------------


def test_foot_placement():
    # x_f = v T/2 + k (v - v_des) + integral = 0.2*0.2/2 + 0.08*(0.2 - 0.1) + 0.003
    assert laws.foot_placement(0.2, 0.1, 0.2, 0.08, 0.003) == pytest.approx(0.02 + 0.008 + 0.003)


def test_placement_offset_is_the_rotated_hip_plus_the_bounded_velocity_terms():
    hx, hy = 0.25, 0.15
    assert laws.placement_offset(hx, hy, 0.0, 0.01, -0.02, 0.12) == pytest.approx((0.26, 0.13))
    # eqs. 3.4-3.5: D (cos(beta + beta0), sin(beta + beta0)) with D the half diagonal
    beta, d, b0 = 0.1, math.hypot(hx, hy), math.atan2(hy, hx)
    assert laws.placement_offset(hx, hy, beta, 0.0, 0.0, 0.12) == pytest.approx(
        (d * math.cos(beta + b0), d * math.sin(beta + b0)), abs=1e-15)
    # the velocity terms are bounded in length
    x, y = laws.placement_offset(0.0, 0.0, 0.0, 0.3, 0.4, 0.12)
    assert (x, y) == pytest.approx((0.072, 0.096))


def test_yaw_angle():
    # beta = dyaw T/2 - [k (yaw_des - yaw) - d dyaw] = 0.5*0.2/2 - [0.05*0.2 - 0.05*0.5]
    assert laws.yaw_angle(0.1, 0.3, 0.5, 0.2, 0.05, 0.05, 0.2) == pytest.approx(0.05 + 0.015)
    assert laws.yaw_angle(0.0, 3.0, 0.0, 0.2, 1.0, 0.0, 0.2) == -0.2  # bounded
    # the error is wrapped: yaw_des = -3.1, yaw = 3.1 is an error of +0.083 rad, not -6.2
    assert laws.yaw_angle(3.1, -3.1, 0.0, 0.2, 1.0, 0.0, 1.0) == pytest.approx(
        -(2 * math.pi - 6.2), abs=1e-12)


# --- stance legs that carry their own weight (extensions.carry_leg_weight) ------------------


def _leg_points(a: float, b: float, c: float) -> list[tuple[float, tuple[float, ...]]]:
    """(mass, hip-frame position) of each link CoG and of the foot, link by link."""
    from quadcosim.controller.params import load_raibert
    from reference.kinematics import chain_fk

    r = load_raibert().robot
    links = [(r.hip_mass, (r.hip_com, 0.0, 0.0)),
             (r.thigh_mass, (r.hip_length, r.thigh_com, 0.0)),
             (r.shank_mass, (r.hip_length, r.thigh_length, r.shank_com))]
    return [(m, chain_fk(a, b, c, *lengths)) for m, lengths in links] + [
        (-r.leg_mass, chain_fk(a, b, c, *r.foot_chain))]


def test_leg_weight_torques_are_the_gradient_of_the_legs_weight_above_its_foot():
    """tau_g = dW/dq with W = g sum_l m_l (z_l - z_foot): the weight carried to the foot."""
    from quadcosim.controller.params import load_raibert
    from reference.kinematics import chain_fk_jacobian

    r = load_raibert().robot
    g, q = r.gravity, (0.1, -0.55, 1.3)
    up = (0.05, -0.1, math.sqrt(1 - 0.05**2 - 0.1**2))  # world z in a tilted body frame

    def weight_above_foot(qq) -> float:
        return g * sum(m * (p[0] * up[0] + p[1] * up[1] + p[2] * up[2])
                       for m, p in _leg_points(*qq))

    h = 1e-6
    grad = []
    for j in range(3):
        qp, qm = list(q), list(q)
        qp[j] += h
        qm[j] -= h
        grad.append((weight_above_foot(qp) - weight_above_foot(qm)) / (2 * h))
    _, jf = chain_fk_jacobian(*q, *r.foot_chain)
    _, jc = chain_fk_jacobian(*q, *r.com_chain)
    tau = laws.leg_weight_torques(jf, jc, up, r.total_mass, r.leg_mass, g)
    assert tau == pytest.approx(grad, abs=1e-6)
    # the knee carries the shank: 0.548 kg at 0.1 m against 2.828 kg at the foot, 0.2 m
    assert abs(tau[2]) > 0.1


def test_swing_pd_with_limit():
    # T = kp (q_des - q) - kd dq = 80 * 0.1 - 2 * 1.5 = 5
    assert laws.swing_pd(1.0, 0.9, 1.5, 80.0, 2.0, 15.0) == pytest.approx(5.0)
    assert laws.swing_pd(1.0, 0.0, 0.0, 80.0, 2.0, 15.0) == 15.0
    assert laws.swing_pd(-1.0, 0.0, 0.0, 80.0, 2.0, 15.0) == -15.0


def test_saturate_maps_nan_to_zero():
    assert laws.saturate(math.nan, 1.0) == 0.0
    assert laws.saturate(math.inf, 1.0) == 1.0
    assert laws.saturate(-math.inf, 1.0) == -1.0
