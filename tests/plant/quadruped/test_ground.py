"""The ground model (plant.quadruped.ground, contact.foot_force) on the real Exudyn plant core:
terrain geometry, Coulomb friction on the anchor springs, the nonlinear law 2.1, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadcosim.plant.quadruped import contact as kc
from quadcosim.plant.quadruped.ground import ground_vector
from quadcosim.plant.quadruped.model import QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

MECH = load_mech()
G = MECH.environment.gravity
Q0 = np.array(MECH.initial.q)
CONTACT = np.array([MECH.contact.k_z, MECH.contact.d_z, MECH.contact.k_xy, MECH.contact.d_xy])
#: joint PD that makes the robot a rigid block on its four feet (N m/rad, N m s/rad)
K_BLOCK, D_BLOCK = 300.0, 5.0


def mech(**ground):
    return params.replace(MECH, {f"ground.{k}": v for k, v in ground.items()})


def on_plane(slope: float, mu: float, **extra) -> tuple[QuadrupedPlant, np.ndarray]:
    """The plant on a whole plane rising along +x at ``slope``, body parallel to it, legs
    vertical, the lowest foot just touching; returns it and the joint pose to hold."""
    plant = QuadrupedPlant(mech(terrain="slope", slope=slope, slope_start=-1e3, mu=mu, **extra),
                           energy_sensors=True)
    q = Q0.copy()
    q[4] = -slope  # pitch: nose up along the uphill +x
    q[7::3] += slope  # HFE: legs vertical in the world
    plant.reset(q, np.zeros(18))
    q[2] -= plant.foot_gap.min()
    plant.reset(q, np.zeros(18))
    return plant, q[6:].copy()


def hold(plant: QuadrupedPlant, pose: np.ndarray, steps: int, each=None, h: float = 1e-3) -> None:
    for _ in range(steps):
        plant.set_torques(K_BLOCK * (pose - plant.q[6:]) - D_BLOCK * plant.dq[6:])
        plant.step(h)
        if each is not None:
            each()


# ------------------------------------------------------------------------------ flat = thesis
def thesis_force(p, v, anchor, anchored):
    """Eqs. 2.3-2.6 as the plant had them before the ground model, written out again."""
    k_z, d_z, k_xy, d_xy = CONTACT
    if not p[2] <= 0.0:
        return 0.0, 0.0, 0.0
    fz = max(0.0, -k_z * p[2] - d_z * v[2])
    dx = p[0] - anchor[0] if anchored else 0.0
    dy = p[1] - anchor[1] if anchored else 0.0
    return -k_xy * dx - d_xy * v[0], -k_xy * dy - d_xy * v[1], fz


def test_default_ground_is_the_thesis_law_bit_for_bit():
    gv = ground_vector(MECH.ground)
    rng = np.random.default_rng(3)
    f, vs = np.zeros(3), np.zeros(3)
    for k in range(2000):
        p = rng.uniform(-0.01, 0.01, 3)
        v = rng.uniform(-1, 1, 3) if k % 3 else np.zeros(3)
        anchor = np.append(p[:2] if k % 5 == 0 else rng.uniform(-0.01, 0.01, 2), 0.0)
        anchored = bool(k % 2)
        g, slipping = kc.foot_force(gv, CONTACT, p, v, anchor, anchored, f, vs)
        expected = np.array(thesis_force(p, v, anchor, anchored))
        assert f.tobytes() == expected.tobytes(), (p, v, anchor, anchored, f, expected)
        assert g == p[2] and not slipping


# ------------------------------------------------------------------------------ terrain
def test_slope_steps_and_heightmap_heights_and_normals(tmp_path, monkeypatch):
    gv = ground_vector(mech(terrain="slope", slope=0.2, heading=math.pi / 2,
                            slope_start=0.5).ground)
    h, nx, ny, nz = kc.terrain(gv, 3.0, 1.5)  # 1.0 m up the slope along +y
    assert h == pytest.approx(1.5 * math.tan(0.2), rel=1e-12)
    np.testing.assert_allclose((nx, ny, nz), (0.0, -math.sin(0.2), math.cos(0.2)), atol=1e-12)
    assert kc.terrain(gv, 0.0, 0.0)[:4] == pytest.approx((0.5 * math.tan(0.2), 0, 0, 1))

    edges = [1.0, 2.5, 0, 0, 0, 0, 0, 0]
    heights = [0.03, 0.0, 0, 0, 0, 0, 0, 0]
    gv = ground_vector(mech(terrain="steps", step_count=2, step_edges=edges,
                            step_heights=heights, step_ramp=0.01).ground)
    for x, z in ((0.9, 0.0), (1.2, 0.03), (2.4, 0.03), (2.6, 0.0), (1.0, 0.015)):
        assert kc.terrain(gv, x, 0.3)[0] == pytest.approx(z, abs=1e-15)
    _, nx, _, nz = kc.terrain(gv, 1.0, 0.0)  # on the riser: the normal faces back (-x)
    assert nx == pytest.approx(-3.0 / math.hypot(1.0, 3.0)) and nz > 0

    grid = np.array([[0.0, 0.1, 0.2], [0.0, 0.1, 0.2]])  # rises 0.1 m per 0.5 m along x
    np.savetxt(tmp_path / "ramp.csv", grid, delimiter=",")
    monkeypatch.chdir(tmp_path)
    gv = ground_vector(mech(terrain="heightmap", heightmap_file="ramp.csv",
                            heightmap_origin=[0.0, 0.0], heightmap_spacing=0.5).ground)
    h, nx, ny, nz = kc.terrain(gv, 0.75, 0.25)
    assert h == pytest.approx(0.15)
    np.testing.assert_allclose((nx, ny, nz), np.array([-0.2, 0.0, 1.0]) / math.hypot(1, 0.2))
    assert kc.terrain(gv, 5.0, 5.0)[:4] == pytest.approx((0.2, 0, 0, 1))  # beyond: edge value


def test_a_foot_stubbing_a_step_riser_is_pushed_back():
    gv = ground_vector(mech(terrain="steps", step_count=1, step_edges=[1.0] + [0] * 7,
                            step_heights=[0.03] + [0] * 7).ground)
    f, vs = np.zeros(3), np.zeros(3)
    g, _ = kc.foot_force(gv, CONTACT, np.array([1.0, 0.0, 0.01]), np.array([0.5, 0, 0]),
                         np.zeros(3), False, f, vs)
    assert g < 0.0 and f[0] < -100.0  # N, against the swing into the riser


# ------------------------------------------------------------------------------ friction
@pytest.mark.parametrize("slope, mu", [(0.3, 0.2), (0.2, 0.0), (0.3, 0.4), (0.2, 0.25)])
def test_block_on_a_slope_slides_iff_tan_exceeds_mu_at_g_sin_minus_mu_cos(slope, mu):
    plant, pose = on_plane(slope, mu)
    hold(plant, pose, 300)  # the touchdown transient
    t, s, feet = [], [], []
    hold(plant, pose, 700, lambda: (t.append(plant.time), s.append(plant.q[0] / math.cos(slope)),
                                    feet.append(plant.p_foot[:, 0].copy())))
    t, s, feet = np.array(t), np.array(s), np.array(feet)
    if math.tan(slope) > mu:
        accel = 2.0 * np.polyfit(t, s, 2)[0]  # along the slope, uphill positive
        assert accel == pytest.approx(-G * (math.sin(slope) - mu * math.cos(slope)), rel=0.01)
        assert plant.slipping.all()
    else:
        assert np.abs(feet - feet[0]).max() < 2e-4  # m: the feet stick
        assert not plant.slipping.any()


def test_energy_lost_in_a_slip_is_mu_fn_times_the_slip_distance():
    mu = 0.2
    plant, pose = on_plane(0.3, mu)
    hold(plant, pose, 300)
    _, n = plant.terrain(0.0, 0.0)

    def power():
        speed = np.linalg.norm(plant.v_slip, axis=1)
        return mu * float(np.sum((plant.grf @ n) * speed)), speed

    e0 = plant.energy()["total"]
    acc = {"work": 0.0, "slip": np.zeros(4), "last": power()}

    def integrate():
        now = power()
        acc["work"] += 0.5e-3 * (acc["last"][0] + now[0])
        acc["slip"] += 0.5e-3 * (acc["last"][1] + now[1])
        acc["last"] = now

    hold(plant, pose, 700, integrate)
    lost = e0 - plant.energy()["total"]
    assert acc["slip"].min() > 0.4  # m: every foot slid
    assert lost == pytest.approx(acc["work"], rel=0.005)


def test_infinite_mu_never_slips():
    plant, pose = on_plane(0.3, math.inf)
    hold(plant, pose, 300)
    x = plant.p_foot[:, 0].copy()
    hold(plant, pose, 500)
    assert np.abs(plant.p_foot[:, 0] - x).max() < 2e-4
    assert not plant.slipping.any()


# ------------------------------------------------------------------------------ law 2.1
def test_nonlinear_law_force_is_continuous_at_impact_and_never_pulls():
    nonlinear = ground_vector(mech(law="nonlinear").ground)
    linear = ground_vector(MECH.ground)
    f, vs = np.zeros(3), np.zeros(3)
    v = np.array([0.0, 0.0, -0.5])
    for z in (1e-9, -1e-9):
        kc.foot_force(linear, CONTACT, np.array([0, 0, z]), v, np.zeros(3), False, f, vs)
        jump = f[2]
        kc.foot_force(nonlinear, CONTACT, np.array([0, 0, z]), v, np.zeros(3), False, f, vs)
        assert f[2] < 1e-6  # N, eq. 2.1 at 1 nm below the surface (eq. 2.5: 150 N)
    assert jump == pytest.approx(MECH.contact.d_z * 0.5, rel=1e-3)  # eq. 2.5 jumps by d_z v
    kc.foot_force(nonlinear, CONTACT, np.array([0, 0, -1e-3]), np.array([0, 0, 5.0]),
                  np.zeros(3), False, f, vs)
    assert f[2] == 0.0  # pulled out fast: clipped, no sticking


def drop(law: str) -> np.ndarray:
    """Total vertical ground force per 0.1 ms step of the robot dropped 1 cm (PD-held legs)."""
    plant = QuadrupedPlant(params.replace(mech(law=law), {"integrator.inner_step": 1e-4}))
    q = Q0.copy()
    q[2] += 0.01
    plant.reset(q, np.zeros(18))
    out = []
    hold(plant, Q0[6:], 600, lambda: out.append(plant.grf[:, 2].sum()), h=1e-4)
    return np.array(out)


def test_nonlinear_law_ramps_the_touchdown_force_where_eq_2_5_jumps():
    lin, non = drop("linear"), drop("nonlinear")
    first_lin, first_non = np.argmax(lin > 0), np.argmax(non > 0)
    assert lin[first_lin] > 4 * 0.5 * MECH.contact.d_z * 0.4  # N: eq. 2.5's jump, d_z v per foot
    assert non[first_non] < 0.02 * lin[first_lin]
    assert np.abs(np.diff(non)).max() < 0.2 * np.abs(np.diff(lin)).max()
    assert non.max() == pytest.approx(lin.max(), rel=0.5)  # the same impact, spread out


def test_nonlinear_law_static_sink_is_about_1_mm():
    plant = QuadrupedPlant(mech(law="nonlinear"))
    hold(plant, Q0[6:], 1500)
    sink = -plant.foot_gap
    g = MECH.ground
    expected = (MECH.total_mass * G / 4 / g.k_n) ** (1 / g.n)
    assert expected == pytest.approx(1.07e-3, rel=0.01)
    np.testing.assert_allclose(sink, expected, rtol=0.1)


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("overrides, words", [
    ({"ground.terrain": "ice"}, "expected one of"),
    ({"ground.step_count": 2, "ground.step_edges[1]": 2.0, "ground.step_edges[2]": 1.0},
     "must increase"),
    ({"ground.step_count": 9}, "at most 8"),
    ({"ground.slope": 1.4}, "|slope| < 1.2"),
    ({"ground.mu": -0.1}, ">= 0 or inf"),
    ({"ground.terrain": "heightmap"}, "needs ground.heightmap_file"),
])
def test_bad_ground_parameters_are_refused_with_the_key(overrides, words):
    with pytest.raises(params.ParameterError, match="ground") as exc:
        params.replace(MECH, overrides, source="test")
    assert words in str(exc.value)


def test_missing_or_malformed_heightmap_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(params.ParameterError, match=r"nowhere\.csv.*not found"):
        QuadrupedPlant(mech(terrain="heightmap", heightmap_file="nowhere.csv"))
    (tmp_path / "bad.csv").write_text("0,1\n0,x\n")
    with pytest.raises(params.ParameterError, match="not a CSV of numbers"):
        QuadrupedPlant(mech(terrain="heightmap", heightmap_file="bad.csv"))
