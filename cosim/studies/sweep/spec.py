"""Checking a sweep against what it runs on: the system's units and controller gain sets, the
return-map options and the metrics a sweep can compute.

:func:`cosim.config.sweep.read_sweep` checks what the file alone decides; :func:`load_sweep`
adds these checks, resolves gain names to the controller's parameters and records the SHA-256
of every FMU (part of the sweep's signature).
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from quadcosim.cosim.cache import file_sha256
from quadcosim.cosim.config.files import split_target
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import find_scenario
from quadcosim.cosim.config.sweep import SweepSpec, read_sweep
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.fmu_file import load_description
from quadcosim.cosim.studies.returnmap import ReturnMapOptions, controller_gain_sets
from quadcosim.cosim.studies.returnmap.gains import GAINS_PREFIX

#: metrics of the return map (:mod:`cosim.studies.returnmap`)
RETURNMAP_METRICS = ("spectral_radius", "spectral_radius_full")
#: ``scenario:NAME`` or ``scenario:NAME+NAME+...``: recovery times of scenario runs
SCENARIO_PREFIX = "scenario:"


def load_sweep(name_or_path: str | Path) -> SweepSpec:
    """Read and check a sweep file.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value for every problem: unknown keys, methods,
        metrics, gain names (checked against the controller FMU) and bad numbers.
    """
    return check_sweep(read_sweep(name_or_path))


def check_sweep(spec: SweepSpec) -> SweepSpec:
    """Check ``spec`` against its system and the metrics; resolve gain names (in place)."""
    src = spec.source
    system = load_system(spec.system)
    spec.fmu_sha256 = {u.name: file_sha256(u.fmu) if u.fmu.is_file() else "missing"
                       for u in system.units.values()}
    for m in spec.metrics:
        check_metric(m, src)
    opts = returnmap_options(spec.returnmap, src)
    if "spectral_radius_full" in spec.metrics and opts.markov_strides < 2:
        raise ConfigError(f"{src}: metric spectral_radius_full needs returnmap.markov_strides "
                          f">= 2, got {spec.returnmap['markov_strides']!r}")

    ctrl = system.unit_with_role("controller")
    sets: dict[str, list[str]] = {}
    if ctrl is not None:
        sets = controller_gain_sets(system)
        if spec.gain_set not in sets:
            raise ConfigError(f"{src}: gain_set = {spec.gain_set!r}: no such gain set in the "
                              f"controller FMU; known: {', '.join(sorted(sets))}")
    elif spec.gain_set_named:
        raise ConfigError(f"{src}: gain_set = {spec.gain_set!r}: the system has no controller "
                          "unit")
    for i, p in enumerate(spec.parameters):
        if not p.is_gain:
            continue
        where = f"{src}: parameters.{p.name}"
        if ctrl is None:
            raise ConfigError(f"{where}: a gain name needs a controller unit; the system "
                              "has none (name the parameter UNIT.VARIABLE)")
        if p.name not in sets[spec.gain_set]:
            raise ConfigError(f"{where}: unknown gain {p.name!r} of gain set {spec.gain_set!r}; "
                              f"known: {', '.join(sets[spec.gain_set])}")
        target = f"{ctrl.name}.{GAINS_PREFIX}{spec.gain_set}.{p.name}"
        spec.parameters[i] = dataclasses.replace(p, target=target)
    check_targets(system, [p.target for p in spec.parameters] + list(spec.fixed), src)
    return spec


def check_metric(m: str, src: str) -> None:
    """Refuse a metric name a sweep cannot compute (an unknown scenario, too)."""
    if m in RETURNMAP_METRICS:
        return
    if m.startswith(SCENARIO_PREFIX):
        for name in m[len(SCENARIO_PREFIX):].split("+"):
            try:
                find_scenario(name)
            except ConfigError as exc:
                raise ConfigError(f"{src}: metric {m!r}: {exc}") from None
        return
    raise ConfigError(f"{src}: metric {m!r}: expected one of {', '.join(RETURNMAP_METRICS)} "
                      f"or {SCENARIO_PREFIX}NAME")


def returnmap_options(rm: Mapping[str, Any], src: str) -> ReturnMapOptions:
    """The :class:`ReturnMapOptions` of a ``[returnmap]`` table (a sweep's defaults: one step
    ``eps = 1e-4``, no linearization check)."""
    kw = dict(rm)
    for key in ("eps", "check_amplitudes"):
        if key in kw:
            v = kw[key]
            kw[key] = tuple(v) if isinstance(v, list) else (v,)
    kw.setdefault("check_strides", 0)
    kw.setdefault("eps", (1e-4,))
    try:
        return ReturnMapOptions(**kw)
    except (TypeError, ConfigError) as exc:
        raise ConfigError(f"{src}: [returnmap] {exc}") from None


def check_targets(system: SystemConfig, targets: Iterable[str], src: str) -> None:
    """Every target is a parameter or input of a unit of ``system`` (its FMU's description)."""
    descriptions: dict[str, dict] = {}
    for target in targets:
        unit, var = split_target(target, src)
        if unit not in system.units:
            raise ConfigError(f"{src}: {target}: no unit {unit!r}; units: "
                              f"{', '.join(system.units)}")
        if unit not in descriptions:
            md = load_description(system.units[unit].fmu, unit)
            descriptions[unit] = {v.name: v for v in md.modelVariables}
        v = descriptions[unit].get(var)
        if v is None:
            close = difflib.get_close_matches(var, list(descriptions[unit]), n=3)
            raise ConfigError(f"{src}: {target}: unit {unit!r} has no variable {var!r}"
                              + (f"; did you mean {', '.join(close)}?" if close else ""))
        if v.causality not in ("parameter", "input"):
            raise ConfigError(f"{src}: {target}: is a {v.causality}, not a parameter")
