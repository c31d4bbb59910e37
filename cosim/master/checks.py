"""The checks before the first FMI call: they read model descriptions and configuration only.

The step and stop time are resolved and checked; every connection names existing variables
of matching type and causality (output -> input), no input is driven twice, every contract
input of a role unit is driven, role units meet their contract, start values and events name
settable variables of the right type, and the communication step suits every unit. Each
check raises the first problem it finds (:class:`~cosim.errors.ConfigError` or
:class:`~cosim.errors.ContractError`, naming unit and variable) and appends what is worth
saying but allowed to ``notes``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from quadcosim.cosim.config.system import Connection, SystemConfig
from quadcosim.cosim.errors import ConfigError, ContractError
from quadcosim.cosim.fmi.contract_check import CONTRACTS, check_contract, compact
from quadcosim.cosim.fmi.fmu_file import CALL_KIND
from quadcosim.cosim.master.values import convert_start

if TYPE_CHECKING:
    from fmpy.model_description import ScalarVariable
    from quadcosim.cosim.config.scenario import InputEvent
    from quadcosim.cosim.fmi.unit import Unit

#: parameters that are sample periods: must be an integer multiple of the step (``Ts`` is the
#: generic name; our controllers ship ``control.sample_period`` from params/*.toml)
PERIOD_PARAMETERS = ("Ts", "control.sample_period")
#: parameters that are integrator steps: the step must be an integer multiple of them
SUBSTEP_PARAMETERS = ("integrator.inner_step",)
#: relative tolerance of "integer multiple"
MULTIPLE_RTOL = 1e-9

#: (unit, input variable) of every input a connection drives
Driven = set[tuple[str, str]]
#: unit -> phase (instantiated, initialization) -> call kind -> [(value reference, value)]
StartValues = dict[str, dict[str, dict[str, list[tuple[int, Any]]]]]


def is_multiple(a: float, b: float) -> bool:
    """Whether ``a`` is a positive integer multiple of ``b`` (within MULTIPLE_RTOL)."""
    k = round(a / b)
    return k >= 1 and abs(k * b - a) <= MULTIPLE_RTOL * a


# ---------------------------------------------------------------------------- experiment
def experiment_value(units: dict[str, Unit], given: float | None, configured: float | None,
                     attr: str, what: str, default: float, notes: list[str]) -> float:
    """The step (``attr`` ``"stepSize"``) or stop time (``"stopTime"``): given (command line,
    scenario) > system > the units' ``DefaultExperiment`` (the smallest, noted when they
    differ) > ``default``."""
    value, source = given, "given"
    if value is None:
        value, source = configured, "system"
    if value is None:
        hints = {u.name: getattr(u.md.defaultExperiment, attr, None)
                 for u in units.values() if u.md.defaultExperiment is not None}
        hints = {k: float(v) for k, v in hints.items() if v is not None}
        if hints:
            value, source = min(hints.values()), "DefaultExperiment"
            if len(set(hints.values())) > 1:
                each = ", ".join(f"{k} {v!r}" for k, v in hints.items())
                notes.append(f"{what} {value!r} s: the smallest DefaultExperiment "
                             f"{attr} of the units ({each})")
    if value is None:
        value, source = default, "default"
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or (attr == "stepSize" and value <= 0):
        raise ConfigError(f"{what} = {value!r} s ({source}): expected a finite number"
                          + (" > 0" if attr == "stepSize" else ""))
    return float(value)


# ---------------------------------------------------------------------------- connections
def scalars_of(u: Unit, name: str) -> list[str]:
    """The scalar names a connection end ``name`` of ``u`` stands for: itself; or, for a whole
    vector, its elements: an FMI 3.0 array ``q`` (``q[1]``..), an FMI 2.0 vector spelled
    ``q[1]``..``q[n]``. An unknown name comes back as is (the checks then say so)."""
    if name in u.variables:
        return [name]
    elements = getattr(u, "array_elements", lambda _n: None)(name)
    if elements:
        return elements
    out, k = [], 1
    while f"{name}[{k}]" in u.variables:
        out.append(f"{name}[{k}]")
        k += 1
    return out or [name]


def expand_connections(connections: Iterable[Connection],
                       units: dict[str, Unit]) -> list[Connection]:
    """Connections of whole vectors or arrays (``plant.q -> controller.q``) as one connection
    per element, in order; scalar connections unchanged."""
    out = []
    for c in connections:
        src = scalars_of(units[c.src_unit], c.src_var)
        dst = scalars_of(units[c.dst_unit], c.dst_var)
        if len(src) != len(dst):
            raise ConfigError(f"connection {c}: {c.src_unit}.{c.src_var} has {len(src)} "
                              f"element(s), {c.dst_unit}.{c.dst_var} has {len(dst)}")
        out += [Connection(c.src_unit, s, c.dst_unit, d) for s, d in zip(src, dst, strict=True)]
    return out


def resolve_connections(system: SystemConfig, units: dict[str, Unit],
                        notes: list[str]) -> list[Connection]:
    """The system's connections (whole vectors and arrays element by element), checked, plus
    the automatic ones (``auto_connect``: an input is connected to the same-named output of
    the one other unit that has it)."""
    driven: dict[tuple[str, str], Connection] = {}
    for c in expand_connections(system.connections, units):
        src, dst = units[c.src_unit], units[c.dst_unit]
        sv, dv = src.variable(c.src_var), dst.variable(c.dst_var)
        if sv.causality != "output":
            raise ConfigError(f"connection {c}: {c.src_unit}.{c.src_var} has causality "
                              f"{sv.causality!r}; the source of a connection must be an "
                              "output")
        if dv.causality != "input":
            raise ConfigError(f"connection {c}: {c.dst_unit}.{c.dst_var} has causality "
                              f"{dv.causality!r}; the target of a connection must be an "
                              "input")
        check_types(c, sv, dv, notes)
        key = (c.dst_unit, c.dst_var)
        if key in driven:
            raise ConfigError(f"input {c.dst_unit}.{c.dst_var} is driven twice: by "
                              f"{driven[key]} and by {c}")
        driven[key] = c
    if system.auto_connect:
        auto: dict[tuple[str, str], list[Connection]] = {}
        for src in units.values():
            for out in src.outputs():
                for dst in units.values():
                    if dst is src:
                        continue
                    dv = dst.variables.get(out.name)
                    if dv is None or dv.causality != "input" or \
                            (dst.name, out.name) in driven:
                        continue
                    auto.setdefault((dst.name, out.name), []).append(
                        Connection(src.name, out.name, dst.name, out.name))
        for key, cands in auto.items():
            if len(cands) > 1:
                raise ConfigError(f"input {key[0]}.{key[1]} would be connected to the "
                                  f"same-named output of {len(cands)} units ("
                                  f"{', '.join(c.src_unit for c in cands)}); connect it "
                                  "explicitly in [[connections]]")
            c = cands[0]
            check_types(c, units[c.src_unit].variables[c.src_var],
                        units[c.dst_unit].variables[c.dst_var], notes)
            driven[key] = c
    return list(driven.values())


def check_types(c: Connection, sv: ScalarVariable, dv: ScalarVariable,
                notes: list[str]) -> None:
    """Source and target of ``c`` have the same type (and unit, where both declare one); an
    Enumeration and an Integer (any FMI 3.0 integer type) connect either way (values pass
    as integers; the exchange checks that each fits the input's type)."""
    if sv.type != dv.type and {sv.type, dv.type} != {"Integer", "Enumeration"}:
        raise ConfigError(f"connection {c}: type mismatch, {c.src_unit}.{c.src_var} is "
                          f"{sv.type} but {c.dst_unit}.{c.dst_var} is {dv.type}")
    if sv.type not in CALL_KIND:
        raise ConfigError(f"connection {c}: variables of type {sv.type} cannot be "
                          "connected")
    su, du = getattr(sv, "unit", None), getattr(dv, "unit", None)
    if su and du and su != du:
        raise ConfigError(f"connection {c}: unit mismatch, {su!r} -> {du!r}")
    st, dt = getattr(sv, "declaredType", None), getattr(dv, "declaredType", None)
    if sv.type == "Enumeration" and st is not None and dt is not None and \
            st.name != dt.name:
        notes.append(f"connection {c}: enumeration {st.name} drives enumeration "
                     f"{dt.name} (values pass unchanged)")


def driven_inputs(connections: Iterable[Connection]) -> Driven:
    """(unit, variable) of every input driven by one of ``connections``."""
    return {(c.dst_unit, c.dst_var) for c in connections}


# ---------------------------------------------------------------------------- contracts
def check_contracts(units: dict[str, Unit]) -> None:
    """Every role unit meets its contract."""
    for u in units.values():
        if u.role in CONTRACTS:
            report = check_contract(u.md, u.role)
            if not report.ok:
                raise ContractError(report.message(u.name, u.path.name))


def check_driven(system: SystemConfig, units: dict[str, Unit], driven: Driven,
                 notes: list[str]) -> None:
    """Every contract input of a role unit is driven; the other unconnected inputs are
    noted (they stay at their start values)."""
    for u in units.values():
        contract_inputs = {n for n, _, caus in CONTRACTS.get(u.role, ()) if caus == "input"}
        undriven = [v.name for v in u.inputs() if (u.name, v.name) not in driven]
        missing = [n for n in undriven if n in contract_inputs]
        if missing:
            sources = ", ".join(n for n in units if n != u.name) or "none"
            raise ContractError(
                f"unit '{u.name}' ({u.role}): contract input(s) {compact(missing)} are "
                f"driven by no connection (other units: {sources})")
        if undriven:
            starts = system.units[u.name].start
            notes.append(
                f"unit '{u.name}': input(s) {compact(undriven)} are not connected and stay "
                "at their start values" + (" (set in the system/scenario: "
                f"{compact([n for n in undriven if n in starts])})"
                if any(n in starts for n in undriven) else "")
                + " unless an event changes them")


# ---------------------------------------------------------------------------- start values
def settable(u: Unit, name: str, source: str, during_run: bool = False) -> ScalarVariable:
    """The variable ``name`` of ``u`` if FMI 2.0 lets the master set it: before
    initialization (start values) or ``during_run`` (events)."""
    v = u.variable(name)
    if during_run:
        ok = v.causality == "input" or (v.causality == "parameter"
                                        and v.variability == "tunable")
        if not ok:
            raise ConfigError(f"unit '{u.name}': {source} {name} is a {v.causality} "
                              f"({v.variability}) variable; only inputs and tunable "
                              "parameters can change during a run")
        return v
    if v.causality != "input" and (v.variability == "constant"
                                   or v.initial not in ("exact", "approx")):
        raise ConfigError(f"unit '{u.name}': {source} {name} cannot be set (causality "
                          f"{v.causality}, variability {v.variability}, initial "
                          f"{v.initial}): FMI 2.0 takes start values of inputs and of "
                          "variables with initial exact or approx only")
    return v


def start_phase(v: ScalarVariable) -> str:
    """When a start value of ``v`` is set: inputs in initialization mode (FMI 2.0 allows
    them from there on), everything else right after instantiation (initial exact or
    approx: the only state that takes approx values)."""
    return "initialization" if v.causality == "input" else "instantiated"


def start_values(system: SystemConfig, units: dict[str, Unit], driven: Driven,
                 notes: list[str]) -> StartValues:
    """The system's start values, checked and converted, by unit, phase and call kind."""
    out: StartValues = {}
    for name, cfg in system.units.items():
        u = units[name]
        phases: dict[str, dict[str, list]] = {"instantiated": {}, "initialization": {}}
        for var, value in cfg.start.items():
            v = settable(u, var, "start value")
            if (name, var) in driven:
                notes.append(f"unit '{name}': start value of connected input {var} "
                             "is overwritten by its connection")
            source = cfg.start_sources.get(var)
            label = f"start value (from {source})" if source else "start value"
            phases[start_phase(v)].setdefault(CALL_KIND[v.type], []).append(
                (v.valueReference, convert_start(name, v, value, label)))
        out[name] = phases
    return out


# ---------------------------------------------------------------------------- the step
def parameter_value(system: SystemConfig, u: Unit, name: str) -> float | None:
    """The Real parameter ``name`` of ``u`` as the run sets it (None if it has none)."""
    v = u.variables.get(name)
    if v is None or v.type != "Real":
        return None
    value = system.units[u.name].start.get(name, v.start)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def check_step(system: SystemConfig, units: dict[str, Unit], notes: list[str], *, h: float,
               last_h: float, t_last: float, stop_time: float) -> None:
    """The communication step ``h`` suits every unit: a sample period is an integer multiple
    of h, h an integer multiple of an integrator step; a shorter ``last_h`` from ``t_last``
    to ``stop_time`` can be taken (:func:`check_last_step`). A different
    ``DefaultExperiment`` step size is noted."""
    for u in units.values():
        for name in PERIOD_PARAMETERS:
            ts = parameter_value(system, u, name)
            if ts is not None and not is_multiple(ts, h):
                raise ConfigError(
                    f"unit '{u.name}': sample period {name} = {ts!r} s is not an integer "
                    f"multiple of the communication step h = {h!r} s")
        for name in SUBSTEP_PARAMETERS:
            inner = parameter_value(system, u, name)
            if inner is not None and not is_multiple(h, inner):
                raise ConfigError(
                    f"unit '{u.name}': the communication step h = {h!r} s is not an "
                    f"integer multiple of its {name} = {inner!r} s")
        if last_h != h:
            check_last_step(system, u, h=h, last_h=last_h, t_last=t_last, stop_time=stop_time)
        hint = u.default_step
        if hint and not math.isclose(hint, h, rel_tol=MULTIPLE_RTOL):
            notes.append(f"unit '{u.name}': DefaultExperiment stepSize is {hint!r} s, "
                         f"the run uses h = {h!r} s")


def check_last_step(system: SystemConfig, u: Unit, *, h: float, last_h: float, t_last: float,
                    stop_time: float) -> None:
    """An off-grid stop time ends with one shorter step: every unit must take it."""
    why = ""
    if not u.md.coSimulation.canHandleVariableCommunicationStepSize:
        why = "it does not declare canHandleVariableCommunicationStepSize"
    for name in PERIOD_PARAMETERS:
        if parameter_value(system, u, name) is not None:
            why = f"its sample period {name} allows the step h only"
    for name in SUBSTEP_PARAMETERS:
        inner = parameter_value(system, u, name)
        if inner is not None and not is_multiple(last_h, inner):
            why = f"the last step is not an integer multiple of its {name} = {inner!r} s"
    if why:
        raise ConfigError(
            f"stop time {stop_time!r} s is not on the grid t0 + n h (h = {h!r} "
            f"s): the run would end with a step of {last_h:.9g} s from {t_last:.9g} s, which "
            f"unit '{u.name}' cannot take ({why}); choose a stop time t0 + n h, e.g. "
            f"{t_last:.9g} or {t_last + h:.9g} s")


# ---------------------------------------------------------------------------- events
def check_events(events: Sequence[InputEvent], units: dict[str, Unit], driven: Driven) -> None:
    """Every event sets an input or tunable parameter no connection drives, to a value of
    its type."""
    for e in events:
        if e.unit not in units:
            raise ConfigError(f"event at t = {e.time} s: unknown unit {e.unit!r}")
        u = units[e.unit]
        v = settable(u, e.variable, f"event at t = {e.time} s sets", during_run=True)
        if (e.unit, e.variable) in driven:
            raise ConfigError(f"event at t = {e.time} s sets {e.unit}.{e.variable}, which "
                              "is driven by a connection")
        convert_start(e.unit, v, e.value, f"event at t = {e.time} s:")
