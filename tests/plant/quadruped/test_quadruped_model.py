"""Physics of the plant core (real Exudyn): kinematics, statics, contact law, energy, integrator."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.plant.quadruped.model import PlantDivergedError, PlantError, QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

MECH = load_mech()
G = MECH.environment.gravity
WEIGHT = MECH.total_mass * G
Q0 = np.array(MECH.initial.q)
#: joint PD that holds the nominal stand in the tests (N m/rad, N m s/rad)
K_HOLD, D_HOLD = 200.0, 3.0


def hold_stand(plant: QuadrupedPlant, seconds: float, h: float = 1e-3, q_ref=Q0) -> list[float]:
    """Step with a joint PD towards ``q_ref`` (computed every step); returns body heights."""
    z = []
    for _ in range(round(seconds / h)):
        q, dq = plant.q, plant.dq
        plant.set_torques(K_HOLD * (q_ref[6:] - q[6:]) - D_HOLD * dq[6:])
        plant.step(h)
        z.append(plant.q[2])
    return z


def test_kernel_kinematics_match_exudyn_at_random_states():
    plant = QuadrupedPlant(MECH, energy_sensors=True)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, dq = rng.uniform(-1.5, 1.5, 18), rng.uniform(-3, 3, 18)
        q[2] = 1.0  # all feet in the air
        plant.reset(q, dq)
        pos, vel = plant.exudyn_feet()
        np.testing.assert_allclose(plant.p_foot, pos, atol=1e-12)
        np.testing.assert_allclose(plant.v_foot, vel, atol=1e-12)


def test_nominal_pose_puts_feet_on_the_ground_below_the_hips():
    plant = QuadrupedPlant(MECH)
    p = plant.p_foot
    np.testing.assert_allclose(p[:, 2], 0.0, atol=1e-7)
    np.testing.assert_allclose(p[:, :2], np.array(MECH.hip_offsets)[:, :2], atol=1e-12)


def test_free_fall_is_ballistic():
    q = Q0.copy()
    q[2] = 2.0
    plant = QuadrupedPlant(MECH)
    plant.reset(q)
    for _ in range(300):
        plant.step(1e-3)
    assert plant.time == pytest.approx(0.3, abs=1e-15)
    assert plant.q[2] == pytest.approx(2.0 - 0.5 * G * 0.3**2, abs=1e-9)
    assert not plant.contact.any() and np.all(plant.grf == 0.0)


def test_static_stand_weight_and_penetration():
    plant = QuadrupedPlant(MECH)
    hold_stand(plant, 3.0)
    fz = []
    pen = []
    for _ in range(500):  # average over the last 0.5 s
        hold_stand(plant, 1e-3)
        fz.append(plant.grf[:, 2].sum())
        pen.append(-plant.p_foot[:, 2].mean())
    assert plant.contact.all()
    assert np.mean(fz) == pytest.approx(WEIGHT, rel=0.005)
    # mean penetration over the 4 feet = m g / (4 k_z)
    assert np.mean(pen) == pytest.approx(WEIGHT / (4 * MECH.contact.k_z), rel=0.02)


def test_anchored_horizontal_spring_displacement_is_F_over_k():
    plant = QuadrupedPlant(MECH)
    hold_stand(plant, 1.0)
    anchors0 = plant.anchors.copy()
    force = 40.0  # N, pushes the body along world +x
    plant.set_wrench([force, 0, 0, 0, 0, 0])
    hold_stand(plant, 4.0)  # the body sways slowly on its PD-held legs; let it settle
    disp = plant.p_foot[:, :2] - plant.anchors[:, :2]
    np.testing.assert_array_equal(plant.anchors, anchors0)  # the anchors did not move
    assert plant.grf[:, 0].sum() == pytest.approx(-force, rel=0.005)
    # every foot obeys eq. 2.3 statically: displacement = f_x / k_xy; the four share F
    np.testing.assert_allclose(disp[:, 0], -plant.grf[:, 0] / MECH.contact.k_xy, rtol=1e-3)
    assert disp[:, 0].sum() == pytest.approx(force / MECH.contact.k_xy, rel=0.01)
    assert np.abs(disp[:, 1]).max() < 1e-6


def test_anchor_is_released_on_lift_off_and_stored_at_touchdown():
    q = Q0.copy()
    q[2] += 0.03
    q[0] = 0.1
    dq = np.zeros(18)
    dq[0] = 0.5  # moving forward at touchdown
    plant = QuadrupedPlant(MECH)
    plant.reset(q, dq)
    assert np.isnan(plant.anchors).all()
    while not plant.contact.any():
        plant.step(1e-3)
    a = plant.anchors
    # the stored point is where the path crossed z = 0, within one step of travel of the foot
    assert np.all(np.abs(a[:, 0] - plant.p_foot[:, 0]) < 0.5 * 1e-3 + 1e-9)
    q2 = plant.q.copy()
    q2[2] += 0.1
    plant.reset(q2, np.zeros(18))
    assert np.isnan(plant.anchors).all()


def _drop_energy(h_inner: float) -> float:
    mech = params.replace(MECH, {"contact.d_z": 0.0, "contact.d_xy": 0.0, "joint.damping": 0.0,
                                 "contact.k_xy": 0.0, "integrator.inner_step": h_inner})
    q = np.array(mech.initial.q)
    q[2] += 0.05
    plant = QuadrupedPlant(mech, energy_sensors=True)
    plant.reset(q)
    e0 = plant.energy()["total"]
    dev = 0.0
    for _ in range(300):
        plant.step(1e-3)
        dev = max(dev, abs(plant.energy()["total"] - e0))
    assert plant.contact.any() or plant.q[2] < q[2] - 0.04  # it did hit the ground
    return dev


def test_energy_conserved_in_undamped_drop():
    """0.3 s drop from 5 cm with zero torques, no damping anywhere, frictionless contact.

    The horizontal springs are off here because eqs. 2.3-2.4 are not conservative by design:
    the energy stored in a stretched horizontal spring is dropped with the anchor at lift-off.
    What is left is conservative, so the energy error is the integrator's: RK4 at 1 ms, with the
    vertical force only C0 at touchdown (kink), gives about 0.01 J out of the
    m g 0.05 m = 10.4 J the drop turns over. Bound: 0.5 % of that, and a smaller error at h/2.
    """
    drop = MECH.total_mass * G * 0.05
    dev_1ms = _drop_energy(1e-3)
    dev_half = _drop_energy(5e-4)
    assert dev_1ms < 0.005 * drop
    assert dev_half < dev_1ms


def test_halving_the_inner_step_changes_height_by_less_than_1e4():
    runs = {}
    for h in (1e-3, 5e-4):
        mech = params.replace(MECH, {"integrator.inner_step": h})
        q = np.array(mech.initial.q)
        q[2] += 0.02
        plant = QuadrupedPlant(mech)
        plant.reset(q)
        runs[h] = np.array(hold_stand(plant, 2.0, q_ref=q))
    assert np.max(np.abs(runs[1e-3] - runs[5e-4])) < 1e-4


def test_time_grid_has_no_drift_and_bad_steps_are_refused():
    plant = QuadrupedPlant(MECH)
    for _ in range(1000):
        plant.step(1e-3)
    assert plant.time == 1.0  # exactly t0 + n h
    with pytest.raises(PlantError, match=r"h = 0.0015 s is not an integer multiple of the "
                                         r"plant's inner step 0.001 s"):
        plant.step(1.5e-3)
    with pytest.raises(PlantError, match=r"h = -0.001 s: expected a finite number > 0"):
        plant.step(-1e-3)
    plant.step(2e-3)  # a multiple is fine
    assert plant.time == pytest.approx(1.002, abs=1e-15)


def test_divergence_is_reported_with_time_and_then_refused():
    plant = QuadrupedPlant(MECH)
    plant.set_torques(np.full(12, 1e9))
    with pytest.raises(PlantDivergedError, match=r"diverged at t = 0\.0\d+ s"):
        for _ in range(100):
            plant.step(1e-3)
    with pytest.raises(PlantError, match=r"plant failed earlier"):
        plant.step(1e-3)


def test_state_save_restore_is_bit_identical():
    plant = QuadrupedPlant(MECH)
    torques = np.sin(np.arange(12.0))
    hold_stand(plant, 0.2)
    state = plant.get_state()
    a = []
    for _ in range(100):
        plant.set_torques(torques)
        plant.step(1e-3)
        a.append(plant.q)
    plant.set_state(state)
    for i in range(100):
        plant.set_torques(torques)
        plant.step(1e-3)
        np.testing.assert_array_equal(plant.q, a[i])


def test_runs_are_deterministic():
    def run():
        plant = QuadrupedPlant(MECH)
        return np.array(hold_stand(plant, 0.5))

    np.testing.assert_array_equal(run(), run())


def test_rk4_ends_its_last_step_exactly_at_the_requested_time():
    """Free fall (no contact, no torque) is a parabola, which RK4 integrates exactly: a partial
    inner step of 0.3 ms lands on z0 - g t^2 / 2 (what the touchdown split relies on)."""
    mech = load_mech()
    q0 = np.array(mech.initial.q)
    q0[2] = 2.0
    plant = QuadrupedPlant(mech)
    plant.reset(q0)
    g = mech.environment.gravity
    for t in (3e-4, 1e-3):
        plant._solve_to(t)
        assert plant._qt[2] - 2.0 == pytest.approx(-0.5 * g * t * t, rel=1e-9, abs=1e-15)


def test_an_inner_step_with_a_touchdown_is_split_at_the_crossing():
    """A 1 cm drop: the step in which the first feet reach the ground is integrated in two
    parts, split just after the free-fall crossing time of the lowest foot (where the
    attempted step's straight path crossed z = 0, see
    plant.quadruped.contact.touchdown_fraction)."""
    mech = params.replace(load_mech(), {"integrator.split_touchdown": True})
    h = 1e-3
    q0 = np.array(mech.initial.q)
    q0[2] += 0.01
    plant = QuadrupedPlant(mech)
    plant.reset(q0)
    z_foot = float(plant.p_foot[:, 2].min())
    assert 0.005 < z_foot < 0.011
    t_cross = (2.0 * z_foot / mech.environment.gravity) ** 0.5
    ends: list[float] = []
    solve = plant._solve_to

    def recording(t: float) -> None:
        ends.append(t)
        solve(t)

    plant._solve_to = recording
    k = 0
    while not plant.contact.any():
        ends.clear()
        plant.step(h)
        k += 1
        assert k < 100
    t0 = (k - 1) * h
    assert t0 < t_cross <= t0 + h
    assert len(ends) == 3 and ends[0] == ends[2] == pytest.approx(t0 + h)  # tried, then 2 parts
    assert t_cross < ends[1] < t_cross + 0.1 * h  # just after the crossing, inside the step
    assert plant.anchors[plant.contact].shape[0] >= 1  # the touchdown point is stored


def test_a_huge_step_is_refused_not_a_call_that_never_returns():
    from quadcosim.plant.quadruped.params import load_mech
    from quadcosim.plant.tree_plant import MAX_INNER_STEPS, PlantError

    plant = QuadrupedPlant(load_mech())
    with pytest.raises(PlantError, match=r"h = 1e\+300 s is 1e\+303 inner steps of 0.001 s; a "
                                         r"step may hold at most 1e\+07"):
        plant.step(1e300)
    assert MAX_INNER_STEPS * plant.inner_step >= 1e4  # 10,000 s in one call still allowed
    plant.step(1e-3)
    assert plant.time == 1e-3
