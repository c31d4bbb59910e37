"""Metrics of the planar hopper's scenarios (``params/scenarios/hop-*.toml``).

Registered with :func:`cosim.analysis.registry.register_metric`. Both work on the recorded
plant outputs of the 2D contract (``params.contract_leg2d``: ``q[1]`` x, ``q[2]`` body CoG
height, ``contact[1]``) and on the hopper's command inputs ``apex_des`` and ``vx_des``
(recorded because they are unconnected); a scenario may give the set points as
``metric_options`` instead. A run of another contract gets no hop metrics (empty).

* ``hop_height``: the apex (highest sampled body CoG height) of every flight, and the largest
  error relative to the set point over ``hops`` hops after the first ``skip_hops``;
* ``hop_speed``: the stride-mean speed (x travelled from one touchdown to the next over the
  stride time) of every stride that ends after ``settle_time``, against ``vx_des``.
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import pairwise
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.analysis.columns import run_contract
from quadcosim.cosim.analysis.registry import register_metric
from quadcosim.cosim.analysis.settle import HOP_SETTLE_TIME, settle_time_option
from quadcosim.params.contract_leg2d import CONTACT_NAMES, LEG2D, Q_NAMES, X, Z

if TYPE_CHECKING:
    from quadcosim.cosim.results.reading import RunData

#: columns of the 2D contract the metrics read
X_COLUMN, Z_COLUMN, CONTACT_COLUMN = Q_NAMES[X], Q_NAMES[Z], CONTACT_NAMES[0]
#: a gap in contact shorter than this (s) is a bounce of the foot on the soft ground, not a flight
DEFAULT_MIN_FLIGHT = 0.03
DEFAULT_SKIP_HOPS = 3
DEFAULT_HOPS = 20
#: the hopper's targets: apex within 5 % of the set point, stride-mean speed within 0.03 m/s
DEFAULT_APEX_TOLERANCE = 0.05
DEFAULT_SPEED_TOLERANCE = 0.03


def flights(t: np.ndarray, contact: np.ndarray, min_flight: float) -> list[tuple[int, int]]:
    """``[(lift-off index, touchdown index), ...]`` of the flights between two stances.

    A flight starts at the first sample without contact and ends at the next sample with
    contact; flights shorter than ``min_flight`` (s) are bounces and dropped.
    """
    c = np.asarray(contact) > 0.5
    edges = np.diff(c.astype(np.int8))
    lifts = np.flatnonzero(edges == -1) + 1
    downs = np.flatnonzero(edges == 1) + 1
    out = []
    for i in lifts:
        later = downs[downs > i]
        if later.size and t[later[0]] - t[i] >= min_flight:
            out.append((int(i), int(later[0])))
    return out


def _set_point(run: RunData, column: str, options: Mapping[str, Any], key: str,
               index: int) -> float:
    """The set point at sample ``index``: the recorded command, else ``options[key]``."""
    if run.has(column):
        return float(run.column(column)[index])
    if key in options:
        return float(options[key])
    raise KeyError(f"no column {column!r} in the results and no metric option {key!r}")


@register_metric("hop_height")
def hop_height(run: RunData, options: Mapping[str, Any]) -> dict[str, Any]:
    """Apex heights of the body CoG and their error against ``apex_des``.

    Options: ``apex_des`` (m, if not recorded), ``skip_hops``, ``hops``, ``apex_tolerance``
    (relative), ``min_flight`` (s).
    """
    if run_contract(run) != LEG2D or not run.has(CONTACT_COLUMN):
        return {}
    t, z = run.column("time"), run.column(Z_COLUMN)
    fl = flights(t, run.column(CONTACT_COLUMN),
                 float(options.get("min_flight", DEFAULT_MIN_FLIGHT)))
    apex_idx = [a + int(np.argmax(z[a:b])) for a, b in fl]
    apexes = [float(z[i]) for i in apex_idx]
    targets = [_set_point(run, "apex_des", options, "apex_des", i) for i in apex_idx]
    skip = int(options.get("skip_hops", DEFAULT_SKIP_HOPS))
    hops = int(options.get("hops", DEFAULT_HOPS))
    tol = float(options.get("apex_tolerance", DEFAULT_APEX_TOLERANCE))
    rel = [abs(a - s) / s for a, s in zip(apexes, targets, strict=True)][skip:skip + hops]
    stance = [float(t[a] - t[b0]) for (_, b0), (a, _) in pairwise(fl)]
    return {
        "apex_times": [float(t[i]) for i in apex_idx],
        "apexes": apexes,
        "n_hops": len(apexes),
        "hops_checked": len(rel),
        "max_rel_error": float(max(rel)) if rel else None,
        "mean_apex": float(np.mean(apexes[skip:skip + hops])) if rel else None,
        "mean_stance_time": float(np.mean(stance)) if stance else None,
        "ok": bool(len(rel) == hops and max(rel) <= tol),
    }


@register_metric("hop_speed")
def hop_speed(run: RunData, options: Mapping[str, Any]) -> dict[str, Any]:
    """Stride-mean forward speed after ``settle_time`` against ``vx_des``.

    Options: ``vx_des`` (m/s, if not recorded), ``settle_time`` (s), ``speed_tolerance`` (m/s),
    ``min_flight`` (s).
    """
    if run_contract(run) != LEG2D or not run.has(CONTACT_COLUMN):
        return {}
    t, x = run.column("time"), run.column(X_COLUMN)
    downs = [b for _, b in flights(t, run.column(CONTACT_COLUMN),
                                   float(options.get("min_flight", DEFAULT_MIN_FLIGHT)))]
    settle = settle_time_option(options, HOP_SETTLE_TIME)
    tol = float(options.get("speed_tolerance", DEFAULT_SPEED_TOLERANCE))
    strides = [(a, b) for a, b in pairwise(downs) if t[b] > settle]
    speeds = [float((x[b] - x[a]) / (t[b] - t[a])) for a, b in strides]
    errors = [v - _set_point(run, "vx_des", options, "vx_des", b)
              for v, (_, b) in zip(speeds, strides, strict=True)]
    return {
        "stride_end_times": [float(t[b]) for _, b in strides],
        "stride_speeds": speeds,
        "n_strides": len(speeds),
        "mean_speed": float(np.mean(speeds)) if speeds else None,
        "max_abs_error": float(max(abs(e) for e in errors)) if errors else None,
        "ok": bool(errors) and max(abs(e) for e in errors) <= tol,
    }
