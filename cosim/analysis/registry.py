"""The metric registry: metric functions by name, and the decorator that fills a registry.

A metric is ``fn(run, options) -> {name: value}`` on a finished run's results
(:class:`cosim.results.reading.RunData`); :mod:`cosim.analysis.metrics` imports every
module that registers one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quadcosim.cosim.results.reading import RunData

MetricFn = Callable[["RunData", Mapping[str, Any]], dict[str, Any]]
#: name -> function(run, options) -> {metric: value}
METRICS: dict[str, MetricFn] = {}


def registrar(table: dict[str, Any]) -> Callable[[str], Callable[[Any], Any]]:
    """``register(name)``: a decorator that puts the function it decorates into ``table``
    under ``name`` (the metric and target registries)."""

    def register(name: str) -> Callable[[Any], Any]:
        def deco(fn: Any) -> Any:
            old = table.get(name)
            if old is not None and _where(old) != _where(fn):  # the same module imported
                raise ValueError(f"{name!r} is registered twice: by {_where(old)} and by "
                                 f"{_where(fn)}")
            table[name] = fn
            return fn

        return deco

    return register


def _where(fn: Any) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


#: decorator: register a metric function under a name
register_metric = registrar(METRICS)
