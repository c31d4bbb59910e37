"""FMI 2.0 co-simulation shell of :class:`plant.leg2d.Leg2DPlant` (``quadcosim build``).

Variables (the 2D contract, :mod:`params.contract_leg2d`; vectors are 1-based ``name[i]``):

* inputs  ``T[1..2]`` hip and knee torques (N m);
* outputs ``q[1..5]``, ``dq[1..5]`` (x, z, pitch, hip, knee), ``contact[1]`` (Boolean),
  ``grf[1..2]`` the ground reaction force on the foot and ``p_foot[1..2]`` the foot position,
  world (x, z);
* parameters: every entry of ``params/leg2d.toml`` as ``section.key`` (vectors
  ``section.key[i]``), including the initial state ``initial.q[1..5]``, ``initial.dq[1..5]``.

No output depends directly on an input (no feedthrough).
"""

from __future__ import annotations

from fmu_shell import Block, BlockSlave
from pythonfmu.default_experiment import DefaultExperiment

from params.contract_leg2d import N_FEET, N_JOINTS, N_Q
from plant.leg2d_params import DEFAULT_LEG2D_FILE, Leg2DParams, validate_leg2d

#: output name -> inputs it depends on directly (none: no feedthrough)
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: fmi2GetFMUstate/fmi2SetFMUstate are supported (in memory, not serialized)
CAN_GET_AND_SET_STATE = True

IO_BLOCKS = (
    Block("T", N_JOINTS, "input", description="joint torque (hip, knee)", unit="N.m"),
    Block("q", N_Q, "output", description="coordinates (x, z, pitch, hip, knee), "
          "params/contract_leg2d.py"),
    Block("dq", N_Q, "output", description="velocities (x, z, pitch, hip, knee)"),
    Block("contact", N_FEET, "output", kind="Boolean",
          description="foot in contact (z <= 0, eq. 2.6)"),
    Block("grf", 2, "output", description="ground reaction force on the foot, world (fx, fz)",
          unit="N"),
    Block("p_foot", 2, "output", description="foot position, world (x, z)", unit="m"),
)


class Leg2DPlant(BlockSlave):
    """The Exudyn planar single leg as an FMI 2.0 co-simulation slave."""

    author = "quadcosim"
    description = "Exudyn planar single leg (thesis ETH 2011, §2.5.1) with soft foot contact"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_parameter_file(self.shipped_file("params/leg2d.toml", DEFAULT_LEG2D_FILE),
                                Leg2DParams)
        for block in IO_BLOCKS:
            self.add_block(block, 0.0)
        self._core = None
        self._t0 = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance) -> None:
        self._t0 = float(start_time)

    def enter_initialization_mode(self) -> None:
        # publish the initial outputs already in initialization mode (see the quadruped shell)
        try:
            self._build_core()
        except Exception:
            self._core = None

    def exit_initialization_mode(self) -> None:
        try:
            self._build_core()  # again: parameters may have been set in initialization mode
        except Exception as exc:
            self.fail(f"initialization failed: {exc}")
            raise

    def _build_core(self) -> None:
        from plant.leg2d import Leg2DPlant as Core

        p = self.resolve_parameters()
        validate_leg2d(p, f"FMU instance {self.instance_name!r}")
        self._core = Core(p)
        self._core.reset(p.initial.q, p.initial.dq, t0=self._t0)
        self._publish()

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
            core.set_torques(self.values["T"])
            core.step(step_size)
        except Exception as exc:
            return self.fail(f"t = {current_time:.6f} s, step {step_size!r} s: {exc}")
        self._publish()
        return True

    def _get_fmu_state(self):
        return {"core": None if self._core is None else self._core.get_state(),
                "values": {k: v.copy() for k, v in self.values.items()},
                "strings": dict(self._strings), "failed": self.failed}

    def _set_fmu_state(self, state) -> None:
        for k, v in state["values"].items():
            self.values[k][:] = v
        self._strings.update(state["strings"])
        self.failed = state["failed"]
        if state["core"] is not None and self._core is not None:
            self._core.set_state(state["core"])

    def _publish(self) -> None:
        core, v = self._core, self.values
        v["q"][:] = core.q
        v["dq"][:] = core.dq
        v["contact"][:] = core.contact
        v["grf"][:] = core.grf
        v["p_foot"][:] = core.p_foot
