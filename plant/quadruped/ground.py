"""The ground beyond the thesis's floor: terrain, Coulomb friction and the nonlinear law 2.1.

The parameters and their packing live here; the kernels that evaluate them (``terrain``,
``foot_force``, ``touchdown_point``, ``slide_anchor``: C, ``plant/c/terrain.c`` and
``quadruped_contact.c``) are named in :mod:`plant.quadruped.contact`. All vectors are in the
world frame (z up).

Terrain (``[ground] terrain``): a height field ``h(x, y)`` with its unit normal ``n``:

* ``flat``: h = 0, n = e_z (the thesis);
* ``slope``: along the heading ``s = x cos(heading) + y sin(heading)``,
  h = tan(slope) max(s, slope_start); level ground before ``slope_start``;
* ``steps``: h = the height of the last edge passed along the heading, each edge a linear riser
  ``step_ramp`` wide centred on its position (a steep ramp whose normal pushes a stubbing foot
  back rather than a vertical wall, which a height field cannot hold);
* ``heightmap``: bilinear in a grid of heights (rows along y, columns along x), the edge values
  beyond it.

Contact of a foot at p with velocity v (eq. 2.6 generalized: contact iff z <= h(x, y)): the
penetration along the normal is ``delta = (h - z) n_z`` (exact for a plane), ``v_n = v . n``;

* normal force, ``law = linear`` (eq. 2.5): ``f_n = max(0, k_z delta - d_z v_n)``;
  ``law = nonlinear`` (eq. 2.1, Hunt-Crossley): ``f_n = max(0, delta^n (k_n - lambda_n v_n))``,
  zero at delta = 0 (no force jump at impact), clipped at 0 (no sticking);
* tangential force (eqs. 2.3-2.4 in the tangent plane): ``f_t = -k_xy d_t - d_xy v_t`` with
  ``d_t`` the tangential part of ``p - anchor`` and ``v_t`` that of ``v``;
* Coulomb limit: if ``|f_t| > mu f_n`` then ``f_t`` is scaled to ``mu f_n`` (the foot *slips*);
  after the integrator step ``slide_anchor`` moves the anchor after the foot so that the
  spring alone sits at the limit. While a foot slides, the spring and damper both point against
  the slip, so the kinetic force is ``mu f_n`` against the slip velocity. ``mu = inf``: no limit.

On level ground (n = e_z) the tangential force is computed with the thesis kernel's own
expressions, so with ``mu = inf`` and the linear law the flat plant is bit-identical to the plant
before this module (signed zeros included).

Packed parameters (:func:`ground_vector`, layout ``G_*``): the kernel receives one float array;
the layout and the codes are the C kernels' (``plant/c/terrain.h``), read from the extension.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from quadcosim.params import PARAMS_DIR, ParameterError
from quadcosim.plant.c import kernels as _k
from quadcosim.plant.quadruped.params import CONTACT_LAWS, MAX_STEP_EDGES, TERRAINS, Ground

#: terrain kind codes (index in :data:`plant.quadruped.params.TERRAINS`)
FLAT, SLOPE, STEPS, HEIGHTMAP = _k.FLAT, _k.SLOPE, _k.STEPS, _k.HEIGHTMAP
#: contact law codes (index in :data:`plant.quadruped.params.CONTACT_LAWS`)
LINEAR, NONLINEAR = _k.LINEAR, _k.NONLINEAR

# packed layout
G_TERRAIN, G_LAW, G_MU, G_KN, G_LAMBDA, G_N = (_k.G_TERRAIN, _k.G_LAW, _k.G_MU, _k.G_KN,
                                               _k.G_LAMBDA, _k.G_N)
G_TAN, G_COS, G_SIN, G_S0, G_NSTEPS, G_RAMP = (_k.G_TAN, _k.G_COS, _k.G_SIN, _k.G_S0,
                                               _k.G_NSTEPS, _k.G_RAMP)
G_EDGES = _k.G_EDGES  # MAX_STEP_EDGES step edges (m along the heading)
G_HEIGHTS = _k.G_HEIGHTS  # their heights (m)
G_HM = _k.G_HM  # nx, ny, x0, y0, spacing
G_GRID = _k.G_GRID  # then nx * ny heights, row-major (row = y index)

if (_k.MAX_STEP_EDGES != MAX_STEP_EDGES
        or (FLAT, SLOPE, STEPS, HEIGHTMAP) != tuple(range(len(TERRAINS)))
        or (LINEAR, NONLINEAR) != tuple(range(len(CONTACT_LAWS)))):
    raise ImportError(f"plant.c._kernels packs {_k.MAX_STEP_EDGES} step edges and terrains "
                      f"{FLAT, SLOPE, STEPS, HEIGHTMAP}, laws {LINEAR, NONLINEAR}; the ground "
                      f"parameters have {MAX_STEP_EDGES} edges, terrains {TERRAINS}, laws "
                      f"{CONTACT_LAWS}: plant/c/terrain.h and plant/quadruped/params.py disagree")


def resolve_heightmap(name: str, source: str = "ground.heightmap_file") -> Path:
    """The height map file: absolute, else relative to the working directory, else to the
    parameter folder (shipped in the plant FMU's resources)."""
    p = Path(name)
    for cand in (p,) if p.is_absolute() else (Path.cwd() / p, PARAMS_DIR / p):
        if cand.is_file():
            return cand
    raise ParameterError(f"{source} = {name!r}: file not found (looked in {Path.cwd()} and "
                         f"{PARAMS_DIR})")


def load_heightmap(name: str) -> np.ndarray:
    """Heights (m) of a height map CSV, shape (ny, nx), rows along world y; at least 2 x 2."""
    path = resolve_heightmap(name)
    try:
        grid = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
    except ValueError as exc:
        raise ParameterError(f"height map {path}: not a CSV of numbers: {exc}") from None
    if grid.shape[0] < 2 or grid.shape[1] < 2:
        raise ParameterError(f"height map {path}: shape {grid.shape}, expected at least 2 x 2")
    if not np.all(np.isfinite(grid)):
        raise ParameterError(f"height map {path}: contains non-finite heights")
    return grid


def ground_vector(g: Ground) -> np.ndarray:
    """Pack ``[ground]`` for the kernel (layout ``G_*``); loads the height map file if used."""
    grid = load_heightmap(g.heightmap_file) if g.terrain == "heightmap" else np.zeros((0, 0))
    v = np.zeros(G_GRID + grid.size)
    v[G_TERRAIN] = TERRAINS.index(g.terrain)
    v[G_LAW] = CONTACT_LAWS.index(g.law)
    v[G_MU], v[G_KN], v[G_LAMBDA], v[G_N] = g.mu, g.k_n, g.lambda_n, g.n
    v[G_TAN], v[G_COS], v[G_SIN] = math.tan(g.slope), math.cos(g.heading), math.sin(g.heading)
    v[G_S0], v[G_NSTEPS], v[G_RAMP] = g.slope_start, g.step_count, g.step_ramp
    v[G_EDGES:G_EDGES + MAX_STEP_EDGES] = g.step_edges
    v[G_HEIGHTS:G_HEIGHTS + MAX_STEP_EDGES] = g.step_heights
    ny, nx = grid.shape
    v[G_HM:G_GRID] = (nx, ny, g.heightmap_origin[0], g.heightmap_origin[1],
                      g.heightmap_spacing)
    v[G_GRID:] = grid.reshape(-1)
    return v
