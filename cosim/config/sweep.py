"""Sweep specifications: what a gain sweep varies, how it searches and what it measures.

A sweep file (``params/sweeps/*.toml``)::

    description = "attitude gains around the tuned set"
    system = "trot"                     # name in params/systems or a path (default: trot)
    gain_set = "tuned"                  # the controller's gain set whose values are swept
    method = "refine"                   # grid | random | refine | points
    objective = "spectral_radius_full"  # minimized; one of `metrics`
    metrics = ["spectral_radius", "spectral_radius_full"]
    samples = 8                         # random: points; refine: points per generation
    generations = 5                     # refine only
    seed = 1                            # random and refine
    step = 0.15                         # refine: first search radius, unit-cube coordinates

    [returnmap]                         # options of cosim.studies.returnmap (the spectral radii)
    settle_time = 5.0
    eps = 1.0e-4
    markov_strides = 4

    [set]                               # fixed start values, UNIT.VARIABLE = value
    "controller.gains.tuned.k_foot_int" = 0.04

    [parameters]                        # gain name (of gain_set) or UNIT.VARIABLE
    k_pitch = { min = 50.0, max = 800.0, scale = "log", start = 300.0 }
    d_pitch = { values = [20.0, 40.0, 80.0] }    # grid: the values

    [[points]]                          # method "points": these points, in this order
    k_pitch = 20.0
    d_pitch = 13.0

This module reads a file and checks what the file alone decides: keys, types, numbers, ranges
and what each method needs. :func:`cosim.studies.sweep.load_sweep` also checks it against the
system (gain names, FMU variables) and against the metrics a sweep can compute.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.files import (
    check_keys,
    find_file,
    integer,
    number,
    read_toml,
    split_target,
    table,
)
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.paths import SWEEPS_DIR

METHODS = ("grid", "random", "refine", "points")
#: parameter values are rounded to this many significant digits (keys and evaluations)
SIGNIFICANT_DIGITS = 6
#: refine: first search radius in unit-cube coordinates
DEFAULT_REFINE_STEP = 0.15
#: the keys of the ``[returnmap]`` table (options of the return-map analysis)
RETURNMAP_KEYS = frozenset({"settle_time", "eps", "markov_strides", "check_strides",
                            "check_amplitudes"})
_KEYS = frozenset({"description", "system", "gain_set", "method", "objective", "metrics",
                   "samples", "generations", "seed", "step", "returnmap", "set", "parameters",
                   "points"})
_PARAM_KEYS = frozenset({"values", "min", "max", "scale", "start"})


def round_value(x: float) -> float:
    """``x`` rounded to :data:`SIGNIFICANT_DIGITS` significant digits."""
    return float(f"{float(x):.{SIGNIFICANT_DIGITS}g}")


@dataclass(frozen=True)
class Parameter:
    """One swept parameter: its grid values or range, and ``target`` (UNIT.VARIABLE).

    A parameter named by a gain (no dot) has ``target`` ``""`` until the sweep is checked
    against the system's controller (:func:`cosim.studies.sweep.load_sweep`).
    """

    name: str
    target: str
    values: tuple[float, ...] = ()
    low: float | None = None
    high: float | None = None
    log_scale: bool = False
    start: float | None = None

    @property
    def is_gain(self) -> bool:
        """Named by a gain of the sweep's gain set (not UNIT.VARIABLE)."""
        return "." not in self.name

    def to_unit(self, x: float) -> float:
        """Value -> [0, 1] (log or linear in the range)."""
        lo, hi = self.low, self.high
        if self.log_scale:
            return (math.log(x) - math.log(lo)) / (math.log(hi) - math.log(lo))
        return (x - lo) / (hi - lo)

    def from_unit(self, u: float) -> float:
        """[0, 1] -> value, rounded to :data:`SIGNIFICANT_DIGITS`."""
        u = min(max(u, 0.0), 1.0)
        lo, hi = self.low, self.high
        x = (math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))) if self.log_scale
             else lo + u * (hi - lo))
        return round_value(x)


@dataclass
class SweepSpec:
    """A parsed sweep file (see the module docstring)."""

    name: str
    path: Path | None
    parameters: list[Parameter]
    description: str = ""
    system: str = "trot"
    gain_set: str = "tuned"
    gain_set_named: bool = False  # the file names gain_set (an error without a controller)
    method: str = "grid"
    objective: str = "spectral_radius_full"
    metrics: list[str] = field(default_factory=list)
    samples: int = 8
    generations: int = 4
    seed: int = 0
    step: float = DEFAULT_REFINE_STEP
    returnmap: dict[str, Any] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    points: list[dict[str, float]] = field(default_factory=list)
    fmu_sha256: dict[str, str] = field(default_factory=dict)

    @property
    def source(self) -> str:
        """How messages name the sweep: its file, or ``sweep``."""
        return str(self.path) if self.path else "sweep"

    def signature(self) -> str:
        """Hash of what, besides the parameter values, changes an evaluation's result: the
        set-up and the SHA-256 of every FMU (a rebuilt FMU invalidates the table)."""
        data = {"system": self.system, "gain_set": self.gain_set, "fixed": self.fixed,
                "fmus": self.fmu_sha256,
                "returnmap": self.returnmap, "metrics": sorted(self.metrics),
                "targets": {p.name: p.target for p in self.parameters}}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()
                              ).hexdigest()[:16]


def find_sweep(name_or_path: str | Path) -> Path:
    """A sweep file by path or by name in ``params/sweeps``."""
    return find_file(name_or_path, SWEEPS_DIR, "sweep")


def read_sweep(name_or_path: str | Path) -> SweepSpec:
    """Read a sweep file and check what the file alone decides (see :func:`sweep_from_dict`)."""
    path = find_sweep(name_or_path)
    return sweep_from_dict(read_toml(path), path)


def sweep_from_dict(data: Mapping[str, Any], path: Path | None = None) -> SweepSpec:
    """Build a :class:`SweepSpec` from parsed TOML.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value: unknown keys and methods, bad numbers and
        ranges, a method's missing values, malformed targets and points.
    """
    src = str(path) if path else "sweep"
    check_keys(data, _KEYS, src)
    spec = SweepSpec(name=path.stem if path else "sweep", path=path, parameters=[],
                     description=str(data.get("description", "")))
    system_ref = data.get("system", "trot")
    if not isinstance(system_ref, str):
        raise ConfigError(f"{src}: system = {system_ref!r}: expected a name or a path")
    if path is not None and not Path(system_ref).is_absolute() \
            and (path.parent / system_ref).is_file():
        system_ref = str((path.parent / system_ref).resolve())
    spec.system = system_ref
    method = data.get("method", "grid")
    if method not in METHODS:
        raise ConfigError(f"{src}: method = {method!r}: expected one of {', '.join(METHODS)}")
    spec.method = method
    for key in ("samples", "generations", "seed"):
        if key in data:
            setattr(spec, key, integer(data[key], f"{src}: {key}", 0 if key == "seed" else 1))
    if "step" in data:
        spec.step = number(data["step"], f"{src}: step", positive=True)
    metrics = data.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise ConfigError(f"{src}: metrics = {metrics!r}: expected a list of names")
    objective = data.get("objective", "spectral_radius_full")
    if not isinstance(objective, str):
        raise ConfigError(f"{src}: objective = {objective!r}: expected a metric name")
    spec.objective = objective
    spec.metrics = list(dict.fromkeys([objective, *metrics]))

    rm = table(data.get("returnmap", {}), f"{src}: [returnmap]")
    check_keys(rm, RETURNMAP_KEYS, f"{src}: [returnmap]")
    spec.returnmap = dict(rm)
    spec.gain_set = data.get("gain_set", "tuned")
    spec.gain_set_named = "gain_set" in data

    fixed = data.get("set", {})
    if not isinstance(fixed, Mapping):
        raise ConfigError(f"{src}: [set] must be a table of UNIT.VARIABLE = value")
    for target in fixed:
        split_target(target, f"{src}: [set]")
    spec.fixed = dict(fixed)

    params = data.get("parameters")
    if method == "points" and params is None and isinstance(data.get("points"), list) \
            and data["points"]:
        params = {k: {} for k in data["points"][0]}
    if not isinstance(params, Mapping) or not params:
        raise ConfigError(f"{src}: [parameters] must name at least one parameter")
    for name, spec_table in params.items():
        where = f"{src}: parameters.{name}"
        target = ""
        if "." in name:
            target = name
            split_target(target, where)
        spec.parameters.append(_parameter(name, target, spec_table, where, method))
    if method == "points":
        spec.points = _points(data.get("points"), [p.name for p in spec.parameters], src)
    elif "points" in data:
        raise ConfigError(f"{src}: [[points]] is for method 'points', not {method!r}")
    return spec


def _points(raw: Any, names: list[str], src: str) -> list[dict[str, float]]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{src}: method 'points' needs [[points]] tables")
    out = []
    for i, pt in enumerate(raw):
        where = f"{src}: points[{i}]"
        if not isinstance(pt, Mapping) or set(pt) != set(names):
            raise ConfigError(f"{where}: expected exactly the parameters {', '.join(names)}; "
                              f"got {', '.join(pt) if isinstance(pt, Mapping) else pt!r}")
        out.append({k: round_value(number(pt[k], f"{where}.{k}")) for k in names})
    return out


def _parameter(name: str, target: str, raw: Any, where: str, method: str) -> Parameter:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where} must be a table ({{ values = [...] }} or {{ min, max }})")
    check_keys(raw, _PARAM_KEYS, where)
    values: tuple[float, ...] = ()
    if "values" in raw:
        listed = raw["values"]
        if not isinstance(listed, list) or not listed:
            raise ConfigError(f"{where}.values = {listed!r}: expected a non-empty list of "
                              "numbers")
        values = tuple(round_value(number(v, f"{where}.values[{i}]"))
                       for i, v in enumerate(listed))
    low = number(raw["min"], f"{where}.min") if "min" in raw else None
    high = number(raw["max"], f"{where}.max") if "max" in raw else None
    scale = raw.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise ConfigError(f"{where}.scale = {scale!r}: expected 'linear' or 'log'")
    if method == "points":
        if raw:
            raise ConfigError(f"{where}: method 'points' takes the values from [[points]]; "
                              "leave the parameter's table empty")
        return Parameter(name, target)
    if method == "grid" and not values:
        raise ConfigError(f"{where}: method 'grid' needs values = [...]")
    if method != "grid":
        if low is None or high is None:
            raise ConfigError(f"{where}: method {method!r} needs min and max")
        if not high > low:
            raise ConfigError(f"{where}: min = {low!r}, max = {high!r}: expected min < max")
        if scale == "log" and low <= 0:
            raise ConfigError(f"{where}.min = {low!r}: a log scale needs min > 0")
    start = None
    if "start" in raw:
        start = number(raw["start"], f"{where}.start")
        if low is not None and high is not None and not low <= start <= high:
            raise ConfigError(f"{where}.start = {start!r}: expected within [{low}, {high}]")
    if method == "refine" and start is None:
        raise ConfigError(f"{where}: method 'refine' needs start (the first centre)")
    return Parameter(name, target, values, low, high, scale == "log", start)
