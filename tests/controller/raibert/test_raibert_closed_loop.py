"""The C laws (through the binding) against the plant core, stepped at 1 ms with a one-sample
input delay.

No FMI here: this checks the controllers' behaviour, the FMU round trip is tested elsewhere.
"""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.controller.c.binding import RaibertController, StandPD
from quadcosim.controller.params import load_raibert, load_standpd
from quadcosim.plant.quadruped.model import QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

H = 1e-3  # s, communication step = controller sample period
N_PHASES = len(RaibertController.PHASE_NAMES)


def simulate(ctrl, duration: float, command=lambda t: (0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    """Master loop: the controller sees the plant outputs of the previous step."""
    plant = QuadrupedPlant(load_mech())
    q, dq, contact = plant.q, plant.dq, plant.contact
    ctrl.reset(0.0, q, dq)
    log: dict[str, list] = {"t": [], "q": [], "dq": [], "phase": []}
    for k in range(round(duration / H)):
        t = k * H
        tau = ctrl.step(t, q, dq, contact, command(t))
        q, dq, contact = plant.q, plant.dq, plant.contact  # one-sample delay
        plant.set_torques(tau)
        plant.step(H)
        log["t"].append(t)
        log["q"].append(plant.q)
        log["dq"].append(plant.dq)
        log["phase"].append(getattr(ctrl, "phase", -1))
    return {k: np.array(v) for k, v in log.items()}


def phase_changes(run):
    i = np.flatnonzero(np.diff(run["phase"])) + 1
    return run["t"][i], run["phase"][i]


def test_trots_in_place_with_both_pairs_alternating():
    run = simulate(RaibertController(load_raibert()), 4.0)
    q = run["q"]
    assert q[:, 2].min() > 0.33  # body never below 0.33 m
    assert np.abs(q[:, 3:5]).max() < 0.02  # roll, pitch within 1.1 degrees
    assert np.abs(q[run["t"] > 1.0, 3:5]).max() < 0.008  # and within 0.5 degrees after 1 s
    t, seq = phase_changes(run)
    assert np.all(np.diff(seq) % N_PHASES == 1)  # 0 -> 1 -> 2 -> 3 -> 0, no skipped phase
    durations = np.diff(t)
    stance = durations[seq[:-1] % 2 == 0][2:]  # the first cycle starts from standing
    flight = durations[seq[:-1] % 2 == 1][2:]
    assert stance == pytest.approx(0.182, abs=0.003)
    assert flight[2:] == pytest.approx(0.130, abs=0.003)
    stride = np.diff(t[seq == 0])
    assert stride[1:] == pytest.approx(0.624, abs=0.005)
    assert np.abs(q[-1, :2]).max() < 0.06  # stays near where it started (0.043 m)


@pytest.mark.slow
def test_follows_speed_and_yaw_commands():
    run = simulate(RaibertController(load_raibert()), 6.0,
                   command=lambda t: (0.2, 0.0, 0.3) if t >= 1.0 else (0.0, 0.0, 0.0))
    late = run["t"] > 3.0
    assert run["dq"][late, 0].mean() == pytest.approx(0.2 * np.cos(0.3), abs=0.02)
    assert run["q"][-1, 5] == pytest.approx(0.3, abs=0.02)


@pytest.mark.slow
def test_without_yaw_control_the_yaw_drifts_but_the_trot_holds():
    p = params.replace(load_raibert(), {"yaw.enabled": False})
    run = simulate(RaibertController(p), 4.0, command=lambda t: (0.0, 0.0, 0.3))
    assert run["q"][:, 2].min() > 0.3
    assert abs(run["q"][-1, 5]) < 0.1  # the command is ignored


def test_standpd_holds_the_stand():
    run = simulate(StandPD(load_standpd()), 3.0)
    q = run["q"]
    assert q[:, 2].min() > 0.36
    assert q[-1, 2] == pytest.approx(0.3715, abs=0.002)  # sags ~9 mm under 21.3 kg
    assert np.abs(q[:, 3:5]).max() < 0.01
    assert np.abs(run["dq"][-100:]).max() < 0.03  # a lightly damped fore-aft sway dies out
