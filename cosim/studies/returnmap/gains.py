"""The controller's gain sets: which ones its FMU offers, and choosing one for a run.

The controller FMU has parameters ``gains.<set>.<name>`` (the ``[gains.*]`` tables of
``params/raibert.toml`` for ours) and the parameter ``control.gain_set`` that picks the set.
"""

from __future__ import annotations

from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.fmu_file import load_description

#: the controller parameter that selects the gain set, and the prefix of the gain sets
GAIN_SET_PARAMETER = "control.gain_set"
GAINS_PREFIX = "gains."


def controller_gain_sets(system: SystemConfig) -> dict[str, list[str]]:
    """Gain sets the system's controller FMU offers: set name -> gain names.

    Raises
    ------
    ConfigError
        Without a controller unit, or when its FMU has no ``gains.*`` parameters.
    """
    unit = system.unit_with_role("controller")
    if unit is None:
        raise ConfigError(f"system {system.source or system.name}: no unit with role "
                          "'controller', so no gain sets")
    md = load_description(unit.fmu, unit.name)
    sets: dict[str, list[str]] = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.name.startswith(GAINS_PREFIX):
            name, _, gain = v.name[len(GAINS_PREFIX):].partition(".")
            if gain:
                sets.setdefault(name, []).append(gain)
    if not sets:
        raise ConfigError(f"controller FMU {unit.fmu}: no parameters {GAINS_PREFIX}<set>.<name>")
    return sets


def select_gain_set(system: SystemConfig, gain_set: str, source: str = "--gains") -> None:
    """Make the controller use ``gain_set`` (``controller.control.gain_set``).

    Raises
    ------
    ConfigError
        Naming the unknown set and the known ones.
    """
    sets = controller_gain_sets(system)
    if gain_set not in sets:
        raise ConfigError(f"{source} {gain_set!r}: no such gain set in the controller FMU; "
                          f"known: {', '.join(sorted(sets))}")
    unit = system.unit_with_role("controller")
    system.set_start(f"{unit.name}.{GAIN_SET_PARAMETER}", gain_set, source)
