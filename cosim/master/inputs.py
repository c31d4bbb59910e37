"""Input signals from a CSV file for unconnected inputs (``quadcosim run --input FILE.csv``).

The file: a header row, ``time`` (s) first, then one column per input named
``unit.variable`` (the bare variable name is enough when exactly one unit has an unconnected
input of that name); one row per sample, times non-decreasing. Fields may be quoted (String
inputs must be when they contain commas). Two rows with the same time are a jump: from that
time on the second row's value holds.

The master sets every driven input at each communication point t_n (in initialization mode
at t0), the way FMPy's ``simulate_fmu(input=...)`` does: a continuous Real input is
interpolated linearly between samples; discrete Reals, Integers, Enumerations, Booleans,
Strings and Binaries hold the value of the last sample at or before t_n. Before the first
sample the first value holds, after the last the last.

The fields, by the input's type (:mod:`cosim.master.values` says what each type holds):
Reals (FMI 3.0 Float64 and Float32) a finite number (a Float32 rounded to its nearest
Float32, as FMPy rounds it); Integers (FMI 3.0 Int8 .. UInt64) an integer in the type's range,
read exactly (``18446744073709551615`` for a UInt64; an integral number such as ``3.0`` is
taken too); Enumerations an item's integer or name; Booleans ``0``/``1``/``true``/``false``;
Strings the text as it is (UTF-8, quoted when it holds commas, quotes or line breaks); Binary
values hex text, two hex digits a byte (``00ff1a``; ``""`` is no bytes).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.port import value_kind
from quadcosim.cosim.master.values import (
    FLOAT32_MAX,
    check_string,
    fmi_type,
    parse_hex,
    range_text,
    value_range,
)

if TYPE_CHECKING:
    from quadcosim.cosim.fmi.unit import Unit
    from quadcosim.cosim.master.core import Master

#: two sample times closer than this (relative, at least 1e-12 s) are the same time
TIME_RTOL = 1e-9


@dataclass
class InputTable:
    """The parsed file: sample times and the raw text of each column.

    Attributes
    ----------
    path : Path
        The CSV file (for messages).
    times : ndarray
        Sample times (s), non-decreasing.
    columns : dict
        Column name -> the fields of that column, one per sample.
    """

    path: Path
    times: np.ndarray
    columns: dict[str, list[str]]

    @classmethod
    def from_csv(cls, path: str | Path) -> InputTable:
        """Read an input file.

        Raises
        ------
        ConfigError
            Missing file, no ``time`` column first, ragged rows, times that are not finite
            numbers or that decrease (naming the row).
        """
        path = Path(path)
        try:
            with open(path, encoding="utf-8", newline="") as f:
                rows = [r for r in csv.reader(f) if r]
        except FileNotFoundError:
            raise ConfigError(f"input file {path} not found") from None
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise ConfigError(f"input file {path}: not readable as CSV: {exc}") from None
        if len(rows) < 2:
            raise ConfigError(f"input file {path}: expected a header and at least one row")
        header = [h.strip() for h in rows[0]]
        if header[0] != "time" or len(header) < 2:
            raise ConfigError(f"input file {path}: the first column must be 'time' followed "
                              f"by unit.variable columns; header is {header}")
        times = []
        for k, row in enumerate(rows[1:], start=2):
            if len(row) != len(header):
                raise ConfigError(f"input file {path} line {k}: {len(row)} fields, the header "
                                  f"has {len(header)}")
            try:
                t = float(row[0])
            except ValueError:
                t = math.nan
            if not math.isfinite(t):
                raise ConfigError(f"input file {path} line {k}: time = {row[0]!r}: expected a "
                                  "finite number (s)")
            if times and t < times[-1]:
                raise ConfigError(f"input file {path} line {k}: time {t!r} s is before the "
                                  f"previous row's {times[-1]!r} s; times must not decrease")
            times.append(t)
        cols = {name: [r[j] for r in rows[1:]] for j, name in enumerate(header) if j}
        return cls(path, np.array(times), cols)

    # ---------------------------------------------------------------- binding
    def bind(self, master: Master) -> list[tuple[Unit, str, list[str], Callable]]:
        """Check every column against the master's units and connections.

        Returns
        -------
        list of (unit, call kind, variable names, signal)
            ``signal(t)`` gives the values of those variables at time ``t`` (s).

        Raises
        ------
        ConfigError
            A column names no unit or variable, a variable that is not an input, an input
            driven by a connection, or holds a value of the wrong type (naming the line).
        """
        driven = master.driven_inputs
        groups: dict[tuple[str, str], list[tuple[str, np.ndarray | list, bool, bool]]] = {}
        for col, fields in self.columns.items():
            unit, var = self._target(col, master, driven)
            v = master.units[unit].variables[var]
            values = [self._convert(col, v, x, k) for k, x in enumerate(fields, start=2)]
            linear = v.type == "Real" and v.variability == "continuous"
            data = np.array(values, dtype=float) if v.type == "Real" else values
            float32 = fmi_type(v) == "Float32"  # interpolated values rounded as set
            groups.setdefault((unit, value_kind(v)), []).append((var, data, linear, float32))
        out = []
        for (unit, kind), items in groups.items():
            out.append((master.units[unit], kind, [item[0] for item in items],
                        self._signal(items)))
        return out

    def _target(self, col: str, master: Master, driven: set) -> tuple[str, str]:
        where = f"input file {self.path}: column {col!r}"
        unit, dot, var = col.partition(".")
        if not (dot and unit in master.units):
            free = [(u.name, col) for u in master.units.values()
                    if col in u.variables and u.variables[col].causality == "input"
                    and (u.name, col) not in driven]
            if len(free) != 1:
                raise ConfigError(f"{where}: expected UNIT.VARIABLE with a unit of "
                                  f"{', '.join(master.units)}"
                                  + (f" ({len(free)} units have an unconnected input of that "
                                     "name)" if free else ""))
            unit, var = free[0]
        v = master.units[unit].variable(var)
        if v.causality != "input":
            raise ConfigError(f"{where}: {unit}.{var} is a {v.causality}; input signals drive "
                              "inputs")
        if (unit, var) in driven:
            raise ConfigError(f"{where}: {unit}.{var} is driven by a connection")
        return unit, var

    def _convert(self, col: str, v: Any, text: str, line: int) -> Any:
        where = f"input file {self.path} line {line}, column {col!r}: {text!r}"
        s = text.strip()
        t = fmi_type(v)
        try:
            if v.type == "Real":
                x = float(s)
                if not math.isfinite(x):
                    raise ValueError
                if t == "Float32":
                    if abs(x) > FLOAT32_MAX:
                        raise OverflowError
                    x = float(np.float32(x))  # as FMPy rounds it
                return x
            if v.type in ("Integer", "Enumeration"):
                items = {str(i.name): int(i.value)
                         for i in getattr(v.declaredType, "items", None) or ()}
                if v.type == "Enumeration" and s in items:
                    return items[s]
                try:
                    x = int(s, 10)  # exact, also beyond 2^53
                except ValueError:
                    f = float(s)
                    if not f.is_integer():
                        raise
                    x = int(f)
                lo, hi = value_range(v) or (-math.inf, math.inf)
                if not lo <= x <= hi:
                    raise OverflowError
                return x
            if v.type == "Boolean":
                low = s.lower()
                if low in ("1", "1.0", "true"):
                    return True
                if low in ("0", "0.0", "false"):
                    return False
                raise ValueError
            if v.type == "Binary":
                return parse_hex(text)
        except OverflowError:
            raise ConfigError(f"{where}: out of range of {range_text(v)} for {v.name}") from None
        except ValueError:
            expected = ("a finite number" if v.type == "Real" else
                        "hex text (two hex digits a byte)" if t == "Binary" else
                        f"a {t} value")
            raise ConfigError(f"{where}: expected {expected} for {v.name}") from None
        return check_string(where, text)

    def _signal(self, items: list) -> Callable[[float], list]:
        times = self.times
        n = len(times)

        def at(t: float) -> list:
            tol = TIME_RTOL * max(abs(t), 1e-3)
            i = int(np.searchsorted(times, t + tol, side="right"))  # rows at or before t
            out = []
            for _, data, linear, float32 in items:
                if i == 0:
                    x = data[0]
                elif i == n or not linear or abs(times[i - 1] - t) <= tol:
                    x = data[i - 1]
                else:
                    ta, tb = times[i - 1], times[i]
                    w = (t - ta) / (tb - ta)
                    x = data[i - 1] + w * (data[i] - data[i - 1])
                    if float32:
                        x = np.float32(x)
                out.append(float(x) if linear else x)
            return out

        return at
