"""Scenario files: what one run does with a system (``params/scenarios/*.toml``).

The master understands these keys (scenario metrics read their own data from ``[extra]``)::

    description = "trot in place, then 0.2 m/s forward"
    system = "trot"                 # a name in params/systems or a path (default: trot)
    stop_time = 14.0                # s
    step = 1.0e-3                   # s
    metrics = ["basic"]             # names registered in cosim.analysis.registry.METRICS
    metric_options = { settle_time = 2.0 }

    [set]                           # start values, UNIT.VARIABLE = value
    "plant.initial.q[4]" = 0.1

    [[events]]                      # input changes at communication points >= time
    time = 2.0
    set = { "controller.v_des[1]" = 0.2 }

    [[ramps]]                       # a linear ramp, as events every `interval` seconds
    start = 2.0                     # s, the first value is set here
    end = 3.0                       # s, the last value is set here
    interval = 0.01                 # s (optional, default RAMP_INTERVAL)
    set = { "controller.vx_des" = [0.0, 0.5] }   # [from, to]

    [fall]                          # overrides of the system's fall detection (as in systems)
    min_height = 0.15

    [extra]                         # free-form data for scenario metrics

The file is read with the shared checks of :mod:`cosim.config.files`, so its messages name the
file, the key, the value and what was expected, as a system file's do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.files import (
    check_keys,
    find_file,
    names,
    number,
    read_toml,
    split_target,
    table,
    tables,
)
from quadcosim.cosim.config.system import SystemConfig, fall_settings
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.paths import SCENARIOS_DIR

_KEYS = {"description", "system", "stop_time", "step", "metrics", "metric_options", "set",
         "events", "ramps", "fall", "extra", "name"}
_EVENT_KEYS = ("time", "set")
_RAMP_KEYS = ("start", "end", "set")
#: default time between the events of a ramp (s): 10 ms steps of a 1 s ramp to 0.5 m/s are
#: 5 mm/s each, far below what a trot stride resolves
RAMP_INTERVAL = 0.01


@dataclass(frozen=True)
class InputEvent:
    """Set ``unit.variable`` to ``value`` at the first communication point >= ``time``."""

    time: float
    unit: str
    variable: str
    value: Any


@dataclass
class Scenario:
    """A parsed scenario file (see the module docstring)."""

    name: str
    path: Path | None = None
    description: str = ""
    system: str | None = None
    stop_time: float | None = None
    step: float | None = None
    metrics: list[str] = field(default_factory=lambda: ["basic"])
    metric_options: dict[str, Any] = field(default_factory=dict)
    start: dict[str, Any] = field(default_factory=dict)
    events: list[InputEvent] = field(default_factory=list)
    fall: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def apply(self, system: SystemConfig) -> None:
        """Put the scenario's start values and fall settings into ``system``.

        ``fall`` is checked again here (as a system file's ``[fall]``), since code may have
        changed it after :func:`load_scenario`; nothing is changed if a setting is wrong.
        """
        src = f"scenario {self.path or self.name}"
        fall = fall_settings(self.fall, src)
        for target, value in self.start.items():
            system.set_start(target, value, f"{src}: [set]")
        for k, v in fall.items():
            setattr(system.fall, k, v)


def find_scenario(name_or_path: str | Path) -> Path:
    """A scenario file: an existing path, or a name in ``params/scenarios/`` (``.toml``
    optional)."""
    return find_file(name_or_path, SCENARIOS_DIR, "scenario")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read a scenario file.

    Raises
    ------
    ConfigError
        For an unknown name, unreadable TOML, unknown keys and wrong values, naming the file
        and the key.
    """
    path = find_scenario(name_or_path)
    src = str(path)
    data = read_toml(path, "scenario")
    check_keys(data, _KEYS, src)
    sc = Scenario(name=str(data.get("name", path.stem)), path=path,
                  description=str(data.get("description", "")))
    if "system" in data:
        sc.system = str(data["system"])
    for key in ("stop_time", "step"):
        if key in data:
            setattr(sc, key, number(data[key], f"{src}: {key}", positive=True))
    if "metrics" in data:
        sc.metrics = names(data["metrics"], f"{src}: metrics")
    for key, attr in (("metric_options", "metric_options"), ("set", "start"),
                      ("extra", "extra")):
        if key in data:
            setattr(sc, attr, dict(table(data[key], f"{src}: [{key}]")))
    if "fall" in data:
        sc.fall = fall_settings(data["fall"], src)
    for i, ev in enumerate(tables(data.get("events", []), f"{src}: events")):
        sc.events.extend(_event(ev, f"{src}: events[{i}]"))
    for i, ramp in enumerate(tables(data.get("ramps", []), f"{src}: ramps")):
        sc.events.extend(_ramp_events(ramp, f"{src}: ramps[{i}]"))
    return sc


def _event(ev: Any, where: str) -> list[InputEvent]:
    """The input changes of one ``[[events]]`` table."""
    check_keys(ev, set(_EVENT_KEYS), where, required=_EVENT_KEYS)
    t = number(ev["time"], f"{where}: time", minimum=0)
    changes = table(ev["set"], f"{where}: set", "a table of UNIT.VARIABLE = value")
    return [InputEvent(t, *split_target(target, f"{where} set"), value)
            for target, value in changes.items()]


def _ramp_events(ramp: Any, where: str) -> list[InputEvent]:
    """The events of one ``[[ramps]]`` table: linear from ``start`` to ``end``."""
    check_keys(ramp, {*_RAMP_KEYS, "interval"}, where, required=_RAMP_KEYS)
    t0, t1 = (number(ramp[k], f"{where}: {k}", minimum=0) for k in ("start", "end"))
    dt = number(ramp.get("interval", RAMP_INTERVAL), f"{where}: interval", minimum=0)
    if t1 <= t0 or dt <= 0:
        raise ConfigError(f"{where}: expected start < end and interval > 0, got start = {t0}, "
                          f"end = {t1}, interval = {dt}")
    changes = table(ramp["set"], f"{where}: set", "a table of UNIT.VARIABLE = [from, to]")
    n = max(1, round((t1 - t0) / dt))
    events = []
    for target, pair in changes.items():
        unit, var = split_target(target, f"{where} set")
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in pair)):
            raise ConfigError(f"{where}: {target} = {pair!r}: expected [from, to] (numbers)")
        a, b = float(pair[0]), float(pair[1])
        events += [InputEvent(t0 + (t1 - t0) * k / n, unit, var, a + (b - a) * k / n)
                   for k in range(n + 1)]
    return events
