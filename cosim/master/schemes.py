"""Coupling schemes: how one communication step t_n -> t_{n+1} = t0 + (n+1) h is taken.

The master (:class:`cosim.master.core.Master`) owns the stepping loop, the grid, the events, the
recording and the status handling; a scheme only says what one step does, as a list of
actions (:meth:`Scheme.advance_actions`: ``("step" | "get" | "set", unit)``, and optionally
:meth:`Scheme.exchange_actions`), the way ``scipy.integrate.OdeSolver`` methods implement
``_step_impl``. The master runs the actions from C (:mod:`cosim.master.engine`) or, where that
cannot run, through :meth:`Scheme.advance` and :meth:`Scheme.exchange` in Python; the calls are
the same. Schemes are registered by name in :data:`SCHEMES` with :func:`register_scheme`.

``jacobi`` (default)
    All units step in parallel from the same data: at t_n every input is set from the outputs
    at t_n, every unit does ``fmi2DoStep(t_n, h)``, then all outputs at t_{n+1} are read and
    propagated. Inputs are held constant over the step (zero-order hold). A unit without direct
    feedthrough (our plant and controllers) reads its inputs at the start of its step and
    publishes the result at the end, so **the controller's torque applied on [t_{n+1},
    t_{n+2}) was computed from the plant state q(t_n): a delay of exactly one communication
    step h** (plus the hold). A test FMU measures this (``tests/cosim/master/test_schemes.py``).

``gauss-seidel``
    Units step one after another in ``order`` (default: the order of the system file); each
    unit's inputs are set just before its step from the newest outputs, i.e. those of units
    that already reached t_{n+1}. With the plant first, the controller reads q(t_{n+1}) and the
    torque it returns drives the plant on [t_{n+1}, t_{n+2}): **no delay** beyond the hold
    (the controller's computation is taken as instantaneous). A unit ordered after the unit
    that feeds it sees no delay; one ordered before sees one step.

Outputs with direct feedthrough (``ModelStructure/Outputs`` dependencies) are handled in both
schemes by :meth:`cosim.master.core.Master.propagate`, which sets inputs in dependency order and
iterates algebraic loops to a fixed point.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from quadcosim.cosim.errors import ConfigError


class Master(Protocol):
    """What a scheme uses of :class:`cosim.master.core.Master`."""

    units: dict[str, Any]
    has_feedthrough: bool

    def get_outputs(self, u: Any) -> None: ...

    def set_inputs(self, u: Any) -> None: ...

    def propagate(self) -> None: ...

    def propagate_actions(self) -> list[tuple[str, Any]] | None: ...


class Scheme:
    """Base class: one communication step of a coupling scheme."""

    name: ClassVar[str] = ""
    #: one line for ``--help`` and summary.json
    description: ClassVar[str] = ""

    def __init__(self, master: Master, order: list[str]) -> None:
        self.master = master
        self.units = [master.units[n] for n in (order or master.units)]
        missing = [n for n in master.units if n not in {u.name for u in self.units}]
        if missing:
            raise ConfigError(f"scheme {self.name}: order {order} leaves out unit(s) "
                              f"{', '.join(missing)}")

    def advance_actions(self) -> list[tuple[str, Any]]:
        """One step from t_n as actions in order: ``("step", u)`` fmi2DoStep of ``u``,
        ``("get", u)`` read its outputs, ``("set", u)`` set its connected inputs."""
        raise NotImplementedError

    def exchange_actions(self) -> list[tuple[str, Any]] | None:
        """:meth:`exchange` as actions (None: only Python can do it, e.g. loop sweeps)."""
        return self.master.propagate_actions()

    def advance(self, t: float, h: float) -> None:
        """Step every unit from ``t`` (= t_n) by ``h``; outputs at t_{n+1} are read after."""
        m = self.master
        for verb, u in self._actions():
            if verb == "step":
                u.do_step(t, h)
            elif verb == "get":
                m.get_outputs(u)
            else:
                m.set_inputs(u)

    def _actions(self) -> list[tuple[str, Any]]:
        actions = getattr(self, "_cached", None)
        if actions is None:
            actions = self._cached = self.advance_actions()
        return actions

    def exchange(self) -> None:
        """Make the inputs consistent with the outputs at the current communication point."""
        self.master.propagate()


class Jacobi(Scheme):
    name = "jacobi"
    description = ("parallel: all units step from the values at t_n; a unit without "
                   "feedthrough sees its inputs one step late")

    def advance_actions(self) -> list[tuple[str, Any]]:
        return [("step", u) for u in self.units] + [("get", u) for u in self.units]


class GaussSeidel(Scheme):
    name = "gauss-seidel"
    description = "sequential in 'order': each unit steps with the newest outputs of the others"

    def advance_actions(self) -> list[tuple[str, Any]]:
        return [a for u in self.units for a in (("set", u), ("step", u), ("get", u))]

    def exchange_actions(self) -> list[tuple[str, Any]] | None:
        # inputs are set just before each unit's step; only feedthrough outputs need it now
        return self.master.propagate_actions() if self.master.has_feedthrough else []

    def exchange(self) -> None:
        if self.master.has_feedthrough:
            self.master.propagate()


#: name -> scheme class
SCHEMES: dict[str, type[Scheme]] = {}


def register_scheme(cls: type[Scheme]) -> type[Scheme]:
    """Register a :class:`Scheme` subclass under its ``name`` (usable as a decorator)."""
    SCHEMES[cls.name] = cls
    return cls


for _cls in (Jacobi, GaussSeidel):
    register_scheme(_cls)


def make_scheme(name: str, master: Master, order: list[str]) -> Scheme:
    """Instantiate the scheme ``name`` for ``master``."""
    try:
        cls = SCHEMES[name]
    except KeyError:
        raise ConfigError(f"unknown coupling scheme {name!r}; known: "
                          f"{', '.join(SCHEMES)}") from None
    return cls(master, order)
