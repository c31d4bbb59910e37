"""What both plant FMUs share: the life cycle of a :class:`plant.tree_plant.TreePlant` core.

Not an FMU by itself: :mod:`plant.quadruped.quadruped_plant_fmu` and :mod:`plant.leg2d.leg2d_fmu`
each define one
subclass (the FMU class) that names its parameter file and core, applies its inputs and
publishes its outputs.

* The core is built from the resolved parameters already in ``fmi2EnterInitializationMode``
  (so the initial outputs are there for a master's fixed-point iteration) and again in
  ``fmi2ExitInitializationMode``, where a problem fails the call with the message.
* ``do_step`` refuses a call after a failure, before initialization, or at a time that is not
  the plant's; a failing step is logged (time, step, reason) and returns Discard (pythonfmu
  cannot return Error).
* ``fmi2GetFMUstate``/``fmi2SetFMUstate`` save and restore the core's whole state and every
  variable, so a rollback continues bit for bit.
* The cores' kernels are compiled at build time (:mod:`plant.c`, shipped in the FMU's
  resources): the first ``fmi2DoStep`` costs what every other does.
"""

from __future__ import annotations

from dataclasses import asdict

import quadcosim.plant.c  # noqa: F401 - the compiled kernels: an FMU build without them fails here
from quadcosim.fmu_shell import BlockSlave

#: no output depends directly on an input (state-space plant without feedthrough)
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: fmi2GetFMUstate/fmi2SetFMUstate are supported (in memory, and serialized)
CAN_GET_AND_SET_STATE = True


class PlantSlave(BlockSlave):
    """Base of the plant FMU classes; subclasses set :attr:`PARAMETERS` and the hooks."""

    #: (relative path in resources, repository fallback, schema class)
    PARAMETERS: tuple = ()

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        rel, fallback, schema = self.PARAMETERS
        self.add_parameter_file(self.shipped_file(rel, fallback), schema)
        self._core = None
        self._t0 = 0.0

    # subclasses ---------------------------------------------------------------------------
    def make_core(self, params):  # pragma: no cover - abstract
        """Build and reset the core at the parameters' initial state and ``self._t0``."""
        raise NotImplementedError

    def apply_inputs(self, core, current_time: float) -> None:  # pragma: no cover
        """Hand the inputs to the core before a step."""
        raise NotImplementedError

    def publish(self, core) -> None:  # pragma: no cover - abstract
        """Write the core's outputs into ``self.values``."""
        raise NotImplementedError

    def extra_state(self) -> dict:
        return {}

    def restore_extra_state(self, state: dict) -> None:
        pass

    # FMI ----------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance) -> None:
        self._t0 = float(start_time)

    def _build_core(self) -> None:
        self._core = self.make_core(self.resolve_parameters())
        self.publish(self._core)

    def enter_initialization_mode(self) -> None:
        try:
            self._build_core()
        except Exception:  # parameters may still change; exit_initialization_mode reports
            self._core = None

    def exit_initialization_mode(self) -> None:
        try:
            self._build_core()  # again: parameters may have been set in initialization mode
        except Exception as exc:  # logged through the FMI logger: fmi2Error
            self.fail(f"initialization failed: {exc}")
            raise

    def do_step(self, current_time: float, step_size: float) -> bool:
        core = self._core
        if self.failed is not None:
            return self.fail(f"do_step at t = {current_time} s after an earlier failure: "
                             f"{self.failed}")
        if core is None:
            return self.fail("do_step called before initialization")
        if abs(current_time - core.time) > 1e-9 * max(1.0, abs(current_time)):
            return self.fail(f"do_step at t = {current_time!r} s but the plant is at "
                             f"t = {core.time!r} s (the plant cannot go back or skip time)")
        try:
            self.apply_inputs(core, current_time)
            core.step(step_size)
        except Exception as exc:
            return self.fail(f"t = {current_time:.6f} s, step {step_size!r} s: {exc}")
        self.publish(core)
        return True

    def _get_fmu_state(self):
        # plain data (fmu_shell.state_codec): the core's state dataclass as a dict
        return {"core": None if self._core is None else asdict(self._core.get_state()),
                "values": {k: v.copy() for k, v in self.values.items()},
                "strings": dict(self._strings), "failed": self.failed,
                "extra": self.extra_state()}

    def _set_fmu_state(self, state) -> None:
        for k, v in state["values"].items():
            self.values[k][:] = v
        self._strings.update(state["strings"])
        self.failed = state["failed"]
        self.restore_extra_state(state["extra"])
        if state["core"] is not None and self._core is not None:
            self._core.set_state(type(self._core.get_state())(**state["core"]))
