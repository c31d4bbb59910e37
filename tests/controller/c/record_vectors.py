"""Record test vectors for the C control laws from the Python cores (run once, committed).

    .venv/bin/python tests/controller/c/record_vectors.py            # every recording
    .venv/bin/python tests/controller/c/record_vectors.py push hop    # some of them

Each recording is a closed loop of a Python controller core with its plant core (``plant/``),
in-process at 1 ms with the one-sample delay of a Jacobi master (as ``cosim/tools/bench.py``'s
core variant and ``tests/controller/raibert/test_raibert_closed_loop.py``). The recordings in
``data/`` were made at commits 1c9ac05, 140c266 and 4e675bf with the cores then in
``controller/*/core.py``; those cores are now the test-only reference
``tests/controller/reference/`` (the same code), so this script records the same again.
Inside a short window around the event the recording is about, every call of ``core.step`` is
logged: time, q, dq, contact and command in; torques and every diagnostic output out (those of
the controller FMU: ``phase``, ``stance_time``, ...). The core's own state just before the
window's first sample is
saved by name (:func:`core_state`, the names of the C law's state-field table), so that the
test can start the C law there.

Files: ``data/<name>.npz`` (``numpy.savez_compressed``, float64/int32/unicode only, read with
``allow_pickle=False``): ``t`` (n,), ``q``/``dq`` (n, n_q), ``contact`` (n, n_contact) int32,
``command`` (n, n_command), ``torque`` (n, n_torque), ``diag`` (n, n_diag), ``diag_names``,
``state_names``/``state_values`` (the core at the window start), ``param_names``/
``param_values`` (the controller parameter overrides, as JSON texts), ``law``, ``about``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
for _path in (ROOT, ROOT / "tests" / "controller"):  # run as a script from anywhere; the
    if str(_path) not in sys.path:                    # reference as ``reference``
        sys.path.insert(0, str(_path))

from quadcosim import params  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"
H = 1e-3  # s: communication step = controller sample period
#: the terrain switches of params/raibert.toml turned on (the terrain scenarios' start values)
TERRAIN_ON = {"terrain.contact_heights": True, "terrain.attitude": True,
              "terrain.friction_cone": True}


@dataclass(frozen=True)
class Recording:
    """One closed loop and the window of it that is saved."""

    law: str  # "raibert", "standpd", "hopper"
    about: str
    start: float  # s: window start (a sample time)
    duration: float  # s
    controller: dict[str, Any] = field(default_factory=dict)  # parameter overrides
    plant: dict[str, Any] = field(default_factory=dict)  # plant parameter overrides
    command: Callable[[float], tuple[float, ...]] = lambda t: (0.0, 0.0, 0.0)
    wrench: Callable[[float], tuple[float, ...]] | None = None  # body force, world (N)


def _ramp(t: float, start: float, end: float, value: float) -> float:
    """The scenarios' linear command ramp from 0 to ``value`` over [start, end] (s)."""
    return value * min(1.0, max(0.0, (t - start) / (end - start)))


RECORDINGS: dict[str, Recording] = {
    "trot-in-place": Recording(
        "raibert", "trot in place from the reset (params/scenarios/trot-in-place.toml): the "
        "first stance, lift-off, flight, touchdown", 0.0, 0.3),
    "push": Recording(
        "raibert", "lateral push of 50 N on the body from 5.0 to 5.1 s (params/scenarios/"
        "push.toml)", 5.0, 0.25,
        wrench=lambda t: (0.0, 50.0, 0.0) if 5.0 <= t < 5.1 else (0.0, 0.0, 0.0)),
    "forward-1.0": Recording(
        "raibert", "trot at 1.0 m/s after the ramp of params/scenarios/forward-1.0.toml",
        6.0, 0.25, command=lambda t: (_ramp(t, 2.0, 4.0, 1.0), 0.0, 0.0)),
    "yaw-turn": Recording(
        "raibert", "yaw_des 0 -> 30 deg at 5 s, in place (params/scenarios/yaw-turn.toml)",
        5.0, 0.25, command=lambda t: (0.0, 0.0, 0.5235987755982988 if t >= 5.0 else 0.0)),
    "terrain-step": Recording(
        "raibert", "0.3 m/s onto the 3 cm step at x = 1.0 m with the terrain switches on "
        "(params/scenarios/terrain-step.toml): touchdowns on the step tilt the plane",
        4.65, 0.25, controller=TERRAIN_ON,
        plant={"ground.terrain": "steps", "ground.step_count": 2,
               "ground.step_edges[1]": 1.0, "ground.step_heights[1]": 0.03,
               "ground.step_edges[2]": 2.5, "ground.step_heights[2]": 0.0},
        command=lambda t: (_ramp(t, 1.0, 2.0, 0.3), 0.0, 0.0)),
    "empirical": Recording(
        "raibert", "trot in place with the thesis gain set of table 4.1 (control.gain_set = "
        "empirical), yaw control off", 1.0, 0.15,
        controller={"control.gain_set": "empirical", "yaw.enabled": False}),
    "standpd": Recording(
        "standpd", "StandPD holding the stand after a 2 cm drop", 0.0, 0.1,
        plant={"initial.q[3]": 0.40}),
    "hop": Recording(
        "hopper", "planar hopper at 0.3 m/s, apex 0.45 m (params/scenarios/hop-forward.toml): "
        "flight, touchdown, compression, thrust, lift-off", 2.0, 0.35,
        plant={"initial.q[2]": 0.45}, command=lambda t: (0.3, 0.45)),
}


# --- the Python cores' state, by the names of the C laws' state-field tables ------------------


def _flat(name: str, values: Any) -> dict[str, float]:
    return {f"{name}[{i + 1}]": float(v) for i, v in enumerate(np.ravel(np.asarray(values,
                                                                                     float)))}


def core_state(law: str, c: Any) -> dict[str, float]:
    """The state of Python core ``c`` as ``{C state field name: value}``."""
    if law == "standpd":
        return {"t_prev": c._t_prev, "ready": 1.0}
    if law == "raibert":
        out = {"phase": c.phase, "stance_time": c.stance_time, "energy_error": c.energy_error,
               "t_prev": c._t_prev, "ready": 1.0,
               "has_energy_ref": float(c._energy_ref is not None),
               "energy_ref": c._energy_ref if c._energy_ref is not None else 0.0,
               "r0": c._r0, "e_touchdown": c._e_touchdown, "t_touchdown": c._t_touchdown,
               "measure_stance": float(c._measure_stance), "climb_energy": c._climb_energy,
               "step_period": c._step_period, "beta": c._beta}
        for name, v in (("integral", c._integral), ("touched", c._touched),
                        ("contact_points", c._contact_points), ("had_contact", c._had_contact),
                        ("plane", c._plane), ("virtual_force", c._virtual_force),
                        ("leg_forces", c._leg_forces), ("joint_targets", c._joint_targets),
                        ("ik_clamped", c._ik_clamped), ("com", c._com), ("v_com", c._v_com)):
            out.update(_flat(name, v))
        return {k: float(v) for k, v in out.items()}
    if law == "hopper":
        out = {"phase": c.phase, "stance_time": c.stance_time, "apex": c.apex,
               "thrust": c.thrust, "t_prev": c._t_prev, "t_event": c._t_event, "bias": c._bias,
               "integral": c._integral, "offset": c._offset, "z_max": c._z_max, "r0": c._r0,
               "has_apex_com": float(c._apex_com is not None),
               "apex_com": c._apex_com if c._apex_com is not None else 0.0,
               "after_liftoff": float(c._after_liftoff), "ready": 1.0}
        return {k: float(v) for k, v in out.items()}
    raise ValueError(law)


def diagnostics(law: str, c: Any) -> list[float]:
    """The FMU's diagnostic outputs of core ``c`` (``DIAGNOSTICS`` of its FMU module)."""
    if law == "raibert":
        return [float(c.phase), c.stance_time, *map(float, c.virtual_force)]
    if law == "hopper":
        return [float(c.phase), c.stance_time, c.apex, c.thrust]
    return []


DIAG_NAMES = {"raibert": ["phase", "stance_time", "F_virtual[1]", "F_virtual[2]",
                          "F_virtual[3]"],
              "hopper": ["phase", "stance_time", "apex", "thrust"], "standpd": []}


# --- the closed loops -------------------------------------------------------------------------


def _setup(rec: Recording) -> tuple[Any, Any]:
    """Plant core and Python controller core of a recording."""
    if rec.law == "hopper":
        from quadcosim.controller.hopper.params import load_hopper
        from quadcosim.plant.leg2d.model import Leg2DPlant
        from quadcosim.plant.leg2d.params import load_leg2d
        from reference.hopper.core import Hopper

        plant = Leg2DPlant(params.replace(load_leg2d(), rec.plant))
        return plant, Hopper(params.replace(load_hopper(), rec.controller))
    from quadcosim.plant.quadruped.model import QuadrupedPlant
    from quadcosim.plant.quadruped.params import load_mech

    plant = QuadrupedPlant(params.replace(load_mech(), rec.plant))
    if rec.law == "standpd":
        from quadcosim.controller.params import load_standpd
        from reference.standpd.core import StandPD

        return plant, StandPD(params.replace(load_standpd(), rec.controller))
    from quadcosim.controller.params import load_raibert
    from reference.raibert.core import RaibertController

    return plant, RaibertController(params.replace(load_raibert(), rec.controller))


def record(name: str) -> dict[str, np.ndarray]:
    """Run recording ``name`` and return its arrays (see the module docstring)."""
    rec = RECORDINGS[name]
    plant, core = _setup(rec)
    k0, n = round(rec.start / H), round(rec.duration / H)
    q, dq, contact = plant.q, plant.dq, plant.contact
    core.reset(0.0, q, dq)
    log: dict[str, list] = {k: [] for k in ("t", "q", "dq", "contact", "command", "torque",
                                            "diag")}
    state: dict[str, float] = {}
    for k in range(k0 + n):
        t = k * H
        cmd = rec.command(t)
        if k == k0:
            state = core_state(rec.law, core)
        inputs = (np.array(q), np.array(dq), np.array(contact, dtype=bool), np.array(cmd))
        tau = core.step(t, q, dq, contact, cmd)
        if k >= k0:
            for key, v in zip(("q", "dq", "contact", "command"), inputs, strict=True):
                log[key].append(v)
            log["t"].append(t)
            log["torque"].append(np.array(tau))
            log["diag"].append(diagnostics(rec.law, core))
        q, dq, contact = plant.q, plant.dq, plant.contact  # one-sample delay
        plant.set_torques(tau)
        if rec.wrench is not None:
            plant.set_wrench(rec.wrench(t), (0.0, 0.0, 0.0))
        plant.step(H)
    nd = len(DIAG_NAMES[rec.law])
    return {
        "law": np.array(rec.law), "about": np.array(rec.about),
        "t": np.array(log["t"]), "q": np.array(log["q"]), "dq": np.array(log["dq"]),
        "contact": np.array(log["contact"], dtype=np.int32),
        "command": np.array(log["command"]), "torque": np.array(log["torque"]),
        "diag": np.array(log["diag"], dtype=float).reshape(n, nd),
        "diag_names": np.array(DIAG_NAMES[rec.law], dtype=str),
        "state_names": np.array(list(state), dtype=str),
        "state_values": np.array(list(state.values()), dtype=float),
        "param_names": np.array(list(rec.controller), dtype=str),
        "param_values": np.array([json.dumps(v) for v in rec.controller.values()], dtype=str),
    }


def main(names: list[str]) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    for name in names or list(RECORDINGS):
        arrays = record(name)
        path = DATA / f"{name}.npz"
        np.savez_compressed(path, **arrays)
        phases = (sorted(set(arrays["diag"][:, 0].astype(int).tolist()))
                  if arrays["diag"].shape[1] else [])
        print(f"{path.relative_to(ROOT)}: {len(arrays['t'])} samples from "
              f"t = {arrays['t'][0]:.3f} s, phases {phases}, {path.stat().st_size} bytes")


if __name__ == "__main__":
    main(sys.argv[1:])
