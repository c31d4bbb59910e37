"""Metrics of a finished run, by name: ``summary.json`` gets ``metrics[name] = fn(run, options)``.

A scenario lists the ones it wants (``metrics = ["basic", ...]``). ``basic`` (height, attitude,
drift: :mod:`cosim.analysis.basic`), the scenario metrics (stride peaks, recovery times,
targets met: :mod:`cosim.analysis.scenario_metrics`) and the planar hopper's
(:mod:`cosim.analysis.hop_metrics`) register themselves in :data:`~cosim.analysis.registry.METRICS`
when imported, as they are here.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from quadcosim.cosim.analysis import basic, hop_metrics, scenario_metrics
from quadcosim.cosim.analysis.registry import METRICS

if TYPE_CHECKING:
    from quadcosim.cosim.results.reading import RunData

log = logging.getLogger(__name__)

#: the modules whose metrics are registered (imported for that)
METRIC_MODULES = (basic, hop_metrics, scenario_metrics)


def compute_metrics(run: RunData, names: list[str],
                    options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``{name: fn(run, options)}`` for each requested metric; a failing metric reports its
    error instead of hiding the run's other results."""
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
