"""What every plant core here shares: an Exudyn kinematic tree stepped on an exact time grid.

:class:`TreePlant` builds the tree (joint torques, contact and other loads enter through the
tree's ``forceUserFunction``, evaluated at every integrator stage), initializes Exudyn's explicit
RK4 solver once and advances by communication steps ``h``:

* ``h`` must be an integer multiple of the inner step (``integrator.inner_step``);
* each step calls ``SolveSteps`` to the grid time ``t0 + (n+1) h`` and then resets Exudyn's time
  to that value, so no round-off accumulates;
* by default several inner steps run in Exudyn's own loop with a pre-step hook (touchdown
  bookkeeping) installed only then, and with one inner step the subclass does it after the
  step; a subclass with ``PRE_STEP_HOOK = False`` steps the inner steps itself in
  :meth:`TreePlant._advance` (the quadruped, to split steps at touchdowns);
* a non-finite state, or one beyond :data:`MAX_ABS_POSITION` / :data:`MAX_ABS_VELOCITY`, raises
  :class:`PlantDivergedError`; after a failure every step raises :class:`PlantError`.

Subclasses (:class:`plant.quadruped.model.QuadrupedPlant`, :class:`plant.leg2d.model.Leg2DPlant`)
supply the
links, the force function, the pre-step hook (or :meth:`TreePlant._advance`) and
:meth:`TreePlant._after_step`.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
from quadcosim.plant.c import kernels as _k

#: the state is considered diverged beyond these bounds (m, m/s): no walking robot gets there
MAX_ABS_POSITION = 1.0e3
MAX_ABS_VELOCITY = 1.0e3
#: the most inner steps one communication step may take (1e7 at 1 ms: 10,000 s simulated in
#: one call, minutes of wall time): a huge step is refused, not a call that never returns
MAX_INNER_STEPS = 1e7
#: relative tolerance for "the communication step is an integer multiple of the inner step"
STEP_MULTIPLE_RTOL = 1.0e-9


class PlantError(RuntimeError):
    """The plant cannot do what was asked (bad step, call after failure)."""


class PlantDivergedError(PlantError):
    """The simulated state became non-finite or left any physical bound."""


def _weak_hook(method: Callable[..., Any]) -> Callable[..., Any]:
    """``method`` (bound to a plant core) as a function that holds the core by a weak
    reference only. Exudyn's system keeps the hooks it is given, and the cycle collector
    cannot see through its C++ objects: a bound method there would keep the core (its system,
    its arrays: hundreds of Python blocks) alive after its last user let it go."""
    core = weakref.ref(method.__self__)
    function = method.__func__

    def hook(*args: Any) -> Any:
        return function(core(), *args)

    return hook


class TreePlant:
    """Base class of the Exudyn plant cores (see the module docstring).

    Subclasses call :meth:`_build` from their ``reset`` and implement
    :meth:`_force_user_function`, :meth:`_pre_step` and :meth:`_after_step`.
    """

    inner_step: float
    #: whether several inner steps per communication step run in Exudyn's own loop with
    #: :meth:`_pre_step` before each (False: the subclass's :meth:`_advance` steps them)
    PRE_STEP_HOOK = True

    # ------------------------------------------------------------------ set-up
    def _build(self, links: list, qt0: np.ndarray, qt0_t: np.ndarray, gravity: float,
               t0: float, add_sensors=None) -> None:
        """Create the system, the tree and the solver at tree coordinates (qt0, qt0_t), time t0.

        ``add_sensors(mbs, tree)`` may add sensors before the system is assembled.
        """
        from quadcosim.plant.exudyn_module import (
            exudyn,  # lazy: the module is chosen at the first plant
        )

        exu = exudyn()

        self._t0, self._n, self._h = float(t0), 0, 0.0
        self._failed: str | None = None
        self._SC = exu.SystemContainer()
        self._mbs = mbs = self._SC.AddSystem()
        self._tree = mbs.CreateKinematicTree(
            listOfTreeLinks=links, referenceCoordinates=np.zeros(len(qt0)),
            initialCoordinates=qt0, initialCoordinates_t=qt0_t,
            gravity=[0.0, 0.0, -gravity], show=False,
        )
        # CreateKinematicTree (Exudyn 1.13.6) documents forceUserFunction but drops it; set it
        # on the object instead (tests/plant/quadruped/test_quadruped_model.py checks that contact
        # forces act).
        # the hooks hold the core weakly (_weak_hook): it is freed with its last reference
        mbs.SetObjectParameter(self._tree, "forceUserFunction",
                               _weak_hook(self._force_user_function))
        self._hooked = False
        self._n_inner: dict[float, int] = {}
        if add_sensors is not None:
            add_sensors(mbs, self._tree)
        mbs.Assemble()
        ss = self._settings = exu.SimulationSettings()
        ss.timeIntegration.numberOfSteps = 1
        ss.timeIntegration.startTime = self._t0
        ss.timeIntegration.endTime = self._t0 + self.inner_step
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.solverType = exu.DynamicSolverType.RK44
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = 1e30
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
        self._solver = exu.MainSolverExplicit()
        mbs.systemData.SetTime(self._t0)
        self._solver.InitializeSolver(mbs, ss)
        # the solver's time-integration record and the system's data, looked up once: a step
        # reads and writes them six times (each lookup through Exudyn's bindings is a call)
        self._it = self._solver.it
        self._sd = mbs.systemData
        self._read_state()

    def _read_state(self) -> None:
        """Copy the current tree coordinates and velocities from Exudyn."""
        self._qt = np.array(self._mbs.systemData.GetODE2Coordinates())
        self._qt_t = np.array(self._mbs.systemData.GetODE2Coordinates_t())

    def _write_state(self, qt: np.ndarray, qt_t: np.ndarray) -> None:
        """Set the tree coordinates and velocities (a jump of the state)."""
        self._mbs.systemData.SetODE2Coordinates(np.asarray(qt, dtype=float).tolist())
        self._mbs.systemData.SetODE2Coordinates_t(np.asarray(qt_t, dtype=float).tolist())
        self._read_state()

    # ------------------------------------------------------------------ hooks (subclasses)
    def _force_user_function(self, mbs, t, itemNumber, q, q_t):  # pragma: no cover
        raise NotImplementedError

    def _pre_step(self, mbs, t) -> bool:  # pragma: no cover
        raise NotImplementedError

    def _after_step(self, t_next: float) -> bool:  # pragma: no cover
        """Update outputs and discrete state after a step (self._qt, self._qt_t are fresh).

        Returns False, before changing anything, if the new state is not sane
        (``state_is_sane`` of :mod:`plant.c` with :data:`MAX_ABS_POSITION`,
        :data:`MAX_ABS_VELOCITY`); :meth:`step` then fails the plant.
        """
        raise NotImplementedError

    def _state_is_sane(self) -> bool:
        return _k.state_is_sane(self._qt, self._qt_t, MAX_ABS_POSITION, MAX_ABS_VELOCITY)

    def _describe_state(self) -> str:
        return f"tree coordinates {self._qt}"

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        """Current simulation time on the grid t0 + n h (s)."""
        return self._t0 + self._n * self._h

    def inner_steps_per(self, h: float) -> int:
        """Number of inner steps in a communication step h; raises PlantError if not integer."""
        h_in = self.inner_step
        if not (math.isfinite(h) and h > 0.0):
            raise PlantError(f"communication step h = {h!r} s: expected a finite number > 0")
        if h / h_in > MAX_INNER_STEPS:  # a host must get its call back in finite time
            raise PlantError(
                f"communication step h = {h!r} s is {h / h_in:.3g} inner steps of "
                f"{h_in!r} s; a step may hold at most {MAX_INNER_STEPS:.0e}")
        n = round(h / h_in)
        if n < 1 or abs(n * h_in - h) > STEP_MULTIPLE_RTOL * h:
            raise PlantError(
                f"communication step h = {h!r} s is not an integer multiple of the plant's "
                f"inner step {h_in!r} s (integrator.inner_step)"
            )
        return n

    def fail(self, message: str, error: type[PlantError] = PlantDivergedError) -> None:
        """Remember the failure (later steps are refused) and raise ``error(message)``."""
        self._failed = message
        raise error(message)

    def step(self, h: float) -> None:
        """Advance by exactly one communication step h (s) to the grid time t0 + (n+1) h.

        Raises
        ------
        PlantError
            If ``h`` is not an integer multiple of the inner step or the plant has failed.
        PlantDivergedError
            If the state becomes non-finite or leaves physical bounds.
        """
        if self._failed is not None:
            raise PlantError(f"plant failed earlier ({self._failed}); reset it before stepping")
        n_inner = self._n_inner.get(h)
        if n_inner is None:
            n_inner = self._n_inner[h] = self.inner_steps_per(h)
        if self.PRE_STEP_HOOK and (n_inner > 1) != self._hooked:
            self._hooked = n_inner > 1
            self._mbs.SetPreStepUserFunction(_weak_hook(self._pre_step) if self._hooked else 0)
        if self._n == 0:
            self._h = h
        elif h != self._h:  # the grid t0 + n h needs one h: a new step restarts it here
            self._t0, self._n, self._h = self.time, 0, h
        t_start = self.time
        t_next = self._t0 + (self._n + 1) * h
        ok = self._advance(t_start, t_next, n_inner)
        self._n += 1
        if not ok:
            self.fail(f"state diverged at t = {t_next:.6f} s (non-finite or beyond "
                      f"{MAX_ABS_POSITION} m / {MAX_ABS_VELOCITY} m/s): {self._describe_state()}")

    def _advance(self, t_start: float, t_next: float, n_inner: int) -> bool:
        """Integrate from ``t_start`` to ``t_next`` (``n_inner`` inner steps, Exudyn's loop with
        the pre-step hook); False if the new state is not sane. Subclasses may step the inner
        steps themselves (:class:`plant.quadruped.model.QuadrupedPlant` does, to split them at
        touchdowns)."""
        self._solve_to(t_next)
        return self._after_step(t_next)

    def _solve_to(self, t_end: float) -> None:
        """Let Exudyn's RK4 integrate from the current time to ``t_end`` (its last step ends
        exactly there), then put the time on ``t_end`` and read the new state."""
        it, sd = self._it, self._sd
        it.endTime = t_end
        try:
            self._solver.SolveSteps(self._mbs, self._settings)
        except Exception as exc:  # Exudyn raises on solver failures
            self._failed = f"Exudyn solver failed at t = {self.time:.6f} s: {exc}"
            raise PlantDivergedError(self._failed) from exc
        sd.SetTime(t_end)
        it.currentTime = t_end
        self._qt = sd.GetODE2Coordinates()
        self._qt_t = sd.GetODE2Coordinates_t()

    def _rewind(self, qt, qt_t, t: float) -> None:
        """Put the integrator back to state (qt, qt_t) at time ``t`` (to redo a step)."""
        self._write_state(qt, qt_t)
        self._mbs.systemData.SetTime(t)
        self._solver.it.currentTime = t

    # ------------------------------------------------------------------ state
    def _grid(self) -> tuple[float, int, float]:
        return self._t0, self._n, self._h

    def _restore_grid(self, qt, qt_t, grid: tuple[float, int, float]) -> None:
        """Set state and time grid back (for ``set_state``); clears a failure."""
        self._t0, self._n, self._h = grid
        self._failed = None
        self._write_state(qt, qt_t)
        self._mbs.systemData.SetTime(self.time)
        self._solver.it.currentTime = self.time
