"""Things watched during a run (fall detection) and computed after it (metrics).

Monitors are objects with ``check(t) -> dict | None`` that the master calls after every step
with its live output buffers; an event dict with ``"stop": True`` ends the run cleanly.

Metrics are functions registered by name with :func:`register_metric`; a scenario lists the
ones it wants (``metrics = ["basic", ...]``) and ``summary.json`` gets
``metrics[name] = fn(run, options)``. :mod:`cosim.monitors` ships ``basic``; scenario metrics
(stride peaks, recovery times, targets met) register themselves in ``cosim.scenario_metrics``
and the planar hopper's in ``cosim.hop_metrics``; :func:`compute_metrics` imports them when
they exist.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.system import FallConfig

if TYPE_CHECKING:
    from cosim.master import Master
    from cosim.results import RunData

log = logging.getLogger(__name__)

#: q indices (0-based) of body height, roll, pitch (params.contract layout)
_Z, _ROLL, _PITCH = 2, 3, 4


class FallMonitor:
    """Body height ``q[3]`` below ``min_height`` or ``|q[4]|``/``|q[5]|`` above ``max_tilt``.

    Parameters
    ----------
    values : ndarray
        The plant's live Real output buffer.
    index : tuple of int
        Positions of ``q[3]``, ``q[4]``, ``q[5]`` in ``values``.
    cfg : FallConfig
        Thresholds and whether a fall stops the run.
    """

    def __init__(self, unit: str, values: np.ndarray, index: tuple[int, int, int],
                 cfg: FallConfig) -> None:
        self.unit, self.values, self.cfg = unit, values, cfg
        self.iz, self.iroll, self.ipitch = index
        self.fell_at: float | None = None

    def check(self, t: float) -> dict[str, Any] | None:
        if self.fell_at is not None:
            return None
        v, cfg = self.values, self.cfg
        z, roll, pitch = v[self.iz], v[self.iroll], v[self.ipitch]
        if z >= cfg.min_height and abs(roll) <= cfg.max_tilt and abs(pitch) <= cfg.max_tilt:
            return None
        self.fell_at = t
        if z < cfg.min_height:
            why = f"body height q[3] = {z:.4f} m < {cfg.min_height} m"
        else:
            which, val = ("roll q[4]", roll) if abs(roll) > cfg.max_tilt else ("pitch q[5]", pitch)
            why = f"|{which}| = {abs(val):.3f} rad > {cfg.max_tilt} rad"
        log.warning("the robot fell at t = %.4f s: %s", t, why)
        return {"time": t, "kind": "fall", "message": why, "stop": cfg.stop}

    @classmethod
    def for_master(cls, master: Master, cfg: FallConfig) -> FallMonitor | None:
        """A monitor on the plant of ``master`` (``None`` if disabled or no plant q)."""
        if not cfg.enabled:
            return None
        unit = master.units.get(cfg.unit) if cfg.unit else master.unit_with_role("plant")
        port = master.out_ports.get(unit.name, {}).get("Real") if unit else None
        names = ("q[3]", "q[4]", "q[5]")
        if port is None or not all(n in port.names for n in names):
            log.info("fall detection off: no plant unit with outputs q[3..5]")
            return None
        idx = tuple(port.names.index(n) for n in names)
        return cls(unit.name, port.values, idx, cfg)


# ------------------------------------------------------------------------------ metrics
MetricFn = Callable[["RunData", Mapping[str, Any]], dict[str, Any]]
#: name -> function(run, options) -> {metric: value}
METRICS: dict[str, MetricFn] = {}


def registrar(table: dict[str, Any]) -> Callable[[str], Callable[[Any], Any]]:
    """``register(name)``: a decorator that puts the function it decorates into ``table``
    under ``name`` (the metric and target registries)."""

    def register(name: str) -> Callable[[Any], Any]:
        def deco(fn: Any) -> Any:
            table[name] = fn
            return fn

        return deco

    return register


#: decorator: register a metric function under a name
register_metric = registrar(METRICS)


#: modules that register further metrics when imported (if they exist)
METRIC_MODULES = ("cosim.scenario_metrics", "cosim.hop_metrics")


def _load_metric_modules() -> None:
    import importlib

    for mod in METRIC_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise


def compute_metrics(run: RunData, names: list[str],
                    options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``{name: fn(run, options)}`` for each requested metric; a failing metric reports its
    error instead of hiding the run's other results."""
    _load_metric_modules()
    out: dict[str, Any] = {}
    for name in names:
        fn = METRICS.get(name)
        if fn is None:
            out[name] = {"error": f"unknown metric {name!r}; known: {', '.join(METRICS)}"}
            continue
        try:
            out[name] = fn(run, options or {})
        except Exception as exc:
            log.error("metric %s failed: %s", name, exc)
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


@register_metric("basic")
def basic_metrics(run: RunData, options: Mapping[str, Any]) -> dict[str, Any]:
    """Body height, attitude and drift over the run (after ``settle_time``, default 1 s)."""
    if not run.has("q[6]"):  # not the quadruped's layout (a 2D leg has q[1..5])
        return {}
    r = run.results
    t = r["time"]
    settle = float(options.get("settle_time", 1.0))
    m = t >= min(settle, t[-1])
    out = {
        "duration": float(t[-1] - t[0]),
        "mean_height": float(np.mean(r["q[3]"][m])),
        "min_height": float(np.min(r["q[3]"])),
        "max_abs_roll": float(np.max(np.abs(r["q[4]"][m]))),
        "max_abs_pitch": float(np.max(np.abs(r["q[5]"][m]))),
        "horizontal_drift": float(np.hypot(r["q[1]"][-1] - r["q[1]"][0],
                                           r["q[2]"][-1] - r["q[2]"][0])),
        "final_yaw": float(r["q[6]"][-1]),
    }
    fz = [f"grf[{3 * i + 3}]" for i in range(4)]
    if all(run.has(n) for n in fz):
        out["mean_total_fz"] = float(np.mean(sum(r[n][m] for n in fz)))
    return out
