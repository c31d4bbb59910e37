"""What every configuration file reader shares: finding a file by name, reading TOML, and the
checks whose messages name the file, the key, the value and what was expected.

System descriptions (:mod:`cosim.config.system`), scenarios (:mod:`cosim.config.scenario`) and
sweep specifications (:mod:`cosim.config.sweep`) are read with these.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadcosim.cosim.errors import ConfigError


def find_file(name_or_path: str | Path, folder: Path, what: str) -> Path:
    """An existing file, or a name in ``folder`` (``.toml`` optional).

    Raises
    ------
    ConfigError
        Naming the known files of ``folder``.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    for cand in (folder / p, folder / f"{p}.toml"):
        if cand.is_file():
            return cand
    known = sorted(q.stem for q in folder.glob("*.toml"))
    raise ConfigError(f"{what} {str(name_or_path)!r}: no such file, and no {what} of that name "
                      f"in {folder} (known: {', '.join(known) or 'none'})")


def read_toml(path: Path, what: str = "") -> dict[str, Any]:
    """Parse a TOML file; a missing file or bad TOML is a :class:`ConfigError` naming it."""
    label = f"{what} {path}".strip()
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{label} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{label}: not valid TOML: {exc}") from None


def check_keys(table: Mapping[str, Any], allowed: set[str] | frozenset[str], where: str,
               required: tuple[str, ...] = ()) -> None:
    """Refuse keys of ``table`` that are not in ``allowed`` and missing ``required`` ones."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; expected "
                          f"{', '.join(sorted(allowed))}")
    missing = [k for k in required if k not in table]
    if missing:
        raise ConfigError(f"{where}: missing key(s) {', '.join(missing)}")


def table(value: Any, where: str, what: str = "a table") -> Mapping[str, Any]:
    """``value`` if it is a table (``what`` describes it in the message)."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be {what}, got {value!r}")
    return value


def tables(value: Any, where: str) -> list[Mapping[str, Any]]:
    """``value`` if it is an array of tables (``[[name]]`` in TOML)."""
    if not isinstance(value, list):
        raise ConfigError(f"{where} must be an array of tables, got {value!r}")
    for i, item in enumerate(value):
        table(item, f"{where}[{i}]")
    return value


def number(value: Any, where: str, positive: bool = False, minimum: float | None = None
           ) -> float:
    """A finite number (``positive``: > 0; ``minimum``: >= it)."""
    bad = isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
    bad = bad or (positive and value <= 0) or (minimum is not None and value < minimum)
    if bad:
        bound = " > 0" if positive else (f" >= {minimum:g}" if minimum is not None else "")
        raise ConfigError(f"{where} = {value!r}: expected a finite number{bound}")
    return float(value)


def integer(value: Any, where: str, minimum: int | None = None) -> int:
    """An integer (``minimum``: >= it)."""
    if isinstance(value, bool) or not isinstance(value, int) or (
            minimum is not None and value < minimum):
        raise ConfigError(f"{where} = {value!r}: expected an integer"
                          + (f" >= {minimum}" if minimum is not None else ""))
    return value


def boolean(value: Any, where: str) -> bool:
    """``true`` or ``false``."""
    if not isinstance(value, bool):
        raise ConfigError(f"{where} = {value!r}: expected true or false")
    return value


def string(value: Any, where: str) -> str:
    """A string."""
    if not isinstance(value, str):
        raise ConfigError(f"{where} = {value!r}: expected a string")
    return value


def names(value: Any, where: str) -> list[str]:
    """A list of strings (metric names, unit names)."""
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ConfigError(f"{where} = {value!r}: expected a list of names")
    return value


def split_target(target: str, source: str) -> tuple[str, str]:
    """``"plant.initial.q[4]"`` -> ``("plant", "initial.q[4]")`` (unit = up to the first dot)."""
    unit, dot, var = target.partition(".")
    if not dot or not unit or not var:
        raise ConfigError(f"{source} {target!r}: expected UNIT.VARIABLE (e.g. plant.initial.q[4])")
    return unit, var


def parse_value(text: str) -> Any:
    """A command-line value as TOML would read it (``1e-3``, ``true``, ``"abc"``), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(item: str, source: str = "--set") -> tuple[str, Any]:
    """``"UNIT.NAME=VALUE"`` (a ``--set`` argument) -> ``("UNIT.NAME", value)``."""
    target, eq, value = item.partition("=")
    if not eq or not target.strip():
        raise ConfigError(f"{source} {item!r}: expected UNIT.NAME=VALUE")
    return target.strip(), parse_value(value.strip())
