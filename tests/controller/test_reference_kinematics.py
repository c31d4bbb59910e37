"""Leg and body kinematics of the recorded reference (``reference/kinematics.py``, the Python
twin of ``controller/c/kinematics.c``; the C laws meet it bit for bit, tests/controller/c/):
conventions, FK/IK round trip, Jacobian, policy; and the C Raibert law's whole-robot CoM
against the plant's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadcosim.controller.params import load_raibert
from quadcosim.params.contract import N_LEGS
from reference.kinematics import (
    LegKinematics,
    body_to_world,
    chain_fk,
    chain_fk_jacobian,
    chain_ik,
    euler_rates_to_omega,
    rotation_matrix,
    world_to_body,
)

ROBOT = load_raibert().robot
L0, L1, L2 = ROBOT.foot_chain
KIN = LegKinematics(ROBOT.foot_chain, ROBOT.hip_offsets)
NOMINAL = (0.0, -0.6, 1.2)
#: nominal stand height: 0.05 + 0.2 cos(0.6) + 0.2 cos(0.6) (m)
NOMINAL_HEIGHT = 0.05 + 0.4 * math.cos(0.6)


def leg_plane_distance(p):
    """Distance from the HFE axis to p in the leg plane (the IK branch below the HAA axis)."""
    x, y, z = p
    return math.hypot(x, L0 - math.hypot(y, z))


def elementary(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


# --- conventions (params/contract.py) ----------------------------------------------------


def test_nominal_stand_puts_the_foot_under_the_hip():
    x, y, z = chain_fk(*NOMINAL, L0, L1, L2)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert z == pytest.approx(-NOMINAL_HEIGHT, abs=1e-15)
    assert NOMINAL_HEIGHT == pytest.approx(0.3801342, abs=1e-7)


def test_joint_signs():
    # positive HAA moves the foot to +y
    assert chain_fk(0.1, *NOMINAL[1:], L0, L1, L2)[1] > 0.03
    # positive HFE swings the foot backwards (-x)
    assert chain_fk(0.0, -0.5, 1.2, L0, L1, L2)[0] < -0.03
    # positive KFE flexes the knee, which points forwards: the knee (a chain with no shank) is
    # ahead of the hip in the nominal stand
    knee = chain_fk(*NOMINAL, L0, L1, 0.0)
    assert knee[0] == pytest.approx(L1 * math.sin(0.6), abs=1e-15)
    # all joints zero: the leg hangs straight down
    assert chain_fk(0.0, 0.0, 0.0, L0, L1, L2) == pytest.approx((0.0, 0.0, -(L0 + L1 + L2)))


def test_rotation_is_rz_ry_rx():
    rpy = (0.3, -0.2, 1.1)
    expected = elementary("z", rpy[2]) @ elementary("y", rpy[1]) @ elementary("x", rpy[0])
    np.testing.assert_allclose(rotation_matrix(rpy), expected, atol=1e-15)


def test_body_world_transforms_round_trip():
    rng = np.random.default_rng(1)
    pos, rpy = rng.normal(size=3), rng.normal(size=3)
    pts = rng.normal(size=(N_LEGS, 3))
    w = body_to_world(pos, rpy, pts)
    np.testing.assert_allclose(w, pos + pts @ rotation_matrix(rpy).T, atol=1e-15)
    np.testing.assert_allclose(world_to_body(pos, rpy, w), pts, atol=1e-14)


def test_euler_rates_to_angular_velocity_matches_dR_dt():
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(20):
        rpy, rates = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        dR = (rotation_matrix(rpy + h * rates) - rotation_matrix(rpy - h * rates)) / (2 * h)
        skew = dR @ rotation_matrix(rpy).T  # [omega_world]x
        w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(euler_rates_to_omega(rpy, rates, "world"), w, atol=1e-8)
        np.testing.assert_allclose(
            euler_rates_to_omega(rpy, rates, "body"), rotation_matrix(rpy).T @ w, atol=1e-8
        )
    with pytest.raises(ValueError, match="frame = 'hip'"):
        euler_rates_to_omega(rpy, rates, "hip")


# --- FK / IK / Jacobian --------------------------------------------------------------------


def test_fk_of_ik_is_identity_over_the_workspace():
    rng = np.random.default_rng(3)
    box = rng.uniform((-0.45, -0.45, -0.45), (0.45, 0.45, 0.1), size=(20000, 3))
    inside = [p for p in box if abs(L1 - L2) <= leg_plane_distance(p) <= L1 + L2]
    assert len(inside) > 5000
    worst = 0.0
    for p in inside:
        a, b, c, clamped = chain_ik(*p, L0, L1, L2)
        assert not clamped
        assert 0.0 <= c <= math.pi
        worst = max(worst, float(np.max(np.abs(np.array(chain_fk(a, b, c, L0, L1, L2)) - p))))
    assert worst < 1e-9


def test_ik_of_fk_recovers_the_joints_on_the_branch():
    rng = np.random.default_rng(4)
    q = rng.uniform((-0.8, -1.2, 0.05), (0.8, 1.2, 2.8), size=(5000, 3))
    for a, b, c in q:
        p = chain_fk(a, b, c, L0, L1, L2)
        if L0 + L1 * math.cos(b) + L2 * math.cos(b + c) <= 0.0:
            continue  # foot above the HAA axis in the leg plane: the other branch
        sol = chain_ik(*p, L0, L1, L2)
        assert sol[:3] == pytest.approx((a, b, c), abs=1e-7)
        assert not sol[3]


@pytest.mark.parametrize("lengths", [ROBOT.foot_chain, ROBOT.com_chain, (0.07, 0.25, 0.15)])
def test_jacobian_matches_finite_differences(lengths):
    rng = np.random.default_rng(5)
    h = 1e-6
    for q in rng.uniform(-2.0, 2.0, size=(200, 3)):
        p, jac = chain_fk_jacobian(*q, *lengths)
        assert p == pytest.approx(chain_fk(*q, *lengths), abs=1e-15)
        fd = np.empty((3, 3))
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = h
            fd[:, j] = (np.array(chain_fk(*(q + dq), *lengths))
                        - np.array(chain_fk(*(q - dq), *lengths))) / (2 * h)  # fmt: skip
        np.testing.assert_allclose(np.array(jac).reshape(3, 3), fd, atol=1e-6, rtol=0)


def test_ik_clamps_a_target_beyond_reach_onto_the_shell():
    target = (0.1, 0.05, -0.6)
    a, b, c, clamped = chain_ik(*target, L0, L1, L2)
    assert clamped
    assert c == pytest.approx(0.0, abs=1e-7)  # fully extended
    reached = chain_fk(a, b, c, L0, L1, L2)
    assert leg_plane_distance(reached) == pytest.approx(L1 + L2, abs=1e-12)
    # HAA kept, and the reached point is on the ray from the HFE axis through the target
    assert a == pytest.approx(math.atan2(target[1], -target[2]), abs=1e-15)
    hfe = np.array([0.0, -math.sin(a) * -L0, math.cos(a) * -L0])
    u, v = np.array(reached) - hfe, np.array(target) - hfe
    np.testing.assert_allclose(u / np.linalg.norm(u), v / np.linalg.norm(v), atol=1e-9)


def test_ik_clamps_a_target_inside_the_inner_shell():
    l1, l2 = 0.25, 0.15  # unequal links: the inner shell has radius 0.1
    target = (0.02, 0.0, -L0 - 0.03)  # 0.036 m from the HFE axis
    a, b, c, clamped = chain_ik(*target, L0, l1, l2)
    assert clamped
    assert c == pytest.approx(math.pi, abs=1e-7)  # fully folded
    x, y, z = chain_fk(a, b, c, L0, l1, l2)
    assert math.hypot(x, L0 - math.hypot(y, z)) == pytest.approx(l1 - l2, abs=1e-12)


def test_ik_on_the_boundary_and_on_the_haa_axis_is_not_clamped():
    straight = chain_fk(0.2, 0.3, 0.0, L0, L1, L2)
    assert not chain_ik(*straight, L0, L1, L2)[3]
    a, b, c, clamped = chain_ik(0.1, 0.0, 0.0, L0, L1, L2)  # on the HAA axis: HAA undefined
    assert a == 0.0 and not clamped
    assert chain_fk(a, b, c, L0, L1, L2) == pytest.approx((0.1, 0.0, 0.0), abs=1e-12)


def test_leg_arrays_have_leg_shapes_and_use_the_kernels():
    rng = np.random.default_rng(6)
    joints = np.array(NOMINAL) + rng.normal(0, 0.2, size=(N_LEGS, 3))
    feet = KIN.fk(joints)
    assert feet.shape == (N_LEGS, 3)
    jac = KIN.jacobian(joints)
    assert jac.shape == (N_LEGS, 3, 3)
    back, clamped = KIN.ik(feet)
    assert back.shape == (N_LEGS, 3) and clamped.dtype == bool and not clamped.any()
    np.testing.assert_allclose(KIN.fk(back), feet, atol=1e-12)
    for i in range(N_LEGS):
        p, j = chain_fk_jacobian(*joints[i], L0, L1, L2)
        np.testing.assert_array_equal(feet[i], p)
        np.testing.assert_array_equal(jac[i].ravel(), j)
    np.testing.assert_allclose(KIN.feet_body(joints), np.array(ROBOT.hip_offsets) + feet)
    with pytest.raises(ValueError, match=r"joints: expected shape \(4, 3\), got \(3, 4\)"):
        KIN.fk(joints.T)


def test_feet_and_com_agree_with_the_plant():
    """The reference's geometry gives the plant's (Exudyn's) feet, and the C Raibert law its
    whole-robot CoM."""
    from quadcosim.controller.c.binding import RaibertController
    from quadcosim.plant.quadruped.model import QuadrupedPlant
    from quadcosim.plant.quadruped.params import load_mech

    mech = load_mech()
    plant = QuadrupedPlant(mech, energy_sensors=True)
    ctrl = RaibertController(load_raibert())
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = np.array(mech.initial.q) + rng.normal(0, 0.3, 18)
        q[2] = 1.0
        plant.reset(q, np.zeros(18))
        feet, _ = plant.exudyn_feet()
        np.testing.assert_allclose(KIN.feet_world(q), feet, atol=1e-12)
        pos, masses = plant.link_com_positions()
        ctrl.reset(0.0, q, np.zeros(18))
        np.testing.assert_allclose(ctrl.com, masses @ pos / masses.sum(), atol=1e-12)
