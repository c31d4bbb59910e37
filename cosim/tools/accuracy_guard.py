"""The accuracy guard of ``quadcosim bench``: the plant at its default inner step against a
reference with a GUARD_REFINEMENT x finer one, both closed loops (plant and controller cores)
side by side, body height compared over GUARD_TIME (:func:`accuracy_guard`); and the same with
the touchdown split and the contact law switched (:func:`guard_report`). The plant package is
imported inside the functions, as in :mod:`cosim.tools.bench` (see there why)."""

from __future__ import annotations

import copy

import numpy as np
from quadcosim.cosim.tools.bench import (
    JOBS,
    TROT_COMMAND,
    load_mech,
    make_controller,
    make_plant,
)

#: the accuracy guard: max body-height deviation allowed over GUARD_TIME against the reference
GUARD_TOLERANCE = 1e-4  # m
GUARD_TIME = 2.0  # s
GUARD_REFINEMENT = 20  # reference inner step = default inner step / GUARD_REFINEMENT
#: drop height of the guard's drop-and-stand above the nominal stand (m)
GUARD_DROP = 0.02


def _guard_start(job: str, inner: float, overrides: dict | None = None):
    """Plant and controller cores at the start of a guard run with inner step ``inner`` (and
    plant parameter ``overrides``): ``stand`` drops the robot from GUARD_DROP above its
    standing height, ``trot`` trots in place from the nominal state."""
    mech = load_mech({**(overrides or {}), "integrator.inner_step": inner})
    q0 = np.array(mech.initial.q)
    if job == "stand":
        q0[2] += GUARD_DROP
    plant = make_plant(mech)
    plant.reset(q0)
    ctrl = make_controller(job)
    ctrl.reset(0.0, q0, np.zeros(18))
    return plant, ctrl


def accuracy_guard(h: float = 1e-3, jobs: tuple[str, ...] | list[str] = JOBS,
                   overrides: dict | None = None) -> dict:
    """Body height over GUARD_TIME against a GUARD_REFINEMENT x finer inner step (m).

    The two closed loops (plant and controller cores) run side by side. The sampled state
    machine of the trot switches phase at a sample instant, when a knee angle or foot height
    has crossed its threshold; when one is within the integration error (1e-5 m) of it at a
    sample, the two runs switch one sample (1 ms) apart, and left alone they would go on as
    two different trots whose difference (mm) measures the controller's event timing, not the
    integrator. So at every sample where the controllers' phases differ, the reference is put
    back onto the nominal run (plant state, controller state, held torque) and the comparison
    goes on: ``max_height_deviation_m`` covers the whole GUARD_TIME and decides ``passed``;
    ``resyncs`` says how often that happened, ``first_resync_s`` when first (``None``: never,
    as standing) and ``first_window_max_deviation_m`` the deviation before it. ``overrides``
    (plant parameters, e.g. ``{"integrator.split_touchdown": True}``) apply to both runs.
    """
    h_in = load_mech().integrator.inner_step
    out: dict[str, dict] = {}
    for job in jobs:
        (plant, ctrl), (ref, ref_ctrl) = (_guard_start(job, h_in, overrides),
                                           _guard_start(job, h_in / GUARD_REFINEMENT, overrides))
        torque, ref_torque = np.zeros(12), np.zeros(12)
        dev, resyncs, first = 0.0, [], None
        for k in range(round(GUARD_TIME / h)):
            t = k * h
            q, dq, c = plant.q, plant.dq, plant.contact
            plant.set_torques(torque)
            plant.step(h)
            torque = ctrl.step(t, q, dq, c, TROT_COMMAND)
            q, dq, c = ref.q, ref.dq, ref.contact
            ref.set_torques(ref_torque)
            ref.step(h)
            ref_torque = ref_ctrl.step(t, q, dq, c, TROT_COMMAND)
            dev = max(dev, abs(plant.q[2] - ref.q[2]))
            if getattr(ctrl, "phase", 0) != getattr(ref_ctrl, "phase", 0):
                if not resyncs:
                    first = dev
                resyncs.append(t)
                ref.set_state(plant.get_state())
                ref_ctrl = copy.deepcopy(ctrl)
                ref_torque = torque.copy()
        out[job] = {"inner_step": h_in, "reference_inner_step": h_in / GUARD_REFINEMENT,
                    "compared_s": GUARD_TIME, "max_height_deviation_m": float(dev),
                    "resyncs": len(resyncs),
                    "first_resync_s": resyncs[0] if resyncs else None,
                    "first_window_max_deviation_m": float(dev if first is None else first),
                    "tolerance_m": GUARD_TOLERANCE, "passed": bool(dev < GUARD_TOLERANCE)}
    return out


def guard_report(h: float = 1e-3, jobs: tuple[str, ...] | list[str] = JOBS
                 ) -> tuple[dict[str, dict], dict[str, dict]]:
    """The accuracy guard of each job with the default plant, again with
    ``integrator.split_touchdown`` the other way round (what the touchdown split buys), and
    with the nonlinear contact law 2.1 (``ground.law``) split and not split.

    Returns the default plant's guards by job (they decide the exit status of ``quadcosim
    bench``) and every set as report entries, e.g. ``"accuracy guard (trot)"`` and
    ``"accuracy guard (trot, integrator.split_touchdown = false)"``.
    """
    guards = accuracy_guard(h, jobs)
    entries = {f"accuracy guard ({job})": g for job, g in guards.items()}
    other = not load_mech().integrator.split_touchdown
    variants = [{"integrator.split_touchdown": other}]
    if load_mech().ground.law != "nonlinear":
        variants += [{"ground.law": "nonlinear", "integrator.split_touchdown": split}
                     for split in (True, False)]
    for overrides in variants:
        words = ", ".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}"
                          for k, v in overrides.items())
        entries.update({f"accuracy guard ({job}, {words})": g
                        for job, g in accuracy_guard(h, jobs, overrides).items()})
    return guards, entries
