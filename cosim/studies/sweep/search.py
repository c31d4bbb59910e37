"""The search strategies: which points a sweep evaluates.

``grid`` and ``random`` propose all their points at once; ``refine`` proposes a generation at
a time from the records of the one before, seeded per generation so that a resumed sweep
proposes the same points (and finds them in the results table).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from quadcosim.cosim.config.sweep import SweepSpec

log = logging.getLogger(__name__)

#: refine: how the search radius grows after an improving generation and shrinks otherwise
REFINE_GROW = 1.3
REFINE_SHRINK = 0.6
#: refine: the best fraction of a generation whose mean is the next centre
REFINE_ELITE_FRACTION = 0.25

#: evaluates points (in order) and returns their records (None: not finished)
Evaluate = Callable[[list[dict[str, float]]], list[dict[str, Any] | None]]


def grid_points(spec: SweepSpec) -> list[dict[str, float]]:
    """The cartesian product of every parameter's values."""
    names = [p.name for p in spec.parameters]
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(p.values for p in spec.parameters))]


def random_points(spec: SweepSpec) -> list[dict[str, float]]:
    """``samples`` points, uniform (or log-uniform) in each range, seeded by ``seed``."""
    rng = np.random.default_rng(spec.seed)
    u = rng.random((spec.samples, len(spec.parameters)))
    return [{p.name: p.from_unit(float(x)) for p, x in zip(spec.parameters, row, strict=True)}
            for row in u]


def refine(spec: SweepSpec, evaluate: Evaluate) -> None:
    """Parallel random-search refinement in the unit cube of the parameter ranges.

    Generation 0 is the start point and ``samples - 1`` points around it; each generation then
    samples ``samples`` points from a normal distribution around the centre (radius ``step``,
    clipped to the ranges); the next centre is the mean of the best quarter (feasible only) and
    the radius grows by REFINE_GROW when the generation improved the best point, else shrinks
    by REFINE_SHRINK.
    """
    params = spec.parameters
    centre = np.array([p.to_unit(p.start) for p in params])
    radius = spec.step
    best = math.inf
    for gen in range(spec.generations):
        rng = np.random.default_rng([spec.seed, gen])
        u = np.clip(centre + radius * rng.standard_normal((spec.samples, len(params))), 0, 1)
        if gen == 0:
            u[0] = centre
        points = [{p.name: p.from_unit(float(x)) for p, x in zip(params, row, strict=True)}
                  for row in u]
        recs = evaluate(points)
        scored = sorted(((r["objective"], i) for i, r in enumerate(recs)
                         if r and r.get("status") == "ok" and r.get("objective") is not None
                         and math.isfinite(r["objective"])))
        if not scored:
            radius *= REFINE_SHRINK
            log.info("refine generation %d: no feasible point; radius %.3f", gen, radius)
            continue
        elite = [i for _, i in scored[:max(1, round(REFINE_ELITE_FRACTION * len(points)))]]
        centre = np.array([[p.to_unit(points[i][p.name]) for p in params]
                           for i in elite]).mean(axis=0)
        improved = scored[0][0] < best
        best = min(best, scored[0][0])
        radius = min(radius * (REFINE_GROW if improved else REFINE_SHRINK), 0.5)
        log.info("refine generation %d: best %.4g, radius %.3f", gen, best, radius)
