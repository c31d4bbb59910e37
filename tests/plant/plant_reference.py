"""Recordings of the plants made with their numba kernels, kept to hold the C kernels to them.

The plants' kernels were numba-compiled Python until they became C (``plant/c/``); the C
kernels evaluate every expression in the numba code's order, so the plants must give the same
bits. ``tests/plant/data/numba_reference.json`` holds what the numba kernels gave (recorded
by this script with the numba kernels, commit a3361e7; they were replaced in 5f2302e), as
digests of float64 bytes at three levels:

* ``kernels``: every kernel of :mod:`plant.quadruped.contact` and :mod:`plant.leg2d.contact`
  at random states (Python's ``random.Random`` with fixed seeds: its stream is stable across
  Python versions) on every kind of ground: a short sha256 of all outputs and return values of
  :data:`KERNEL_CASES` cases per kernel and ground;
* ``cores``: the plant cores (:class:`plant.quadruped.model.QuadrupedPlant`,
  :class:`plant.leg2d.model.Leg2DPlant`) stepped directly under a fixed joint PD law towards
  piecewise-linear targets (no controller, no FMU, no libm in the law): drops, steps, pushes and
  a kick on every kind of ground; one sha256 of every output at every step;
* ``runs``: closed-loop runs through the FMUs and the master
  (``quadcosim run ... --format npy``: every output of every unit, bit for bit): the 3 s trot,
  the terrain scenarios, law 2.1, the 2D leg; a short sha256 of each column of
  ``results.npy`` and the last row's ``q`` (``float.hex``) to see how far a run went off.

Record (overwrites the file; only ever with kernels known to be right)::

    .venv/bin/python tests/plant/plant_reference.py record [kernels|cores|runs ...]

Check (what ``test_numba_reference.py`` does; prints every difference)::

    .venv/bin/python tests/plant/plant_reference.py check [kernels|cores|runs ...]

The runs use the FMUs built from this tree into ``build/fmu``; ``--fmu-dir DIR`` builds them
elsewhere, ``--fmu NAME=PATH`` (NAME: plant, leg2d, raibert, hopper) takes a given one.

The runs depend on the controller FMUs too (the Raibert and hopper controllers): a deliberate
change of a controller's numbers needs the ``runs`` part recorded again, with plant kernels
that still match the ``kernels`` and ``cores`` parts.
"""

from __future__ import annotations

import hashlib
import json
import math
import random
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # run as a script
    sys.path.insert(0, str(ROOT))

from quadcosim.plant.leg2d import contact as k2  # noqa: E402
from quadcosim.plant.leg2d.model import Leg2DPlant  # noqa: E402
from quadcosim.plant.leg2d.params import load_leg2d  # noqa: E402
from quadcosim.plant.quadruped import contact as kc  # noqa: E402
from quadcosim.plant.quadruped import ground as gr  # noqa: E402
from quadcosim.plant.quadruped.model import QuadrupedPlant  # noqa: E402
from quadcosim.plant.quadruped.params import load_mech  # noqa: E402
from quadcosim.plant.tree_plant import PlantError  # noqa: E402

from quadcosim import params  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "numba_reference.json"
PARTS = ("kernels", "cores", "runs")
#: hex digits kept of a short sha256 (64 bits: no match by chance)
SHORT = 16

MECH = load_mech()
LEG = load_leg2d()
Q0 = np.array(MECH.initial.q)


def _short(h: hashlib._Hash) -> str:
    return h.hexdigest()[:SHORT]


def _feed(h: hashlib._Hash, *values) -> None:
    """Add arrays (their bytes, C order) and scalars (as float64, bools as 0/1) to a hash."""
    for v in values:
        if isinstance(v, np.ndarray):
            h.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, tuple | list):
            _feed(h, *v)
        else:
            h.update(np.float64(v).tobytes())


# ------------------------------------------------------------------------------ grounds
def grounds() -> dict[str, np.ndarray]:
    """Packed grounds (:func:`plant.quadruped.ground.ground_vector`) of every kind."""
    def g(**kw) -> np.ndarray:
        return gr.ground_vector(params.replace(MECH, {f"ground.{k}": v for k, v in kw.items()},
                                               source="plant_reference").ground)

    edges = [0.25, 0.35, 0.6, 0, 0, 0, 0, 0]
    heights = [0.03, -0.01, 0.02, 0, 0, 0, 0, 0]
    return {
        "flat": g(),
        "flat-mu0.3": g(mu=0.3),
        "flat-mu0": g(mu=0.0),
        "flat-nonlinear-mu0.4": g(law="nonlinear", mu=0.4),
        "slope": g(terrain="slope", slope=0.25, heading=0.4, slope_start=-0.1, mu=0.6),
        "slope-nonlinear": g(terrain="slope", slope=-0.2, heading=-2.0, slope_start=0.05,
                             law="nonlinear", n=1.3),
        "steps": g(terrain="steps", step_count=3, step_edges=edges, step_heights=heights,
                   step_ramp=0.02, heading=0.3, mu=0.5),
        "heightmap": g(terrain="heightmap", heightmap_file="terrain/bumps.csv",
                       heightmap_origin=[-1.6, -1.0], heightmap_spacing=0.1, mu=0.7),
        "heightmap-coarse": g(terrain="heightmap", heightmap_file="terrain/bumps.csv",
                              heightmap_origin=[-0.5, -0.4], heightmap_spacing=0.04),
    }


CONTACT = np.array([MECH.contact.k_z, MECH.contact.d_z, MECH.contact.k_xy, MECH.contact.d_xy])


def _par(ground: np.ndarray, contact=CONTACT, damping: float = MECH.joint.damping) -> np.ndarray:
    geom = kc.geometry_vector(MECH.hip_offsets, MECH.hip.length, MECH.thigh.length,
                              MECH.shank.length)
    return np.concatenate([geom, contact, [damping], ground])


# ------------------------------------------------------------------------------ kernels
def _u(r: random.Random, lo: float, hi: float, n: int | None = None):
    if n is None:
        return r.uniform(lo, hi)
    return np.array([r.uniform(lo, hi) for _ in range(n)])


def _qt(r: random.Random, ground: np.ndarray, spread: float) -> tuple[np.ndarray, np.ndarray]:
    """Tree coordinates near the stand with the body at the terrain under it, and velocities."""
    q = Q0 + _u(r, -spread, spread, 18)
    q[0:2] = _u(r, -1.0, 1.5, 2)
    q[2] = Q0[2] + kc.terrain(ground, q[0], q[1])[0] + _u(r, -0.03, 0.03)
    dq = _u(r, -1.5, 1.5, 18)
    return q[kc.Q_TO_TREE], dq[kc.Q_TO_TREE]


def _point(r: random.Random, ground: np.ndarray) -> np.ndarray:
    x, y = _u(r, -1.0, 1.5), _u(r, -1.0, 1.0)
    return np.array([x, y, kc.terrain(ground, x, y)[0] + _u(r, -0.01, 0.01)])


def _special(r: random.Random, value: float) -> float:
    """Now and then a value the code treats specially (0, -0.0, a surface point)."""
    k = r.random()
    return 0.0 if k < 0.04 else -0.0 if k < 0.08 else value


def kernel_cases() -> dict[str, Callable[[random.Random, np.ndarray], tuple]]:
    """Kernel name -> function(rng, ground) that calls it once and returns what it produced."""

    def terrain(r, gv):
        x, y = _special(r, _u(r, -2.5, 2.5)), _special(r, _u(r, -2.0, 2.0))
        return kc.terrain(gv, x, y)

    def gap(r, gv):
        p = _point(r, gv)
        return (kc.gap(gv, p[0], p[1], p[2]),)

    def foot_force(r, gv):
        p, v = _point(r, gv), _u(r, -1.0, 1.0, 3)
        if r.random() < 0.1:
            v[:] = 0.0
        anchor = p + _u(r, -0.02, 0.02, 3) if r.random() < 0.8 else p.copy()
        anchored = r.random() < 0.6
        contact = CONTACT * _u(r, 0.2, 2.0, 4) if r.random() < 0.5 else CONTACT.copy()
        f, vs = np.full(3, np.nan), np.full(3, np.nan)
        g, slipping = kc.foot_force(gv, contact, p, v, anchor, anchored, f, vs)
        return g, bool(slipping), f, vs

    def touchdown_point(r, gv):
        prev, pos = _point(r, gv), _point(r, gv)
        prev[2] += 0.01
        anchor = np.full(3, np.nan)
        return kc.touchdown_point(gv, prev, pos, anchor), anchor

    def slide_anchor(r, gv):
        p, f = _point(r, gv), _u(r, -200.0, 200.0, 3)
        contact = CONTACT.copy()
        if r.random() < 0.1:
            contact[2] = 0.0
        anchor = np.full(3, np.nan)
        kc.slide_anchor(gv, contact, p, f, anchor)
        return (anchor,)

    def foot_jacobians(r, gv):
        qt, _ = _qt(r, gv, 1.0)
        pos, jac = np.full((4, 3), np.nan), np.full((4, 3, 9), np.nan)
        kc.foot_jacobians(qt, _par(gv)[:kc.GEOM_SIZE], pos, jac)
        return pos, jac

    def _packed(r, gv):
        qt, qt_t = _qt(r, gv, 0.3)
        inp = _u(r, -30.0, 30.0, kc.INP_SIZE)
        anchors = np.array([_point(r, gv) for _ in range(4)])
        anchored = np.array([r.random() < 0.5 for _ in range(4)])
        return qt, qt_t, _par(gv), inp, anchors, anchored

    def packed_forces(r, gv):
        qt, qt_t, par, inp, anchors, anchored = _packed(r, gv)
        out = np.full(kc.OUT_SIZE, np.nan)
        kc.packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
        return (out,)

    def latch_anchors(r, gv):
        pos = np.array([_point(r, gv) for _ in range(4)])
        prev = pos + np.array([_u(r, -0.01, 0.01, 3) for _ in range(4)])
        prev[:, 2] += 0.005
        gaps = np.array([kc.gap(gv, *p) for p in pos])
        anchors = np.array([_point(r, gv) for _ in range(4)])
        anchored = np.array([r.random() < 0.5 for _ in range(4)])
        changed = kc.latch_anchors(gv, pos, gaps, prev, anchors, anchored)
        return bool(changed), prev, anchors, anchored

    def slide_anchors(r, gv):
        qt, qt_t, par, inp, anchors, anchored = _packed(r, gv)
        out = np.zeros(kc.OUT_SIZE)
        kc.packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
        moved = kc.slide_anchors(gv, par[kc.GEOM_SIZE:kc.GEOM_SIZE + 4], out, anchors, anchored)
        return bool(moved), anchors

    def touchdown_fraction(r, gv):
        gaps = _u(r, -0.01, 0.01, 4)
        prev = np.array([_point(r, gv) for _ in range(4)])
        anchored = np.array([r.random() < 0.3 for _ in range(4)])
        return (kc.touchdown_fraction(gv, prev, gaps, anchored),)

    def finish_step(r, gv):
        qt, qt_t, par, inp, anchors, anchored = _packed(r, gv)
        out = np.zeros(kc.OUT_SIZE)
        kc.packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
        prev = out[kc.O_POS:kc.O_VEL].reshape(4, 3) + np.array(
            [_u(r, -0.01, 0.01, 3) for _ in range(4)])
        prev[:, 2] += _u(r, 0.0, 0.01)
        qt, qt_t = qt + _u(r, -1e-3, 1e-3, 18), qt_t + _u(r, -0.1, 0.1, 18)
        k = r.random()
        if k < 0.05:
            qt_t[r.randrange(18)] = (math.nan, math.inf, 2e3)[r.randrange(3)]
        elif k < 0.08:
            qt[r.randrange(3)] = 1e3
        out[:] = np.nan
        s = kc.finish_step(qt, qt_t, par, inp, anchors, anchored, prev, 1e3, 1e3, out,
                           r.random() < 0.7)
        return s, out, anchors, anchored, prev

    def write_outputs(r, gv):
        qt, qt_t = _u(r, -1.0, 1.0, 18), _u(r, -1.0, 1.0, 18)
        out = _u(r, -0.01, 0.01, kc.OUT_SIZE)
        out[kc.O_SLIPPING:] = [float(r.random() < 0.5) for _ in range(4)]
        q, dq = np.full(18, np.nan), np.full(18, np.nan)
        contact, slipping = np.zeros(4, dtype=bool), np.ones(4, dtype=bool)
        grf, p_foot, v_slip = (np.full(12, np.nan) for _ in range(3))
        kc.write_outputs(qt, qt_t, out, q, dq, contact, grf, p_foot, v_slip, slipping)
        return q, dq, contact, grf, p_foot, v_slip, slipping

    def state_is_sane(r, gv):
        n = (18, 5, 4)[r.randrange(3)]
        qt, qt_t = _u(r, -1e3, 1e3, n), _u(r, -1e3, 1e3, n)
        if r.random() < 0.3:
            (qt if r.random() < 0.5 else qt_t)[r.randrange(n)] = (math.nan, math.inf,
                                                                 -math.inf)[r.randrange(3)]
        return (bool(kc.state_is_sane(qt, qt_t, 999.0, 999.0)),)

    def leg2d_foot_jacobian(r, gv):
        pitch = r.random() < 0.5
        n = 5 if pitch else 4
        qt = np.concatenate([[_u(r, -1, 1), _u(r, 0.2, 0.6)], _u(r, -1.0, 1.0, n - 2)])
        pos, jac = np.full(2, np.nan), np.zeros((2, n))
        geom = np.array([LEG.hip.length, LEG.thigh.length, LEG.shank.length])
        k2.foot_jacobian(qt, geom, 2 if pitch else -1, pos, jac)
        return pos, jac

    def leg2d_generalized_forces(r, gv):
        pitch = r.random() < 0.5
        n = 5 if pitch else 4
        geom = np.array([LEG.hip.length, LEG.thigh.length, LEG.shank.length])
        qt = np.concatenate([[_u(r, -1, 1), 0.0], _u(r, -0.3, 0.3, n - 2)])
        qt[n - 2] += LEG.initial.q[3]
        qt[n - 1] += LEG.initial.q[4]
        pos, jac = np.zeros(2), np.zeros((2, n))
        k2.foot_jacobian(qt, geom, 2 if pitch else -1, pos, jac)
        qt[1] = -pos[1] + _u(r, -0.01, 0.01)  # the foot near z = 0
        qt_t = _u(r, -1.5, 1.5, n)
        anchor = np.array([_u(r, -1.0, 1.0)])
        anchored = np.array([r.random() < 0.5])
        torques = _u(r, -20.0, 20.0, 2)
        out_q, out_pos, out_vel, out_grf = (np.full(m, np.nan) for m in (n, 2, 2, 2))
        jac[:] = np.nan
        k2.generalized_forces(qt, qt_t, geom, 2 if pitch else -1, CONTACT, anchor, anchored,
                              torques, LEG.joint.damping * _u(r, 0.0, 2.0), jac, out_q,
                              out_pos, out_vel, out_grf)
        return jac, out_q, out_pos, out_vel, out_grf

    def leg2d_latch_anchor(r, gv):
        pos, prev = _u(r, -0.01, 0.01, 2), _u(r, -0.01, 0.01, 2)
        if r.random() < 0.1:
            pos[1] = 0.0
        anchor, anchored = np.array([_u(r, -1.0, 1.0)]), np.array([r.random() < 0.5])
        changed = k2.latch_anchor(pos, prev, anchor, anchored)
        return bool(changed), prev, anchor, anchored

    return {f.__name__: f for f in (
        terrain, gap, foot_force, touchdown_point, slide_anchor, foot_jacobians, packed_forces,
        latch_anchors, slide_anchors, touchdown_fraction, finish_step, write_outputs,
        state_is_sane, leg2d_foot_jacobian, leg2d_generalized_forces, leg2d_latch_anchor)}


#: random cases per kernel and ground
KERNEL_CASES = 60


def kernel_digests(cases: int = KERNEL_CASES) -> dict[str, str]:
    """``"kernel/ground"`` -> short sha256 of everything its random cases produced."""
    out: dict[str, str] = {}
    packed = grounds()
    for k, (name, fn) in enumerate(kernel_cases().items()):
        for j, (gname, gv) in enumerate(packed.items()):
            r, h = random.Random(1000 * k + j), hashlib.sha256()
            for _ in range(cases):
                _feed(h, fn(r, gv))
            out[f"{name}/{gname}"] = _short(h)
    return out


# ------------------------------------------------------------------------------ cores
def _tri(t: float, period: float) -> float:
    """Triangle wave in [-1, 1] of period ``period`` (s): no libm."""
    u = (t / period) % 1.0
    return 4.0 * u - 1.0 if u < 0.5 else 3.0 - 4.0 * u


#: joint PD of the core runs (N m/rad, N m s/rad)
K_PD, D_PD = 120.0, 3.0


def quadruped_run(overrides: dict, steps: int = 800, h: float = 1e-3, drop: float = 0.03,
                  vx: float = 0.4, q0=None, edge_at_front_feet: bool = False) -> Iterator:
    """The quadruped core dropped from ``drop`` (m) above its stand moving at ``vx`` (m/s),
    trotting its legs (diagonal pairs swinging by a triangle wave), pushed sideways between
    0.3 and 0.4 s, kicked at 0.5 s; yields the outputs after every step."""
    mech = params.replace(MECH, overrides, source="plant_reference")
    if edge_at_front_feet:  # put the first step's riser under the front feet
        probe = QuadrupedPlant(mech)
        x = float(probe.p_foot[0, 0]) + 0.003
        mech = params.replace(mech, {"ground.step_edges[1]": x}, source="plant_reference")
    plant = QuadrupedPlant(mech)
    q = Q0.copy() if q0 is None else np.array(q0, dtype=float)
    q[2] += drop
    dq = np.zeros(18)
    dq[0] = vx
    plant.reset(q, dq)
    pair = np.array([1.0, -1.0, -1.0, 1.0])  # FL+RR against FR+RL
    outs = [np.zeros(18), np.zeros(18), np.zeros(4, dtype=bool), np.zeros(12), np.zeros(12),
            np.zeros(12), np.zeros(4, dtype=bool)]
    for k in range(steps):
        t = k * h
        target = Q0[6:].copy()
        w = 0.25 * _tri(t, 0.3) * pair
        target[1::3] += w
        target[2::3] += np.abs(w)
        plant.set_torques(K_PD * (target - plant.q[6:]) - D_PD * plant.dq[6:])
        if 0.3 <= t < 0.4:
            plant.set_wrench([10.0, 60.0, -20.0], [2.0, -3.0, 4.0])
        elif t >= 0.4:
            plant.set_wrench(np.zeros(6))
        if k == 500:
            plant.kick([0.0, 0.0, 0.004, 0.02, -0.01, 0.03], [0.1, -0.1, 0.0, 0.2, 0.1, -0.1])
        try:
            plant.step(h)
        except PlantError as exc:
            yield str(exc)
            return
        plant.write_outputs(*outs)
        yield (*outs, plant.anchors, plant.foot_gap, plant.v_foot)


def leg2d_run(overrides: dict, steps: int = 800, h: float = 1e-3, vx: float = 0.3) -> Iterator:
    """The planar leg dropped from 0.45 m moving at ``vx`` (m/s), its knee swinging by a
    triangle wave; yields the outputs after every step."""
    p = params.replace(LEG, overrides, source="plant_reference")
    plant = Leg2DPlant(p)
    q = np.array(LEG.initial.q, dtype=float)
    q[1] = 0.45
    dq = np.zeros(5)
    dq[0] = vx
    plant.reset(q, dq)
    base = np.array(LEG.initial.q[3:])
    for k in range(steps):
        target = base + np.array([0.1, 0.3]) * _tri(k * h, 0.25)
        plant.set_torques(K_PD * (target - plant.q[3:]) - D_PD * plant.dq[3:])
        try:
            plant.step(h)
        except PlantError as exc:
            yield str(exc)
            return
        yield (plant.q, plant.dq, plant.contact, plant.grf, plant.p_foot, plant.v_foot,
               np.array([plant.anchor]))


def core_cases() -> dict[str, Callable[[], Iterator]]:
    steps = {"ground.terrain": "steps", "ground.step_count": 2, "ground.step_ramp": 0.02,
             "ground.step_heights[1]": 0.02, "ground.step_edges[2]": 2.0}
    bumps = {"ground.terrain": "heightmap", "ground.heightmap_file": "terrain/bumps.csv",
             "ground.heightmap_origin[1]": -1.6, "ground.heightmap_origin[2]": -1.0,
             "ground.heightmap_spacing": 0.1}
    return {
        "quadruped-flat": lambda: quadruped_run({}),
        "quadruped-no-split": lambda: quadruped_run({"integrator.split_touchdown": False}),
        "quadruped-inner-0.5ms": lambda: quadruped_run({"integrator.inner_step": 5e-4}),
        "quadruped-mu0.3": lambda: quadruped_run({"ground.mu": 0.3}, vx=0.8),
        "quadruped-mu0": lambda: quadruped_run({"ground.mu": 0.0}, steps=400),
        "quadruped-nonlinear": lambda: quadruped_run({"ground.law": "nonlinear"}),
        "quadruped-nonlinear-mu0.3": lambda: quadruped_run(
            {"ground.law": "nonlinear", "ground.mu": 0.3}, vx=0.8),
        "quadruped-slope": lambda: quadruped_run(
            {"ground.terrain": "slope", "ground.slope": 0.15, "ground.heading": 0.5,
             "ground.slope_start": 0.1, "ground.mu": 0.5}),
        "quadruped-steps": lambda: quadruped_run(steps, edge_at_front_feet=True),
        "quadruped-heightmap": lambda: quadruped_run({**bumps, "ground.mu": 0.6}),
        "leg2d": lambda: leg2d_run({}),
        "leg2d-inner-0.5ms": lambda: leg2d_run({"integrator.inner_step": 5e-4}),
        "leg2d-pitch": lambda: leg2d_run({"body.pitch_joint": True}),
    }


def core_digests() -> dict[str, dict]:
    out = {}
    for name, run in core_cases().items():
        h, n, last = hashlib.sha256(), 0, None
        for item in run():
            if isinstance(item, str):  # the plant failed: the message is part of the result
                h.update(item.encode())
                last = item
                break
            _feed(h, item)
            n += 1
            last = [float(x).hex() for x in item[0]]
        out[name] = {"steps": n, "sha256": h.hexdigest(), "last_q": last}
    return out


# ------------------------------------------------------------------------------ runs
#: name -> (plant FMU, controller FMU, quadcosim run arguments)
RUN_CASES: dict[str, tuple[str, str, list[str]]] = {
    "trot-3s": ("plant", "raibert", ["--stop-time", "3"]),
    "terrain-step-6s": ("plant", "raibert", ["--scenario", "terrain-step", "--stop-time", "6"]),
    "terrain-slope-2s": ("plant", "raibert", ["--scenario", "terrain-slope", "--stop-time", "2"]),
    "low-friction-2s": ("plant", "raibert", ["--scenario", "low-friction", "--stop-time", "2"]),
    "nonlinear-2s": ("plant", "raibert", ["--set", "plant.ground.law=nonlinear",
                                          "--stop-time", "2"]),
    "low-friction-nonlinear-2s": ("plant", "raibert", [
        "--scenario", "low-friction", "--set", "plant.ground.law=nonlinear",
        "--stop-time", "2"]),
    "bumps-2s": ("plant", "raibert", [
        "--scenario", "low-friction", "--set", "plant.ground.mu=inf",
        "--set", "plant.ground.terrain=heightmap",
        "--set", "plant.ground.heightmap_file=terrain/bumps.csv",
        "--set", "plant.ground.heightmap_origin[1]=-1.6",
        "--set", "plant.ground.heightmap_origin[2]=-1",
        "--set", "plant.ground.heightmap_spacing=0.1", "--stop-time", "2"]),
    "hop-in-place-2s": ("leg2d", "hopper", ["--system", "hop", "--stop-time", "2"]),
    "hop-forward-2s": ("leg2d", "hopper", ["--scenario", "hop-forward", "--stop-time", "2"]),
}


def run_digest(results: Path) -> dict:
    """Short sha256 of each column of a ``results.npy`` (its values as float64, whatever the
    column's type in the file), its row count, the last row's q."""
    data = np.load(results)
    names = list(data.dtype.names)
    q_names = sorted((n for n in names if n.startswith("q[")), key=lambda n: int(n[2:-1]))
    cols = {}
    for n in names:  # as float64 values (Booleans and Integers are int64 in newer files)
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(data[n], dtype=np.float64).tobytes())
        cols[n] = _short(h)
    return {"rows": len(data), "columns": cols,
            "last_q": [float(data[n][-1]).hex() for n in q_names]}


def run_case(name: str, fmus: dict[str, Path], folder: Path) -> dict:
    plant, controller, args = RUN_CASES[name]
    out = folder / name
    cmd = [sys.executable, "-m", "quadcosim", "run", *args, "--plant", str(fmus[plant]),
           "--controller", str(fmus[controller]), "--format", "npy", "--no-plots",
           "--progress", "never", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}")
    return run_digest(out / "results.npy")


def build_run_fmus(dest: Path | None = None, given: dict[str, Path] | None = None
                   ) -> dict[str, Path]:
    """The FMUs the runs use: ``given`` ones, the others built from this tree (into
    ``build/fmu`` unless ``dest``)."""
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu

    given = dict(given or {})
    names = {name for case in RUN_CASES.values() for name in case[:2]} - set(given)
    kw = {} if dest is None else {"dest_dir": dest}
    return {**{name: build_fmu(FMU_SPECS[name], **kw) for name in sorted(names)}, **given}


def run_digests(fmus: dict[str, Path]) -> dict[str, dict]:
    with tempfile.TemporaryDirectory(prefix="plant_reference_") as tmp:
        return {name: run_case(name, fmus, Path(tmp)) for name in RUN_CASES}


# ------------------------------------------------------------------------------ compare
def load() -> dict:
    return json.loads(DATA.read_text(encoding="utf-8"))


def differences(part: str, recorded: dict, now: dict) -> list[str]:
    """Readable differences between a recorded part and the same computed now."""
    out = []
    for name in sorted(set(recorded) | set(now)):
        a, b = recorded.get(name), now.get(name)
        if a == b:
            continue
        if a is None or b is None:
            out.append(f"{part}/{name}: {'not recorded' if a is None else 'not computed'}")
        elif part == "kernels":
            out.append(f"kernels/{name}: differs")
        elif part == "cores":
            out.append(f"cores/{name}: {b['steps']} steps, recorded {a['steps']}; last q "
                       f"{b['last_q']} recorded {a['last_q']}")
        else:
            cols = [c for c in a["columns"] if a["columns"][c] != b["columns"].get(c)]
            out.append(f"runs/{name}: {b['rows']} rows (recorded {a['rows']}), "
                       f"{len(cols)} columns differ: {cols[:8]}; last q now "
                       f"{[float.fromhex(x) for x in b['last_q'][:3]]} recorded "
                       f"{[float.fromhex(x) for x in a['last_q'][:3]]}")
    return out


def compute(part: str, fmus: dict[str, Path] | None = None) -> dict:
    if part == "kernels":
        return kernel_digests()
    if part == "cores":
        return core_digests()
    return run_digests(fmus if fmus is not None else build_run_fmus())


def _fmus(options: list[str]) -> dict[str, Path] | None:
    """``--fmu-dir DIR`` (build the run FMUs there) and ``--fmu NAME=PATH`` (use that FMU)."""
    if not options:
        return None
    dest, given = None, {}
    it = iter(options)
    for opt in it:
        if opt == "--fmu-dir":
            dest = Path(next(it))
        elif opt == "--fmu":
            name, _, path = next(it).partition("=")
            given[name] = Path(path)
        else:
            raise SystemExit(f"unknown option {opt!r}")
    return build_run_fmus(dest, given)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("record", "check"):
        print(__doc__)
        return 2
    first_opt = next((i for i, a in enumerate(argv) if a.startswith("--")), len(argv))
    parts = argv[1:first_opt] or list(PARTS)
    fmus = _fmus(argv[first_opt:]) if "runs" in parts else None
    if argv[0] == "record":
        data = load() if DATA.exists() else {}
        for part in parts:
            data[part] = compute(part, fmus)
            print(f"recorded {part}: {len(data[part])} entries")
        DATA.parent.mkdir(exist_ok=True)
        DATA.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        return 0
    recorded, bad = load(), []
    for part in parts:
        diff = differences(part, recorded[part], compute(part, fmus))
        print(f"{part}: {'identical' if not diff else f'{len(diff)} differences'}")
        bad += diff
    print("\n".join(bad))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
