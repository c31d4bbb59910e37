"""The master's exchange buffers, built once before initialization (no FMI call here).

Every unit's outputs of one call type go to one output :class:`~cosim.fmi.port.Port`; its
connected inputs of one type to one input port, filled from the output buffers by index
arrays (the gathers); its unconnected inputs are held by the master at the values it set
(free inputs), so it never reads an input back (FMI 2.0 allows no fmi2Get of an input before
the end of initialization).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from cosim.errors import ConfigError, CosimError
from cosim.fmi.fmu_file import CALL_KIND, start_value
from cosim.fmi.port import Port
from cosim.fmi.unit3 import Port3, Unit3
from cosim.master.values import convert_start

if TYPE_CHECKING:
    from cosim.config.system import Connection, SystemConfig
    from cosim.fmi.unit import Unit

#: types of the fmi2Get/fmi2Set calls the master exchanges (Enumerations go as Integer)
KINDS = ("Real", "Integer", "Boolean", "String")
#: of these, the ones recorded in results.csv (Strings go to strings.csv)
NUMERIC_KINDS = ("Real", "Integer", "Boolean")

#: call kind -> ports of one unit
Ports = dict[str, Port]
#: (source buffer, source indices, input buffer, input indices or None for all)
Gather = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]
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
        kind = CALL_KIND[units[c.dst_unit].variables[c.dst_var].type]
        by_dst.setdefault((c.dst_unit, kind), []).append(c)
    for u in units.values():
        out_ports[u.name] = {}
        for kind in KINDS:
            names = [v.name for v in u.outputs() if CALL_KIND.get(v.type) == kind]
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
            by_src: dict[str, list[int]] = {}
            for i, c in enumerate(conns):
                by_src.setdefault(c.src_unit, []).append(i)
            for src_name, dst_idx in by_src.items():
                src_port = out_ports[src_name][kind]
                pos = {nm: k for k, nm in enumerate(src_port.names)}
                src_idx = np.array([pos[conns[i].src_var] for i in dst_idx], dtype=np.intp)
                whole = len(by_src) == 1
                gathers.append((src_port.values, src_idx, port.values,
                                None if whole else np.array(dst_idx, dtype=np.intp)))
        all_gathers[u.name] = (gathers, list(in_ports[u.name].values()))
    return out_ports, in_ports, all_gathers


def non_finite_outputs(u: Unit, port: Port) -> CosimError:
    """The error for a Real output port of ``u`` whose values are not all finite."""
    bad = [f"{nm} = {x}" for nm, x in zip(port.names, port.values.tolist(), strict=True)
           if not math.isfinite(x)]
    return CosimError(f"unit '{u.name}': fmi2GetReal at t = {u.time:.9g} s returned "
                      f"non-finite output(s): {', '.join(bad[:6])}")


def free_inputs(system: SystemConfig, units: dict[str, Unit],
                driven: set[tuple[str, str]]) -> FreeInputs:
    """Unconnected inputs per unit and call kind, starting at their start values (the
    system's, else the model description's). Numeric values are held as floats, Strings as
    ``str``."""
    out: FreeInputs = {}
    for u in units.values():
        out[u.name] = {}
        starts = system.units[u.name].start
        for kind in KINDS:
            vs = [v for v in u.inputs()
                  if CALL_KIND.get(v.type) == kind and (u.name, v.name) not in driven]
            if not vs:
                continue
            values = []
            for v in vs:
                x = convert_start(u.name, v, starts[v.name]) if v.name in starts \
                    else start_value(v)
                values.append(("" if x is None else x) if kind == "String"
                              else float(x or 0))
            out[u.name][kind] = ([v.name for v in vs],
                                 np.array(values, dtype=object if kind == "String"
                                          else float))
    return out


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
    """Unit -> call kind -> names of the variables ``patterns`` (``unit.pattern`` or a bare
    pattern for every unit) select, in model-description order.

    Raises
    ------
    ConfigError
        For a pattern that selects nothing (with the closest names), or a variable whose type
        cannot be recorded (FMI 3.0 Binary and Clock variables).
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
                    if v.type not in CALL_KIND:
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
                out.setdefault(name, {}).setdefault(CALL_KIND[v.type], []).append(v.name)
    return out


def recorded_blocks(units: dict[str, Unit], out_ports: dict[str, Ports], free: FreeInputs,
                    kinds: Sequence[str], record_ports: dict[str, Ports] | None = None,
                    default: bool = True) -> list[tuple[str, list[str], np.ndarray]]:
    """(unit, variable names, live buffer) of what is recorded, in column order: every unit's
    outputs and unconnected inputs of the call ``kinds`` (unless ``default`` is false), then
    its ``record_ports`` (variables recorded on request)."""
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
