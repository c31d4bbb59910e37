"""System descriptions: which FMUs, how they are connected, how the experiment runs.

A system description is a TOML file (``params/systems/*.toml``)::

    description = "plant + Raibert trot controller"
    stop_time = 10.0            # s (optional; scenario and command line override)
    step = 1.0e-3               # communication step h (s); default: the units' DefaultExperiment
    tolerance = 1e-6            # relative tolerance passed on in fmi2SetupExperiment (optional)
    scheme = "jacobi"           # coupling scheme, see cosim.master.schemes
    auto_connect = true         # outputs connect to inputs of the same name, both ways

    [units.plant]
    fmu = "QuadrupedPlant.fmu"  # relative: beside this file, then in the FMU folder (build/fmu)
    role = "plant"              # "plant" / "controller": checked against params.contract
    parameters = []             # parameter files (params/*.toml layout) -> start values
    start = { "initial.q[4]" = 0.1 }   # start values, applied after the parameter files

    [units.controller]
    fmu = "RaibertController.fmu"
    role = "controller"

    [[connections]]             # explicit connections, in addition to (or instead of) auto
    from = "plant.q[3]"
    to = "controller.z_meas"

    [fall]                      # fall detection on the plant's outputs
    min_height = 0.15           # m, body CoG height (the contract's: q[3] for the quadruped)
    max_tilt = 1.2              # rad, |roll| = |q[4]| or |pitch| = |q[5]| for the quadruped
    stop = true                 # stop the run at the fall
    height = "q[3]"             # optional: the height output (default: the plant's contract's)
    tilts = "q[4], q[5]"        # optional: the angles watched (default: the contract's)

    [output]
    interval = 1                # record every N-th communication point
    format = "csv"              # results.csv; "npy": results.npy (numpy.load reads it)
    record = ["plant.anchor*", "controller.stance_time"]  # more variables to record: any
                                # causality (locals, parameters too); "unit.name" or a bare
                                # name for every unit that has it; * ? [..] patterns
    record_default = true       # also every output and unconnected input (the default set)
    short_names = ["plant", "controller"]  # units whose columns may have bare FMI names,
                                # in this order of precedence; the others' are "unit.name"
                                # (default: every unit, the plant, the controller, then the
                                # rest in file order); a name a unit before it has is
                                # "unit.name"

Everything is checked with messages naming the file and the key; :meth:`SystemConfig.to_toml`
writes the resolved description (explicit connections, absolute FMU paths) that a run keeps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.files import (
    boolean,
    check_keys,
    find_file,
    integer,
    number,
    read_toml,
    split_target,
    string,
    table,
    tables,
)
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.paths import PACKAGE_ROOT, SYSTEMS_DIR, fmu_dir

#: results file formats (cosim.results.run_folder.RESULT_FORMATS writes them)
OUTPUT_FORMATS = ("csv", "npy")

#: the system ``quadcosim run`` uses without --system
DEFAULT_SYSTEM = "trot"
ROLES = ("", "plant", "controller")


@dataclass
class UnitConfig:
    """One unit of a system.

    Attributes
    ----------
    name : str
        Instance name.
    fmu : Path
        The FMU file (resolved).
    role : str
        ``"plant"``, ``"controller"`` or ``""``.
    parameter_files : list of Path
        Parameter files whose values became entries of ``start``.
    start : dict
        Variable name -> start value, applied in order before initialization.
    start_sources : dict
        Variable name -> where its start value came from (a parameter file, the system file,
        a scenario, ``--set``), for error messages.
    """

    name: str
    fmu: Path
    role: str = ""
    parameter_files: list[Path] = field(default_factory=list)
    start: dict[str, Any] = field(default_factory=dict)
    start_sources: dict[str, str] = field(default_factory=dict)

    def set_start(self, var: str, value: Any, source: str) -> None:
        """Set the start value of ``var`` and remember its source (later wins)."""
        self.start[var] = value
        self.start_sources[var] = source


@dataclass(frozen=True)
class Connection:
    """``src_unit.src_var`` (an output) drives ``dst_unit.dst_var`` (an input)."""

    src_unit: str
    src_var: str
    dst_unit: str
    dst_var: str

    def __str__(self) -> str:
        return f"{self.src_unit}.{self.src_var} -> {self.dst_unit}.{self.dst_var}"


@dataclass
class FallConfig:
    """Fall detection (see :mod:`cosim.analysis.metrics`). Heights in m, angles in rad."""

    enabled: bool = True
    unit: str = ""  # default: the unit with role "plant"
    min_height: float = 0.15
    max_tilt: float = 1.2
    stop: bool = True
    #: the body height output watched (default: the plant's contract's, docs/contract.md)
    height: str = ""
    #: the body angles watched, comma-separated FMI names (default: the contract's)
    tilts: str = ""


@dataclass
class SystemConfig:
    """A resolved system description (see the module docstring for the file format)."""

    units: dict[str, UnitConfig]
    connections: list[Connection] = field(default_factory=list)
    auto_connect: bool = True
    start_time: float = 0.0
    stop_time: float | None = None
    step: float | None = None
    tolerance: float | None = None
    scheme: str = "jacobi"
    order: list[str] = field(default_factory=list)
    fall: FallConfig = field(default_factory=FallConfig)
    output_interval: int = 1
    #: results file format: "csv" (results.csv) or "npy" (results.npy)
    output_format: str = "csv"
    #: variables recorded beyond the default set: "unit.pattern" or "pattern" (fnmatch)
    record: list[str] = field(default_factory=list)
    #: whether every output and unconnected input is recorded too
    record_default: bool = True
    #: units whose columns may have bare names, by precedence (None: every unit; plant,
    #: controller, then file order)
    short_names: list[str] | None = None
    description: str = ""
    source: Path | None = None

    # ------------------------------------------------------------ queries
    def unit_with_role(self, role: str) -> UnitConfig | None:
        """The unit with ``role`` (``None`` if there is none)."""
        found = [u for u in self.units.values() if u.role == role]
        return found[0] if found else None

    @property
    def name(self) -> str:
        return self.source.stem if self.source else "system"

    # ------------------------------------------------------------ changes
    def replace_fmu(self, role: str, path: Path) -> None:
        """Swap the FMU of the unit with ``role`` (``--plant``/``--controller``)."""
        unit = self.unit_with_role(role) or self.units.get(role)
        if unit is None:
            raise ConfigError(f"system {self.source or ''}: no unit with role {role!r} to "
                              f"replace; units: {', '.join(self.units)}")
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"--{role} {path}: FMU file not found")
        unit.fmu = path.resolve()

    def set_start(self, target: str, value: Any, source: str = "--set") -> None:
        """Set ``UNIT.NAME`` to ``value`` (a start value; later wins)."""
        unit_name, var = split_target(target, source)
        if unit_name not in self.units:
            raise ConfigError(f"{source} {target}: no unit {unit_name!r}; units: "
                              f"{', '.join(self.units)}")
        self.units[unit_name].set_start(var, value, source)

    # ------------------------------------------------------------ output
    def to_dict(self) -> dict[str, Any]:
        """The description as plain data (the TOML layout, connections explicit)."""
        out: dict[str, Any] = {
            "description": self.description,
            "start_time": self.start_time,
            "scheme": self.scheme,
            "auto_connect": self.auto_connect,
            "output": {"interval": self.output_interval, "format": self.output_format,
                       "record": list(self.record), "record_default": self.record_default,
                       **({"short_names": list(self.short_names)}
                          if self.short_names is not None else {})},
            "fall": dataclasses.asdict(self.fall),
        }
        if self.stop_time is not None:
            out["stop_time"] = self.stop_time
        if self.step is not None:
            out["step"] = self.step
        if self.tolerance is not None:
            out["tolerance"] = self.tolerance
        if self.order:
            out["order"] = list(self.order)
        out["units"] = {
            u.name: {"fmu": str(u.fmu), "role": u.role,
                     "parameters": [str(p) for p in u.parameter_files], "start": dict(u.start)}
            for u in self.units.values()
        }
        out["connections"] = [{"from": f"{c.src_unit}.{c.src_var}",
                               "to": f"{c.dst_unit}.{c.dst_var}"} for c in self.connections]
        return out

    def to_toml(self) -> str:
        """TOML text that :func:`load_system` reads back to the same configuration."""
        return dump_toml(self.to_dict())


# ---------------------------------------------------------------------------- loading
_TOP_KEYS = {"description", "start_time", "stop_time", "step", "tolerance", "scheme", "order",
             "auto_connect", "units", "connections", "fall", "output"}
_UNIT_KEYS = {"fmu", "role", "parameters", "start"}
#: the check of every FallConfig field (by its type), for [fall] in system and scenario files
_FALL_CHECKS = {f.name: {"bool": boolean, "str": string, "float": number}[str(f.type)]
                for f in dataclasses.fields(FallConfig)}


def find_system(name_or_path: str | Path) -> Path:
    """A system file: an existing path, or a name in ``params/systems/`` (``.toml`` optional)."""
    return find_file(name_or_path, SYSTEMS_DIR, "system")


def _resolve_path(raw: str, base: Path, fallback: Path, where: str) -> Path:
    if not isinstance(raw, str) or not raw:
        raise ConfigError(f"{where} = {raw!r}: expected a file name")
    p = Path(raw).expanduser()
    if p.is_absolute():
        return p
    for cand in (base / p, fallback / p):
        if cand.exists():
            return cand.resolve()
    return (fallback / p) if len(p.parts) == 1 else (base / p)


def system_from_dict(data: Mapping[str, Any], path: Path | None = None) -> SystemConfig:
    """Build a :class:`SystemConfig` from parsed TOML data (``path`` anchors relative names)."""
    src = str(path) if path else "system"
    base = path.resolve().parent if path else Path.cwd()
    check_keys(data, _TOP_KEYS, src)
    units_raw = data.get("units")
    if not isinstance(units_raw, Mapping) or not units_raw:
        raise ConfigError(f"{src}: [units] must list at least one unit")
    units: dict[str, UnitConfig] = {}
    for name, raw_unit in units_raw.items():
        where = f"{src}: [units.{name}]"
        entry = table(raw_unit, where)
        check_keys(entry, _UNIT_KEYS, where, required=("fmu",))
        role = entry.get("role", "")
        if role not in ROLES:
            raise ConfigError(f"{where} role = {role!r}: expected 'plant', 'controller' or ''")
        unit = UnitConfig(name=name, fmu=_resolve_path(entry["fmu"], base, fmu_dir(),
                                                       f"{where} fmu"), role=role)
        files = entry.get("parameters", [])
        if isinstance(files, str):
            files = [files]
        for raw in files:
            p = _resolve_path(raw, base, PACKAGE_ROOT, f"{where} parameters")
            unit.parameter_files.append(p)
            for var, value in read_parameter_file(p).items():
                unit.set_start(var, value, f"parameter file {p}")
        start = table(entry.get("start", {}), f"{where} start",
                      "a table of variable = value")
        for var, value in flatten_values(start, f"{where} start").items():
            unit.set_start(var, value, f"{where} start")
        units[name] = unit
    roles = [u.role for u in units.values() if u.role]
    for role in set(roles):
        if roles.count(role) > 1:
            raise ConfigError(f"{src}: more than one unit with role {role!r}")

    connections = []
    for i, c in enumerate(tables(data.get("connections", []), f"{src}: connections")):
        where = f"{src}: connections[{i}]"
        check_keys(c, {"from", "to"}, where, required=("from", "to"))
        su, sv = split_target(c["from"], f"{where} from")
        du, dv = split_target(c["to"], f"{where} to")
        for u in (su, du):
            if u not in units:
                raise ConfigError(f"{where}: unknown unit {u!r}; units: {', '.join(units)}")
        connections.append(Connection(su, sv, du, dv))

    fall = FallConfig(**fall_settings(data.get("fall", {}), src))
    interval, fmt = 1, "csv"
    record, record_default, short = [], True, None
    if "output" in data:
        output = table(data["output"], f"{src}: [output]")
        check_keys(output, {"interval", "format", "record", "record_default", "short_names"},
                   f"{src}: [output]")
        interval = integer(output.get("interval", 1), f"{src}: output.interval", 1)
        fmt = output.get("format", "csv")
        if fmt not in OUTPUT_FORMATS:
            raise ConfigError(f"{src}: output.format = {fmt!r}: expected one of "
                              f"{', '.join(map(repr, OUTPUT_FORMATS))}")
        record = _names(output.get("record", []), f"{src}: output.record")
        record_default = boolean(output.get("record_default", True),
                                 f"{src}: output.record_default")
        if "short_names" in output:
            short = _names(output["short_names"], f"{src}: output.short_names")
            for u in short:
                if u not in units:
                    raise ConfigError(f"{src}: output.short_names names unknown unit {u!r}; "
                                      f"units: {', '.join(units)}")
    order = list(data.get("order", []))
    check_order(order, units, f"{src}: order")
    auto = boolean(data.get("auto_connect", True), f"{src}: auto_connect")
    return SystemConfig(
        units=units, connections=connections, auto_connect=auto,
        start_time=number(data.get("start_time", 0.0), f"{src}: start_time"),
        stop_time=(number(data["stop_time"], f"{src}: stop_time", positive=True)
                   if "stop_time" in data else None),
        step=number(data["step"], f"{src}: step", positive=True) if "step" in data else None,
        tolerance=(number(data["tolerance"], f"{src}: tolerance", positive=True)
                   if "tolerance" in data else None),
        scheme=str(data.get("scheme", "jacobi")), order=order, fall=fall,
        output_interval=interval, output_format=fmt, record=record,
        record_default=record_default, short_names=short,
        description=str(data.get("description", "")), source=path,
    )


def _names(raw: Any, where: str) -> list[str]:
    if not isinstance(raw, list) or not all(isinstance(x, str) and x for x in raw):
        raise ConfigError(f"{where} = {raw!r}: expected a list of names")
    return list(raw)


def fall_settings(raw: Any, src: str) -> dict[str, Any]:
    """The checked entries of a ``[fall]`` table (``FallConfig`` field -> value).

    System files and scenarios (:meth:`cosim.config.scenario.Scenario.apply`) both use this,
    so a setting is refused or accepted alike wherever it is written; ``src`` names the file.
    """
    where = f"{src}: [fall]"
    check_keys(table(raw, where), set(_FALL_CHECKS), where)
    return {k: _FALL_CHECKS[k](v, f"{src}: fall.{k}") for k, v in raw.items()}


def check_order(order: list[str], units: Mapping[str, Any], where: str) -> None:
    """Refuse a step order that names a unit the system does not have."""
    for u in order:
        if u not in units:
            raise ConfigError(f"{where} names unknown unit {u!r}")


def flatten_values(table: Mapping[str, Any], where: str, prefix: str = "") -> dict[str, Any]:
    """Start values from a table: ``{ value = ... }`` leaves and plain values; lists become
    ``name[1]..name[n]``; nested tables become ``section.key``."""
    out: dict[str, Any] = {}
    for key, v in table.items():
        name = f"{prefix}{key}"
        if isinstance(v, Mapping) and "value" in v:
            v = v["value"]
        elif isinstance(v, Mapping):
            out.update(flatten_values(v, where, name + "."))
            continue
        if isinstance(v, list):
            for i, x in enumerate(v):
                if isinstance(x, list | Mapping):
                    raise ConfigError(f"{where}: {name}[{i + 1}] = {x!r}: expected a scalar")
                out[f"{name}[{i + 1}]"] = x
        else:
            out[name] = v
    return out


def read_parameter_file(path: Path) -> dict[str, Any]:
    """Start values from a parameter file in the ``params/*.toml`` layout."""
    return flatten_values(read_toml(path, "parameter file"), f"parameter file {path}")


# ---------------------------------------------------------------------------- TOML output
def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str | Path):
        s = str(v).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{s}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def dump_toml(data: Mapping[str, Any]) -> str:
    """Minimal TOML writer for configuration data (tables, arrays of tables, scalars)."""
    lines: list[str] = []

    def table(d: Mapping[str, Any], path: list[str]) -> None:
        scalars = {k: v for k, v in d.items()
                   if not isinstance(v, Mapping) and not _is_table_array(v)}
        if path:
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in path) + "]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in d.items():
            if isinstance(v, Mapping):
                table(v, [*path, k])
            elif _is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append("[[" + ".".join(_toml_key(p) for p in [*path, k]) + "]]")
                    for kk, vv in item.items():
                        lines.append(f"{_toml_key(kk)} = {_toml_value(vv)}")

    table(data, [])
    return "\n".join(lines).lstrip("\n") + "\n"


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)
