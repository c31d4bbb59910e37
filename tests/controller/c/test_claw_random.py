"""The C laws against the Python cores on random inputs (off the recorded gaits: random
attitudes, joint angles outside the workspace, any contact pattern, every start phase) and in
closed loop with the plant core, sample by sample, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from claw_cases import LAWS
from quadcosim.controller.c import binding
from reference.hopper.core import Hopper
from reference.raibert.core import RaibertController

from quadcosim import params as _params

#: the switches that change which code runs (each combination below is one test)
RAIBERT_VARIANTS = {
    "default": {},
    "terrain": {"terrain.contact_heights": True, "terrain.attitude": True,
                "terrain.friction_cone": True, "extensions.lateral_integral": True},
    "thesis": {"control.gain_set": "optimized", "yaw.enabled": False,
               "energy.reference": "first_touchdown", "energy.mode": "stance",
               "extensions.carry_leg_weight": False, "extensions.rest_length_floor": False,
               "extensions.liftoff_all_feet_lost": False, "guards.min_stance": 0.0},
}


def _random_quadruped_input(rng: np.random.Generator, near: np.ndarray) -> tuple:
    q = near + rng.normal(0.0, 0.15, 18)
    q[2] = near[2] + rng.normal(0.0, 0.05)
    dq = rng.normal(0.0, 1.0, 18)
    dq[6:] *= 5.0
    return q, dq, rng.random(4) < 0.5, rng.normal(0.0, 0.5, 3)


@pytest.mark.parametrize("variant", sorted(RAIBERT_VARIANTS))
def test_raibert_random_samples(variant):
    p = _params.replace(LAWS["raibert"].load(), RAIBERT_VARIANTS[variant])
    rng = np.random.default_rng(7)
    stand = np.array([0.0, 0.0, 0.38, 0, 0, 0] + [0.0, -0.6, 1.2] * 4)
    for trial in range(40):
        py, c = RaibertController(p), binding.RaibertController(p)
        phase = int(rng.integers(0, 4))
        q0, dq0, _, _ = _random_quadruped_input(rng, stand)
        py.reset(0.0, q0, dq0, phase=phase)
        c.reset(0.0, q0, dq0, phase=phase)
        t = 0.0
        for _ in range(25):
            t += float(rng.choice([0.0, 1e-3, 0.05]))
            q, dq, contact, cmd = _random_quadruped_input(rng, stand)
            want = py.step(t, q, dq, contact, cmd)
            got = c.step(t, q, dq, contact, cmd)
            assert np.array_equal(got, want), (trial, t)
            assert c.phase == py.phase and c.stance_time == py.stance_time
            assert np.array_equal(c.virtual_force, py.virtual_force)
            assert np.array_equal(c.joint_targets, py.joint_targets, equal_nan=True)
            assert np.array_equal(c.ik_clamped, py.ik_clamped)
            assert c.energy_error == py.energy_error


def test_hopper_random_samples():
    p = LAWS["hopper"].load()
    rng = np.random.default_rng(11)
    stand = np.array([0.0, 0.42, 0.0, -0.5, 1.0])
    for trial in range(40):
        py, c = Hopper(p), binding.Hopper(p)
        q0 = stand + rng.normal(0.0, 0.1, 5)
        py.reset(0.0, q0, np.zeros(5))
        c.reset(0.0, q0, np.zeros(5))
        t = 0.0
        for _ in range(40):
            t += float(rng.choice([1e-3, 0.02]))
            q = stand + rng.normal(0.0, 0.2, 5)
            dq = rng.normal(0.0, 1.5, 5)
            args = (t, q, dq, [bool(rng.random() < 0.5)], (rng.normal(0, 0.3), 0.45))
            assert np.array_equal(c.step(*args), py.step(*args)), (trial, t)
            assert (c.phase, c.stance_time, c.apex, c.thrust, c.apex_bias) == (
                py.phase, py.stance_time, py.apex, py.thrust, py.apex_bias)


@pytest.mark.parametrize("variant", ["default", "terrain"])
def test_raibert_closed_loop_with_the_plant_core(variant):
    """1.5 s of trot from the stand: the Python core drives the plant core; the C law sees the
    same inputs and must give the same torques at every sample."""
    from quadcosim.plant.quadruped.model import QuadrupedPlant
    from quadcosim.plant.quadruped.params import load_mech

    p = _params.replace(LAWS["raibert"].load(), RAIBERT_VARIANTS[variant])
    py, c = RaibertController(p), binding.RaibertController(p)
    plant = QuadrupedPlant(load_mech())
    q, dq, contact = plant.q, plant.dq, plant.contact
    py.reset(0.0, q, dq)
    c.reset(0.0, q, dq)
    phases = set()
    for k in range(1500):
        t = k * 1e-3
        cmd = (0.3 if t > 0.5 else 0.0, 0.0, 0.1)
        tau = py.step(t, q, dq, contact, cmd)
        assert np.array_equal(c.step(t, q, dq, contact, cmd), tau), t
        phases.add(c.phase)
        q, dq, contact = plant.q, plant.dq, plant.contact
        plant.set_torques(tau)
        plant.step(1e-3)
    assert phases == {0, 1, 2, 3}
