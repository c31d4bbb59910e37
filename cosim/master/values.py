"""Values the master sets: a configured value (start value, event, input signal) converted to
the type of its FMI variable, or a :class:`~cosim.errors.ConfigError` naming unit, variable
and source.

Each value is checked against the type the variable has in its own standard
(:func:`fmi_type`): an FMI 2.0 Integer or Enumeration is an fmi2Integer (int32); an FMI 3.0
Int8 .. UInt64 has its own range, an FMI 3.0 Enumeration is an Int64; a Float32 takes a finite
number within its range and is rounded to its nearest Float32 (the value the FMU gets, and
the one the master records); a String must be UTF-8 without NUL characters (it goes to the
FMU as a C string); a Binary is bytes, or hex text: two hex digits a byte (``"00ff1a"``;
spaces between bytes and a leading ``0x`` are allowed, ``""`` is no bytes).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.errors import ConfigError

if TYPE_CHECKING:
    from fmpy.model_description import ScalarVariable

#: integer type -> its range (FMI 2.0 Integer and Enumeration: fmi2Integer, a C int)
INT_RANGES: dict[str, tuple[int, int]] = {
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
    "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
    "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1), "Integer": (-2**31, 2**31 - 1)}
#: the largest finite Float32
FLOAT32_MAX = float(np.finfo(np.float32).max)


def fmi_type(v: Any) -> str:
    """The type of ``v`` in its own standard: an FMI 3.0 element's FMI 3.0 type
    (``Float32``, ``UInt64``, ``Enumeration``, ...), else the FMI 2.0 type."""
    return getattr(v, "fmi3_type", None) or v.type


def value_range(v: Any) -> tuple[float, float] | None:
    """The values ``v`` can hold as ``(lowest, highest)``: integers (Enumerations too) and
    Float32; None for a type with no narrower range than the master's buffer (Float64,
    Boolean, String, Binary)."""
    t = fmi_type(v)
    if t == "Enumeration":
        return INT_RANGES["Int64" if getattr(v, "fmi3_type", None) else "Integer"]
    if t == "Float32":
        return (-FLOAT32_MAX, FLOAT32_MAX)
    return INT_RANGES.get(t)


def range_text(v: Any) -> str:
    """``"Int8 (-128 .. 127)"``: the type of ``v`` and its range, for messages."""
    rng = value_range(v)
    t = fmi_type(v)
    if rng is None:
        return t
    if t == "Float32":
        return f"{t} (finite, |x| <= {FLOAT32_MAX!r})"
    return f"{t} ({rng[0]} .. {rng[1]})"


def parse_hex(text: str) -> bytes:
    """Hex text as bytes: two hex digits a byte, spaces between bytes and a leading ``0x``
    allowed; raises ValueError."""
    s = text.strip()
    if s[:2].lower() == "0x":
        s = s[2:]
    return bytes.fromhex(s)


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
        x = float(value)
        if fmi_type(v) == "Float32" and math.isfinite(x):
            if abs(x) > FLOAT32_MAX:
                raise ConfigError(f"{where}: out of range of {range_text(v)}")
            x = float(np.float32(x))  # what the FMU gets
        return x
    if kind in ("Integer", "Enumeration"):
        items = {str(i.name): int(i.value) for i in getattr(v.declaredType, "items", None) or ()}
        if kind == "Enumeration" and isinstance(value, str) and value in items:
            return items[value]  # an item by name
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer ({fmi_type(v)})")
        lo, hi = value_range(v) or (-math.inf, math.inf)
        if not lo <= value <= hi:
            raise ConfigError(f"{where}: out of range of {range_text(v)}")
        if kind == "Enumeration" and items and value not in items.values():
            raise ConfigError(f"{where}: not an item of {v.declaredType.name} ("
                              + ", ".join(f"{n} = {x}" for n, x in items.items()) + ")")
        return int(value)
    if kind == "Boolean":
        if isinstance(value, bool):
            return value
        if value in (0, 1):
            return bool(value)
        raise ConfigError(f"{where}: expected true or false (Boolean)")
    if kind == "String":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string")
        return check_string(where, value)
    if kind == "Binary":
        if isinstance(value, bytes | bytearray):
            return bytes(value)
        if isinstance(value, str):
            try:
                return parse_hex(value)
            except ValueError:
                pass
        raise ConfigError(f"{where}: expected hex text (Binary: two hex digits a byte, "
                          "e.g. \"00ff1a\")")
    raise ConfigError(f"{where}: variables of type {kind} cannot be set")


def check_string(where: str, value: str) -> str:
    """``value`` if it can go to an FMU as a String (UTF-8, no NUL); else a
    :class:`ConfigError` starting with ``where``."""
    if "\0" in value:
        raise ConfigError(f"{where}: a String cannot hold the NUL character (it goes to the "
                          "FMU as a C string)")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ConfigError(f"{where}: not encodable as UTF-8 ({exc.reason} at position "
                          f"{exc.start})") from None
    return value
