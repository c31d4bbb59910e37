"""The master's exchange buffers, built once before initialization (no FMI call here).

Every unit's outputs of one kind (:func:`~cosim.fmi.port.value_kind`: Real, Integer, UInt64,
Boolean, String, Binary) go to one output :class:`~cosim.fmi.port.Port`; its connected inputs
of one kind to one input port, filled from the output buffers by index arrays (the gathers);
its unconnected inputs are held by the master at the values it set (free inputs), so it never
reads an input back (FMI 2.0 allows no fmi2Get of an input before the end of initialization).

A gather converts between the buffers' types (Float32 and Float64 are both Reals, every
integer type and Enumeration an Integer, UInt64 its own kind; FMI 2.0 and 3.0 Booleans), and
where an input's type holds fewer values than its source's (an Int64 into an Int8 or an FMI
2.0 Integer, a UInt64 into an Int64, a Float64 into a Float32) it first checks the values
(:class:`RangeCheck`): a value out of range stops the run with a one-line error naming the
connection, the value, the time and the range; it is never wrapped or cut.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.fmi.binding import C_TYPES
from quadcosim.cosim.fmi.fmu_file import start_value
from quadcosim.cosim.fmi.port import KINDS, VALUE_DTYPES, Port, value_kind
from quadcosim.cosim.fmi.unit3 import Port3, Unit3
from quadcosim.cosim.master.values import convert_start, fmi_type, value_range

if TYPE_CHECKING:
    from quadcosim.cosim.config.system import Connection, SystemConfig
    from quadcosim.cosim.fmi.unit import Unit


#: the kinds recorded in results.csv / results.npy
NUMERIC_KINDS = ("Real", "Integer", "UInt64", "Boolean")
#: the kinds recorded in strings.csv (Binary values as hex text)
TEXT_KINDS = ("String", "Binary")

#: kind -> ports of one unit
Ports = dict[str, Port]


class RangeCheck:
    """The values a gather copies into inputs whose types hold fewer values than their
    sources' (:func:`make_ports` makes one only for such a gather).

    ``lo``, ``hi``: per copied value, the input's range within what the source buffer's type
    holds (in that type, so the comparison is exact); calling it with the source buffer
    raises :class:`~cosim.errors.CosimError` for the first value out of range.
    """

    def __init__(self, unit: Unit, src_idx: np.ndarray, dtype: np.dtype, ranges: list,
                 labels: list[str], types: list[str]) -> None:
        self.unit, self.src_idx = unit, src_idx
        if dtype.kind == "f":
            lo = [-np.inf if r is None else r[0] for r in ranges]
            hi = [np.inf if r is None else r[1] for r in ranges]
        else:
            info = np.iinfo(dtype)
            lo = [info.min if r is None else max(r[0], info.min) for r in ranges]
            hi = [info.max if r is None else min(r[1], info.max) for r in ranges]
        self.lo, self.hi = np.array(lo, dtype=dtype), np.array(hi, dtype=dtype)
        self.labels, self.types = labels, types

    def __call__(self, src: np.ndarray) -> None:
        values = src[self.src_idx]
        bad = (values < self.lo) | (values > self.hi)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            t = self.unit.time
            at = "" if t is None else f" at t = {t:.9g} s"
            raise CosimError(f"connection {self.labels[k]}: value {values[k].item()!r}{at} "
                             f"is out of range of the input's type {self.types[k]}; values "
                             "are never wrapped or cut")


#: (source buffer, source indices, input buffer, input indices or None for all, range check
#: or None)
Gather = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, RangeCheck | None]
#: unit -> call kind -> (unconnected input names, their values)
FreeInputs = dict[str, dict[str, tuple[list[str], np.ndarray]]]
#: (unit, call kind, input names, their positions in the free inputs, signal(t) -> values)
InputGroup = tuple["Unit", str, list[str], list[int], Callable]


def make_port(u: Unit, kind: str, names: list[str], direction: str) -> Port | Port3:
    """The exchange buffer of ``names`` of ``u`` (one call type; ``direction`` "in"/"out"):
    a :class:`~cosim.fmi.unit3.Port3` for an FMI 3.0 unit."""
    return (Port3 if isinstance(u, Unit3) else Port)(u, kind, names, direction)


def make_ports(units: dict[str, Unit], connections: Sequence[Connection],
               ) -> tuple[dict[str, Ports], dict[str, Ports],
                          dict[str, tuple[list[Gather], list[Port]]]]:
    """Output ports, input ports and gathers (unit -> (gathers, its input ports)) of the
    instantiated ``units``, value references resolved once."""
    out_ports: dict[str, Ports] = {}
    in_ports: dict[str, Ports] = {}
    all_gathers: dict[str, tuple[list[Gather], list[Port]]] = {}
    by_dst: dict[tuple[str, str], list[Connection]] = {}
    for c in connections:
        kind = value_kind(units[c.dst_unit].variables[c.dst_var])
        by_dst.setdefault((c.dst_unit, kind), []).append(c)
    for u in units.values():
        out_ports[u.name] = {}
        for kind in KINDS:
            names = [v.name for v in u.outputs() if value_kind(v) == kind]
            if names:
                out_ports[u.name][kind] = make_port(u, kind, names, "out")
    for u in units.values():
        in_ports[u.name] = {}
        gathers: list[Gather] = []
        for kind in KINDS:
            conns = by_dst.get((u.name, kind), [])
            if not conns:
                continue
            port = make_port(u, kind, [c.dst_var for c in conns], "in")
            in_ports[u.name][kind] = port
            by_src: dict[tuple[str, str], list[int]] = {}
            for i, c in enumerate(conns):
                sv = units[c.src_unit].variables[c.src_var]
                by_src.setdefault((c.src_unit, value_kind(sv)), []).append(i)
            for (src_name, src_kind), dst_idx in by_src.items():
                src_port = out_ports[src_name][src_kind]
                pos = {nm: k for k, nm in enumerate(src_port.names)}
                src_idx = np.array([pos[conns[i].src_var] for i in dst_idx], dtype=np.intp)
                whole = len(by_src) == 1
                check = _range_check(units, [conns[i] for i in dst_idx], src_port.values,
                                     src_idx)
                gathers.append((src_port.values, src_idx, port.values,
                                None if whole else np.array(dst_idx, dtype=np.intp), check))
        all_gathers[u.name] = (gathers, list(in_ports[u.name].values()))
    return out_ports, in_ports, all_gathers


def _range_check(units: dict[str, Unit], conns: list[Connection], src: np.ndarray,
                 src_idx: np.ndarray) -> RangeCheck | None:
    """The check of a gather whose inputs hold fewer values than their sources, else None."""
    if src.dtype.kind not in "iuf":
        return None
    ranges: list = []
    needed = False
    for c in conns:
        sv = units[c.src_unit].variables[c.src_var]
        dv = units[c.dst_unit].variables[c.dst_var]
        have = value_range(sv) or _dtype_range(src.dtype)
        want = value_range(dv)
        if want is not None and (have[0] < want[0] or have[1] > want[1]):
            needed = True
            ranges.append(want)
        else:
            ranges.append(None)
    if not needed:
        return None
    dst = units[conns[0].dst_unit]
    return RangeCheck(dst, src_idx, src.dtype, ranges, [str(c) for c in conns],
                      [fmi_type(dst.variables[c.dst_var]) + _range_suffix(r)
                       for c, r in zip(conns, ranges, strict=True)])


def _dtype_range(dtype: np.dtype) -> tuple[float, float]:
    if dtype.kind == "f":
        return (-np.inf, np.inf)
    info = np.iinfo(dtype)
    return (int(info.min), int(info.max))


def _range_suffix(r: tuple | None) -> str:
    return "" if r is None else f" ({r[0]!r} .. {r[1]!r})"


def non_finite_outputs(u: Unit, port: Port) -> CosimError:
    """The error for a Real output port of ``u`` whose values are not all finite."""
    bad = [f"{nm} = {x}" for nm, x in zip(port.names, port.values.tolist(), strict=True)
           if not math.isfinite(x)]
    return CosimError(f"unit '{u.name}': fmi2GetReal at t = {u.time:.9g} s returned "
                      f"non-finite output(s): {', '.join(bad[:6])}")


def free_inputs(system: SystemConfig, units: dict[str, Unit],
                driven: set[tuple[str, str]]) -> FreeInputs:
    """Unconnected inputs per unit and kind, starting at their start values (the system's,
    else the model description's). Numbers are held in the type the unit's own buffers of
    that kind hold (FMI 2.0: fmi2Real, fmi2Integer; FMI 3.0:
    :data:`~cosim.fmi.port.VALUE_DTYPES`; Booleans as bool), Strings as ``str``, Binary
    values as ``bytes``."""
    out: FreeInputs = {}
    for u in units.values():
        out[u.name] = {}
        starts = system.units[u.name].start
        for kind in KINDS:
            vs = [v for v in u.inputs()
                  if value_kind(v) == kind and (u.name, v.name) not in driven]
            if not vs:
                continue
            values = []
            for v in vs:
                x = convert_start(u.name, v, starts[v.name]) if v.name in starts \
                    else start_value(v)
                values.append(x if x is not None else
                              "" if kind == "String" else b"" if kind == "Binary" else 0)
            out[u.name][kind] = ([v.name for v in vs], _array(values, _free_dtype(u, kind)))
    return out


def _free_dtype(u: Unit, kind: str) -> np.dtype:
    if kind == "Boolean":
        return np.dtype(np.bool_)
    if isinstance(u, Unit3) or kind not in C_TYPES or kind == "String":
        return VALUE_DTYPES[kind]
    return np.dtype(C_TYPES[kind])  # FMI 2.0: fmi2Real, fmi2Integer


def _array(values: list, dtype: np.dtype) -> np.ndarray:
    if dtype.kind != "O":
        return np.array(values, dtype=dtype)
    arr = np.empty(len(values), dtype=object)  # (never a 2-D array of characters)
    arr[:] = values
    return arr


def input_groups(specs: Sequence[tuple[Unit, str, list[str], Callable]],
                 free: FreeInputs) -> list[InputGroup]:
    """The bound input signals (:meth:`cosim.master.inputs.InputTable.bind`) with the
    positions of their inputs in the free-input buffers."""
    return [(u, kind, names, [free[u.name][kind][0].index(nm) for nm in names], fn)
            for u, kind, names, fn in specs]


#: the roles whose units come first when two units have a variable of the same name
SHORT_ROLES = ("plant", "controller")


def short_units(system: SystemConfig, units: dict[str, Unit]) -> list[str]:
    """The units whose results columns may have bare FMI names, in order of precedence:
    ``[output] short_names`` of the system if given, else every unit: the plant, the
    controller, then the others in the order of the system file."""
    if system.short_names is not None:
        return list(system.short_names)
    ranked = sorted(units.values(), key=lambda u: SHORT_ROLES.index(u.role)
                    if u.role in SHORT_ROLES else len(SHORT_ROLES))
    return [u.name for u in ranked]


def column_names(blocks: Sequence[tuple[str, Sequence[str]]], short: Sequence[str],
                 ) -> list[str]:
    """The column of each (unit, variable name) of ``blocks``: a unit of ``short`` writes the
    bare name unless a unit before it in ``short`` has a variable of that name (or it is
    ``time``); every other column is ``unit.name``. A unit added after the others never
    renames their columns."""
    owner: dict[str, str] = {"time": ""}
    rank = {u: k for k, u in enumerate(short)}
    for unit in sorted({u for u, _ in blocks if u in rank}, key=rank.__getitem__):
        for u, names in blocks:
            if u == unit:
                for nm in names:
                    owner.setdefault(nm, unit)
    return [nm if owner.get(nm) == unit else f"{unit}.{nm}"
            for unit, names in blocks for nm in names]


def _pattern(text: str) -> re.Pattern:
    """``*`` and ``?`` are wildcards, everything else (brackets too) is literal."""
    return re.compile("".join(".*" if c == "*" else "." if c == "?" else re.escape(c)
                              for c in text) + r"\Z")


def recorded_variables(system: SystemConfig, units: dict[str, Unit],
                       patterns: Sequence[str]) -> dict[str, dict[str, list[str]]]:
    """Unit -> kind -> names of the variables ``patterns`` (``unit.pattern`` or a bare
    pattern for every unit) select, in model-description order.

    Raises
    ------
    ConfigError
        For a pattern that selects nothing (with the closest names), or a variable whose type
        cannot be recorded.
    """
    picked: dict[str, set[str]] = {u: set() for u in units}
    for text in patterns:
        head, dot, rest = text.partition(".")
        targets = [head] if dot and head in units else list(units)
        pat = _pattern(rest if dot and head in units else text)
        found = False
        for name in targets:
            for v in units[name].md.modelVariables:
                if pat.match(v.name):
                    if value_kind(v) is None:
                        raise ConfigError(f"record {text!r}: {name}.{v.name} is a {v.type} "
                                          "variable, which is not recorded")
                    picked[name].add(v.name)
                    found = True
        if not found:
            every = [f"{n}.{v.name}" for n in targets for v in units[n].md.modelVariables]
            close = difflib.get_close_matches(text if dot and head in units
                                              else f"{targets[0]}.{text}", every, n=4,
                                              cutoff=0.4)
            where = f"unit '{head}'" if dot and head in units else "any unit"
            hint = f"; closest: {', '.join(close)}" if close else ""
            raise ConfigError(f"record {text!r}: no variable of {where} matches{hint}")
    out: dict[str, dict[str, list[str]]] = {}
    for name, u in units.items():
        for v in u.md.modelVariables:
            if v.name in picked[name]:
                out.setdefault(name, {}).setdefault(value_kind(v), []).append(v.name)
    return out


def recorded_blocks(units: dict[str, Unit], out_ports: dict[str, Ports], free: FreeInputs,
                    kinds: Sequence[str], record_ports: dict[str, Ports] | None = None,
                    default: bool = True) -> list[tuple[str, list[str], np.ndarray]]:
    """(unit, variable names, live buffer) of what is recorded, in column order: every unit's
    outputs and unconnected inputs of the ``kinds`` (unless ``default`` is false), then its
    ``record_ports`` (variables recorded on request). ``"String"`` stands for both
    :data:`TEXT_KINDS`: strings.csv holds Strings and Binary values."""
    if "String" in kinds and "Binary" not in kinds:
        kinds = (*kinds, "Binary")
    blocks: list[tuple[str, list[str], np.ndarray]] = []
    for u in units.values():
        if default:
            for kind, port in out_ports[u.name].items():
                if kind in kinds:
                    blocks.append((u.name, port.names, port.values))
            for kind, (names, values) in free[u.name].items():
                if kind in kinds:
                    blocks.append((u.name, names, values))
        for kind, port in (record_ports or {}).get(u.name, {}).items():
            if kind in kinds:
                blocks.append((u.name, port.names, port.values))
    return blocks


def record_layout(blocks: Sequence[tuple[str, list[str], np.ndarray]], short: Sequence[str],
                  ) -> tuple[list[str], list[tuple[int, int, np.ndarray]]]:
    """Columns of the results (after ``time``) of :func:`recorded_blocks`, named by
    :func:`column_names` with the units ``short``, and the buffers they come from as
    ``(first column, end column, buffer)``."""
    columns = column_names([(unit, names) for unit, names, _ in blocks], short)
    sources = []
    start = 0
    for _, names, values in blocks:
        sources.append((start, start + len(names), values))
        start += len(names)
    return columns, sources
