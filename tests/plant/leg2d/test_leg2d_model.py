"""Physics of the planar single-leg plant core (real Exudyn): parameters, kinematics, statics,
contact law, flight dynamics, errors and state rollback."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.controller.c.binding import Hopper
from quadcosim.controller.hopper.params import load_hopper
from quadcosim.params.contract_leg2d import HIP, JOINT_INDEX, KNEE, N_Q, PITCH, Z
from quadcosim.plant.leg2d.model import BodyOnGroundError, Leg2DPlant
from quadcosim.plant.leg2d.params import load_leg2d
from quadcosim.plant.quadruped.model import PlantError
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

P = load_leg2d()
P_PITCH = params.replace(P, {"body.pitch_joint": True})
G = P.environment.gravity
WEIGHT = P.total_mass * G
Q0 = np.array(P.initial.q)
H = 1e-3
#: joint PD that holds the initial stand in the tests (N m/rad, N m s/rad)
K_HOLD, D_HOLD = 200.0, 3.0


def hold(plant: Leg2DPlant, seconds: float, q_ref=Q0) -> None:
    """Step with a joint PD towards the joint angles of ``q_ref``."""
    j = list(JOINT_INDEX)
    for _ in range(round(seconds / H)):
        plant.set_torques(K_HOLD * (q_ref[j] - plant.q[j]) - D_HOLD * plant.dq[j])
        plant.step(H)


def test_the_leg_is_the_quadrupeds_and_the_model_a_quarter_of_it():
    mech = load_mech()
    for name in ("hip", "thigh", "shank", "contact", "environment", "joint"):
        assert getattr(P, name) == getattr(mech, name), name
    # the same RK4 and inner step; the leg has no touchdown split (Leg2DPlant refuses it)
    assert (P.integrator.method, P.integrator.inner_step) == (mech.integrator.method,
                                                              mech.integrator.inner_step)
    assert not P.integrator.split_touchdown and mech.integrator.split_touchdown
    assert P.body.mass == pytest.approx(mech.body.mass / 4)
    np.testing.assert_allclose(P.body.inertia, np.array(mech.body.inertia) / 4)
    assert P.total_mass == pytest.approx(mech.total_mass / 4)


@pytest.mark.parametrize("mech", [P, P_PITCH], ids=["sliders", "pitch"])
def test_kernel_kinematics_match_exudyn_at_random_states(mech):
    plant = Leg2DPlant(mech, sensors=True)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, dq = rng.uniform(-1.5, 1.5, N_Q), rng.uniform(-3, 3, N_Q)
        q[Z] = 1.0  # foot in the air
        if not mech.body.pitch_joint:
            q[PITCH] = dq[PITCH] = 0.0
        plant.reset(q, dq)
        pos, vel = plant.exudyn_foot()
        np.testing.assert_allclose(plant.p_foot, pos, atol=1e-12)
        np.testing.assert_allclose(plant.v_foot, vel, atol=1e-12)


def test_initial_pose_puts_the_foot_on_the_ground_below_the_hip():
    plant = Leg2DPlant(P)
    np.testing.assert_allclose(plant.p_foot, [0.0, 0.0], atol=1e-7)
    assert plant.contact[0]


@pytest.mark.parametrize("mech", [P, P_PITCH], ids=["sliders", "pitch"])
def test_internal_torques_leave_the_flight_of_the_com_ballistic(mech):
    """In flight only gravity acts on the whole leg: its CoM (the hopper controller's CoM model,
    from its own copy of the masses) falls as a point mass whatever the joints do."""
    q = Q0.copy()
    q[Z] = 2.0
    dq = np.array([0.3, 0.5, 0.0, 0.0, 0.0])
    plant = Leg2DPlant(mech)
    plant.reset(q, dq)
    com_of = Hopper(load_hopper()).kinematics
    k0 = com_of(list(plant.q), list(plant.dq))
    t = 0.0
    for i in range(300):
        plant.set_torques([3.0 * np.sin(20 * t), -2.0 * np.cos(15 * t)])  # swing the leg
        plant.step(H)
        t = (i + 1) * H
    k = com_of(list(plant.q), list(plant.dq))
    assert abs(plant.q[HIP] - Q0[HIP]) > 0.1  # the leg did swing
    expected = (k0.com[0] + k0.v_com[0] * t, k0.com[1] + k0.v_com[1] * t - 0.5 * G * t * t)
    # up to the RK4 error of the fast leg swing (1e-8 m, 1e-6 m/s over 0.3 s)
    np.testing.assert_allclose(k.com, expected, rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(k.v_com, (k0.v_com[0], k0.v_com[1] - G * t), rtol=0.0, atol=2e-6)
    assert not plant.contact[0] and np.all(plant.grf == 0.0)


def test_static_stand_carries_the_weight_with_penetration_m_g_over_k_z():
    plant = Leg2DPlant(P)
    hold(plant, 2.0)
    fz, pen = [], []
    for _ in range(300):  # average over the last 0.3 s
        hold(plant, H)
        fz.append(plant.grf[1])
        pen.append(-plant.p_foot[1])
    assert plant.contact[0]
    assert np.mean(fz) == pytest.approx(WEIGHT, rel=1e-3)
    # 5.328 kg * 9.81 m/s^2 / 5e4 N/m = 1.045 mm, the quadruped's on four feet
    assert np.mean(pen) == pytest.approx(WEIGHT / P.contact.k_z, rel=1e-3)
    assert np.mean(pen) == pytest.approx(1.045e-3, abs=1e-6)


def test_touchdown_point_is_stored_where_the_foot_crossed_the_ground_and_pulls_back():
    q = Q0.copy()
    q[Z] += 0.02
    dq = np.array([0.5, 0.0, 0.0, 0.0, 0.0])  # moving forward at touchdown
    plant = Leg2DPlant(P)
    plant.reset(q, dq)
    assert np.isnan(plant.anchor)
    while not plant.contact[0]:
        hold(plant, H)
    x0 = plant.anchor
    assert abs(x0 - plant.p_foot[0]) < 0.5 * H + 1e-9  # within one step of foot travel
    hold(plant, 0.05)
    assert plant.anchor == x0  # kept during the stance
    c = P.contact
    fx = -c.k_xy * (plant.p_foot[0] - x0) - c.d_xy * plant.v_foot[0]  # eq. 2.3
    assert plant.grf[0] == pytest.approx(fx, rel=1e-12)
    assert plant.grf[0] < 0.0  # the anchored spring holds the foot against the forward motion


def test_hip_on_the_ground_ends_the_run_with_a_clear_error():
    plant = Leg2DPlant(P)
    q = Q0.copy()
    q[Z] = 0.3
    plant.reset(q)
    with pytest.raises(BodyOnGroundError, match="hip joint is below the ground"):
        for _ in range(2000):  # no torques: the leg folds and the body falls on the ground
            plant.step(H)
    with pytest.raises(PlantError, match="failed earlier"):
        plant.step(H)


def test_step_and_state_errors():
    plant = Leg2DPlant(P)
    with pytest.raises(PlantError, match="integer multiple"):
        plant.step(1.5e-3)
    with pytest.raises(PlantError, match="shape"):
        plant.set_torques([1.0, 2.0, 3.0])
    q = Q0.copy()
    q[PITCH] = 0.1
    with pytest.raises(PlantError, match="no pitch joint"):
        plant.reset(q)


def test_state_rollback_continues_bit_for_bit():
    q = Q0.copy()
    q[Z] = 0.45
    plant = Leg2DPlant(P_PITCH)
    plant.reset(q)

    def run(n: int) -> np.ndarray:
        out = []
        for _ in range(n):
            hold(plant, H)
            out.append(np.r_[plant.q, plant.dq, plant.grf])
        return np.array(out)

    run(150)
    s = plant.get_state()
    a = run(200)  # through a touchdown
    plant.set_state(s)
    b = run(200)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, KNEE]) > 0.0 and a[:, -1].max() > WEIGHT  # it landed


def test_several_inner_steps_per_communication_step_match_single_steps():
    """With 5 inner steps per communication step the touchdown point is latched in Exudyn's
    pre-step hook; the run agrees with 5 single steps under the same held torques."""

    def run(substeps: int) -> np.ndarray:
        plant = Leg2DPlant(P)
        q = Q0.copy()
        q[Z] += 0.03
        plant.reset(q, [0.3, 0.0, 0.0, 0.0, 0.0])
        out = []
        for _ in range(60):  # a gentle PD held over 5 ms: it lands, moving forward
            j = list(JOINT_INDEX)
            plant.set_torques(60.0 * (Q0[j] - plant.q[j]) - 0.5 * plant.dq[j])
            for _ in range(substeps):
                plant.step(5 * H / substeps)
            out.append(np.r_[plant.q, plant.dq, plant.grf, plant.anchor])
        return np.array(out)

    a, b = run(1), run(5)
    assert np.isfinite(a[:, -1]).sum() > 30  # in contact, anchored, for most of the run
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)
