"""One-time check of the C kernels against the numba kernels they replaced, bit for bit.

The numba kernels are no longer part of the plants; this script takes them from the last
commit that used them (:data:`NUMBA_COMMIT`, ``git show``), loads them beside the C kernels
(needs numba and the repository's git history) and runs both on the same inputs:

* random cases: every kernel case of :mod:`plant_reference` on every ground, ``--cases N``
  seeds per kernel and ground (different seeds from the recording's);
* special values: signed zeros, infinities, NaN, subnormals and huge values put into the
  inputs of ``terrain``, ``foot_force``, ``packed_forces`` and the 2D leg's kernels (no NaN or
  infinite position on a height map: numba's ``int(nan)`` there was undefined behaviour).
  NaN results are compared as NaN: which NaN (sign, payload) comes out of an operation on two
  NaNs depends on the order the compiler gives its operands, which neither compiler promises.

Usage (prints the counts, exits 1 on a difference)::

    .venv/bin/python tests/plant/numba_check.py [--cases N] [--special N]

Run after 244fa39 with ``--cases 1500 --special 20000``: 216000 random and 100000 special-value
cases, none different.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import math
import random
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
for p in (str(ROOT), str(HERE)):
    if p not in sys.path:
        sys.path.insert(0, p)

import plant_reference as pr  # noqa: E402
from quadcosim.plant.c import kernels  # noqa: E402

#: the last commit whose plants ran the numba kernels
NUMBA_COMMIT = "1cde2f8"
NUMBA_FILES = {"plant.kernels": "plant/kernels.py",
               "numba_quadruped_contact": "plant/quadruped/contact.py",
               "numba_leg2d_contact": "plant/leg2d/contact.py"}
QUAD_KERNELS = ("terrain", "gap", "foot_force", "touchdown_point", "slide_anchor",
                "foot_jacobians", "packed_forces", "latch_anchors", "slide_anchors",
                "touchdown_fraction", "finish_step", "write_outputs", "state_is_sane")
LEG_KERNELS = ("foot_jacobian", "generalized_forces", "latch_anchor")
SPECIAL = (0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 1e308, -1e308, 1.0, -1.0)
FINITE = tuple(v for v in SPECIAL if math.isfinite(v))


def numba_modules(folder: Path) -> tuple[types.ModuleType, types.ModuleType]:
    """The numba kernels of :data:`NUMBA_COMMIT` (quadruped, 2D leg), loaded from ``folder``."""
    mods = {}
    for name, path in NUMBA_FILES.items():
        target = folder / Path(path).name.replace("contact", name)
        target.write_bytes(subprocess.run(["git", "show", f"{NUMBA_COMMIT}:{path}"], cwd=ROOT,
                                          check=True, capture_output=True).stdout)
        spec = importlib.util.spec_from_file_location(name, target)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # plant.kernels: what the numba contact modules import
        spec.loader.exec_module(mod)
        mods[name] = mod
    return mods["numba_quadruped_contact"], mods["numba_leg2d_contact"]


def c_modules(nq: types.ModuleType, nl: types.ModuleType) -> tuple:
    """Stand-ins of the numba modules with their kernels replaced by the C ones."""
    q = types.SimpleNamespace(**vars(nq))
    for name in QUAD_KERNELS:
        setattr(q, name, getattr(kernels, name))
    leg = types.SimpleNamespace(**vars(nl))
    for name in LEG_KERNELS:
        setattr(leg, name, getattr(kernels, f"leg2d_{name}"))
    return q, leg


def digest(value) -> bytes:
    """sha256 of a case's outputs with every NaN made the same NaN."""
    def canon(v):
        if isinstance(v, np.ndarray) and v.dtype == np.float64:
            v = v.copy()
            v[np.isnan(v)] = math.nan
            return v
        if isinstance(v, tuple | list):
            return [canon(x) for x in v]
        if isinstance(v, float) and math.isnan(v):
            return math.nan
        return v

    h = hashlib.sha256()
    pr._feed(h, canon(value))
    return h.digest()


def random_cases(numba: tuple, c: tuple, cases: int) -> tuple[int, list[str]]:
    grounds, bad, n = pr.grounds(), [], 0
    saved = pr.kc, pr.k2
    try:
        for k, name in enumerate(pr.kernel_cases()):
            for j, (gname, gv) in enumerate(grounds.items()):
                for trial in range(cases):
                    seed = 10_000_000 + 100_000 * k + 1000 * j + trial
                    out = []
                    for pr.kc, pr.k2 in (numba, c):  # the case functions call pr.kc, pr.k2
                        out.append(digest(pr.kernel_cases()[name](random.Random(seed), gv)))
                    n += 1
                    if out[0] != out[1]:
                        bad.append(f"{name}/{gname} seed {seed}")
    finally:
        pr.kc, pr.k2 = saved
    return n, bad


def _spice(r: random.Random, a, pool: tuple, p: float) -> np.ndarray:
    """A copy of ``a`` with each entry replaced by one of ``pool`` with probability ``p``."""
    a = np.array(a, dtype=float)
    flat = a.reshape(-1)
    for i in range(flat.size):
        if r.random() < p:
            flat[i] = r.choice(pool)
    return a


def _special_round(r: random.Random, gname: str, gv: np.ndarray) -> list[tuple[str, object]]:
    """One round of special-value cases: (name, function(quadruped module, leg module))."""
    pos_pool = FINITE if gname.startswith("heightmap") else SPECIAL
    x, y = r.choice(pos_pool), r.uniform(-2.0, 2.0)
    p = _spice(r, pr._point(r, gv), pos_pool, 0.3)
    v = _spice(r, pr._u(r, -1.0, 1.0, 3), SPECIAL, 0.3)
    anchor, contact = _spice(r, p + 0.01, SPECIAL, 0.3), _spice(r, pr.CONTACT, SPECIAL, 0.1)
    anchored = r.random() < 0.5
    qt, qt_t = pr._qt(r, gv, 0.3)
    qt, qt_t = _spice(r, qt, pos_pool, 0.05), _spice(r, qt_t, pos_pool, 0.05)
    inp = _spice(r, pr._u(r, -30.0, 30.0, 18), SPECIAL, 0.1)
    anchors = _spice(r, np.array([pr._point(r, gv) for _ in range(4)]), pos_pool, 0.1)
    anchored4 = np.array([r.random() < 0.5 for _ in range(4)])
    par = pr._par(gv)
    n = 5 if r.random() < 0.5 else 4
    lq = _spice(r, pr._u(r, -1.0, 1.0, n), SPECIAL, 0.2)
    lqt = _spice(r, pr._u(r, -1.0, 1.0, n), SPECIAL, 0.2)
    la, ld = _spice(r, [0.01], SPECIAL, 0.3), np.array([r.random() < 0.5])
    tq = _spice(r, [1.0, -2.0], SPECIAL, 0.2)
    pos, prev = _spice(r, [0.01, -0.001], SPECIAL, 0.3), _spice(r, [0.0, 0.01], SPECIAL, 0.3)

    def foot(q, _):
        f, vs = np.zeros(3), np.zeros(3)
        g, slipping = q.foot_force(gv, contact, p, v, anchor, anchored, f, vs)
        return g, bool(slipping), f, vs

    def packed(q, _):
        out = np.zeros(pr.kc.OUT_SIZE)
        q.packed_forces(qt, qt_t, par, inp, anchors, anchored4, out)
        return out

    def leg(_, m):
        bufs = [np.zeros((2, n)), np.zeros(n), np.zeros(2), np.zeros(2), np.zeros(2)]
        m.generalized_forces(lq, lqt, np.array([0.1, 0.2, 0.2]), 2 if n == 5 else -1,
                             pr.CONTACT, la, ld, tq, 0.1, *bufs)
        return bufs

    def latch(_, m):
        pv, a1, d1 = prev.copy(), la.copy(), ld.copy()
        return bool(m.latch_anchor(pos, pv, a1, d1)), pv, a1, d1

    return [(f"terrain {gname} ({x}, {y})", lambda q, _: q.terrain(gv, x, y)),
            (f"foot_force {gname} p {p} v {v}", foot), (f"packed_forces {gname}", packed),
            ("leg2d generalized_forces", leg), ("leg2d latch_anchor", latch)]


def special_cases(numba: tuple, c: tuple, rounds: int) -> tuple[int, list[str]]:
    r, grounds, bad, n = random.Random(7), pr.grounds(), [], 0
    for _ in range(rounds):
        gname = r.choice(list(grounds))
        for what, fn in _special_round(r, gname, grounds[gname]):
            n += 1
            if digest(fn(*numba)) != digest(fn(*c)):
                bad.append(what)
    return n, bad


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="random seeds per kernel and ground")
    ap.add_argument("--special", type=int, default=2000, help="rounds of special values")
    args = ap.parse_args(argv)
    if importlib.util.find_spec("numba") is None:
        print("numba is not installed: nothing to compare against")
        return 0
    with tempfile.TemporaryDirectory(prefix="numba_kernels_") as tmp:
        numba = numba_modules(Path(tmp))
        c = c_modules(*numba)
        n1, bad1 = random_cases(numba, c, args.cases)
        print(f"random cases: {n1}, {len(bad1)} differ")
        n2, bad2 = special_cases(numba, c, args.special)
        print(f"special-value cases: {n2}, {len(bad2)} differ")
    for line in (bad1 + bad2)[:20]:
        print("differs:", line)
    return 1 if bad1 or bad2 else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
