"""Parameters as data: the TOML files in this folder and the one loader that reads them.

Every parameter file is a set of ``[section]`` tables whose entries are inline tables::

    [body]
    mass = { value = 10.0, unit = "kg", doc = "main body mass (thesis param.mainBody.m)" }

The schema of a file is a frozen dataclass owned by the part that uses it
(``plant.quadruped.params.MechParams``, ``controller.params.RaibertParams``, ...). Each leaf field
is
declared with :func:`param`, which records its unit, its constraint and (for vectors) its
length. :func:`load` rejects unknown sections and keys, missing keys, wrong types, wrong units
and values that break a constraint, always with a :class:`ParameterError` that names the file,
the key, the value and what was expected.

Vector entries are named as the FMUs and ``--set`` name them, 1-based: ``initial.q[3]`` is
``initial.q[2]`` in Python. This package ships inside the FMUs, so it imports nothing of
``cosim``; its messages follow those of ``cosim.config.files`` (``KEY = VALUE: expected ...``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

PARAMS_DIR = Path(__file__).resolve().parent

T = TypeVar("T")

#: constraint name -> (predicate on a float, what a float must be, what an integer must be)
_CHECKS: dict[str, tuple[Callable[[float], bool], str, str]] = {
    "any": (lambda v: math.isfinite(v), "a finite number", "an integer"),
    "positive": (lambda v: math.isfinite(v) and v > 0.0, "a finite number > 0",
                 "an integer > 0"),
    "nonnegative": (lambda v: math.isfinite(v) and v >= 0.0, "a finite number >= 0",
                    "an integer >= 0"),
    "unit_interval": (lambda v: 0.0 <= v <= 1.0, "a number in [0, 1]",
                      "an integer in [0, 1]"),
    "nonnegative_or_inf": (lambda v: v >= 0.0, "a number >= 0 or inf", "an integer >= 0"),
}


class ParameterError(ValueError):
    """A parameter file or override is wrong; the message names file, key, value, expectation."""


def param(
    unit: str,
    check: str = "positive",
    length: int | None = None,
    kind: type = float,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare a leaf parameter of a schema dataclass.

    Parameters
    ----------
    unit : str
        SI unit the file must state (``"-"`` for dimensionless).
    check : str
        One of ``any``, ``positive``, ``nonnegative``, ``unit_interval``,
        ``nonnegative_or_inf`` (TOML ``inf`` allowed); applied to every element of a vector.
    length : int, optional
        Vector length; ``None`` for a scalar.
    kind : type
        ``float`` (ints are accepted and converted), ``int``, ``bool`` or ``str``.
    choices : tuple of str, optional
        Allowed values of a ``str`` parameter.
    """
    if check not in _CHECKS:
        raise ValueError(f"unknown check {check!r}")
    return dataclasses.field(
        metadata={"unit": unit, "check": check, "length": length, "kind": kind,
                  "choices": choices}
    )


def _is_section(f: dataclasses.Field) -> bool:
    return "unit" not in f.metadata


def _convert_leaf(where: str, f: dataclasses.Field, raw: Any) -> Any:
    """The checked value of leaf ``f`` from ``raw`` (``where`` names it in messages)."""
    md = f.metadata
    kind, length = md["kind"], md["length"]
    pred, float_words, int_words = _CHECKS[md["check"]]
    if kind is bool:
        if not isinstance(raw, bool):
            raise ParameterError(f"{where} = {raw!r}: expected true or false")
        return raw
    if kind is str:
        if not isinstance(raw, str) or (md["choices"] and raw not in md["choices"]):
            raise ParameterError(f"{where} = {raw!r}: expected one of {md['choices']}")
        return raw
    if kind is int:
        if not isinstance(raw, int) or isinstance(raw, bool) or not pred(float(raw)):
            raise ParameterError(f"{where} = {raw!r}: expected {int_words}")
        return raw

    def number(x: Any, label: str) -> float:
        if isinstance(x, bool) or not isinstance(x, int | float) or not pred(float(x)):
            raise ParameterError(f"{label} = {x!r}: expected {float_words} ({md['unit']})")
        return float(x)

    if length is None:
        return number(raw, where)
    if not isinstance(raw, list | tuple) or len(raw) != length:
        raise ParameterError(f"{where} = {raw!r}: expected a list of {length} numbers")
    return tuple(number(x, f"{where}[{i + 1}]") for i, x in enumerate(raw))


def _build(cls: type[T], table: Mapping[str, Any], where: str, source: str) -> T:
    if not isinstance(table, Mapping):
        raise ParameterError(f"{source}: [{where}] must be a table, got {table!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ParameterError(
            f"{source}: unknown key(s) {', '.join(repr(k) for k in unknown)} in "
            f"[{where or 'top level'}]; expected keys: {', '.join(fields)}"
        )
    missing = [k for k in fields if k not in table]
    if missing:
        raise ParameterError(
            f"{source}: missing key(s) {', '.join(missing)} in [{where or 'top level'}]"
        )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        key = f"{where}.{name}" if where else name
        raw = table[name]
        if _is_section(f):
            values[name] = _build(f.type if isinstance(f.type, type) else _resolve(cls, f),
                                  raw, key, source)
            continue
        label = f"{source}: {key}"
        if not isinstance(raw, Mapping) or "value" not in raw:
            raise ParameterError(
                f"{label} = {raw!r}: expected an inline table "
                f"{{ value = ..., unit = \"{f.metadata['unit']}\", doc = \"...\" }}"
            )
        extra = sorted(set(raw) - {"value", "unit", "doc"})
        if extra:
            raise ParameterError(f"{label}: unknown key(s) {', '.join(repr(k) for k in extra)}; "
                                 "expected keys: value, unit, doc")
        unit = raw.get("unit", None)
        if unit != f.metadata["unit"]:
            raise ParameterError(
                f"{label}: unit {unit!r}, expected {f.metadata['unit']!r} (SI units throughout)"
            )
        values[name] = _convert_leaf(label, f, raw["value"])
    try:
        return cls(**values)
    except ParameterError as exc:  # raised by a schema's __post_init__ cross-checks
        raise ParameterError(f"{source}: {exc}") from None


def _resolve(cls: type, f: dataclasses.Field) -> type:
    hints = get_type_hints(cls)
    return hints[f.name]


def load(path: str | Path, schema: type[T]) -> T:
    """Read ``path`` into an instance of the frozen dataclass ``schema``.

    Raises
    ------
    ParameterError
        For a missing or unreadable file and for every content problem.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(f"parameter file {path} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file {path}: not valid TOML: {exc}") from None
    return _build(schema, data, "", str(path))


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Map a loaded schema instance to ``{"section.key": value}`` (vectors stay tuples)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(v):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def leaf_metadata(schema: type, prefix: str = "") -> dict[str, Mapping[str, Any]]:
    """``{"section.key": field metadata}`` for every leaf of a schema class."""
    hints = get_type_hints(schema)
    out: dict[str, Mapping[str, Any]] = {}
    for f in dataclasses.fields(schema):
        key = f"{prefix}{f.name}"
        if _is_section(f):
            out.update(leaf_metadata(hints[f.name], key + "."))
        else:
            out[key] = f.metadata
    return out


def docs(path: str | Path) -> dict[str, str]:
    """``{"section.key": doc string}`` as written in a parameter file (for FMU descriptions)."""
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    out: dict[str, str] = {}

    def walk(table: Mapping[str, Any], prefix: str) -> None:
        for k, v in table.items():
            if isinstance(v, Mapping) and "value" in v:
                out[prefix + k] = str(v.get("doc", ""))
            elif isinstance(v, Mapping):
                walk(v, prefix + k + ".")

    walk(data, "")
    return out


def replace(obj: T, overrides: Mapping[str, Any], source: str = "override") -> T:
    """Return a copy of ``obj`` with ``{"section.key": value}`` overrides applied and checked.

    A vector entry can be set alone by its FMI variable name, 1-based as in ``--set``:
    ``"initial.q[3]"`` sets ``obj.initial.q[2]``. Each value is checked on its own as it is
    applied; the cross-checks of the schemas (``__post_init__``) run once on the result, so
    entries that must agree (a count and its list) can be set in any order.
    """
    values = flatten(obj)
    for key, value in overrides.items():
        name, new = _override(obj, key, value, source, key, values, "")
        values[name] = new
    return _rebuild(type(obj), values, "", source)


def _override(obj: Any, key: str, value: Any, source: str, full: str,
              values: Mapping[str, Any], prefix: str) -> tuple[str, Any]:
    """The flat name and checked value of one override of schema instance ``obj``."""
    head, _, rest = key.partition(".")
    index = None  # 1-based, as in the FMI variable name
    if not rest and head.endswith("]") and "[" in head:
        head, idx = head[:-1].split("[", 1)
        if not idx.isdigit():
            raise ParameterError(f"{source}: {full!r}: expected NAME[i] with i = 1, 2, ...")
        index = int(idx)
    fields = {f.name: f for f in dataclasses.fields(obj)}
    if head not in fields:
        raise ParameterError(
            f"{source}: unknown parameter {full!r}; expected one of {', '.join(fields)}"
        )
    f = fields[head]
    if _is_section(f):
        if not rest:
            raise ParameterError(f"{source}: {full!r} is a section, not a parameter")
        return _override(getattr(obj, head), rest, value, source, full, values,
                         f"{prefix}{head}.")
    if rest:
        raise ParameterError(f"{source}: {full!r}: {head!r} has no sub-parameter {rest!r}")
    name = prefix + head
    if index is not None:
        n = f.metadata["length"]
        if n is None:
            raise ParameterError(f"{source}: {full!r}: {head!r} is not a vector")
        if not 1 <= index <= n:
            raise ParameterError(f"{source}: {full!r}: index out of range 1..{n}")
        current = list(values[name])
        current[index - 1] = value
        value = current
    return name, _convert_leaf(f"{source}: {full.partition('[')[0]}", f, value)


def _rebuild(cls: type[T], values: Mapping[str, Any], prefix: str, source: str) -> T:
    """An instance of schema ``cls`` from flat ``values`` (cross-checks run here, once)."""
    kwargs = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if _is_section(f):
            sub = f.type if isinstance(f.type, type) else _resolve(cls, f)
            kwargs[f.name] = _rebuild(sub, values, f"{prefix}{f.name}.", source)
        else:
            kwargs[f.name] = values[prefix + f.name]
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
