"""Values the master sets: a configured value (start value, event) converted to the type of
its FMI variable, or a :class:`~cosim.errors.ConfigError` naming unit, variable and source."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from cosim.errors import ConfigError

if TYPE_CHECKING:
    from fmpy.model_description import ScalarVariable


def convert_start(unit: str, v: ScalarVariable, value: Any, source: str = "start value") -> Any:
    """Convert a start value for variable ``v`` of ``unit``; raise :class:`ConfigError`."""
    where = f"unit '{unit}': {source} {v.name} = {value!r}"
    kind = v.type
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number (Real)")
        if math.isnan(value) or (math.isinf(value) and v.causality != "parameter"):
            # a parameter may be infinite (ground.mu = inf: no friction limit)
            raise ConfigError(f"{where}: expected a finite number (Real)"
                              + ("" if v.causality == "parameter" else
                                 "; only a parameter may be inf"))
        return float(value)
    if kind in ("Integer", "Enumeration"):
        items = {str(i.name): int(i.value) for i in getattr(v.declaredType, "items", None) or ()}
        if kind == "Enumeration" and isinstance(value, str) and value in items:
            return items[value]  # an item by name
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer ({kind})")
        if kind == "Enumeration" and items and value not in items.values():
            raise ConfigError(f"{where}: not an item of {v.declaredType.name} ("
                              + ", ".join(f"{n} = {x}" for n, x in items.items()) + ")")
        return value
    if kind == "Boolean":
        if isinstance(value, bool):
            return value
        if value in (0, 1):
            return bool(value)
        raise ConfigError(f"{where}: expected true or false (Boolean)")
    if kind == "String":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string")
        return value
    raise ConfigError(f"{where}: variables of type {kind} cannot be set")

