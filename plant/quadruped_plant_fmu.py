"""FMI 2.0 co-simulation shell of :class:`plant.model.QuadrupedPlant` (``quadcosim build``).

Variables (SPEC §4; vectors are 1-based scalars ``name[i]``):

* inputs  ``T[1..12]`` joint torques (N m); ``F_ext[1..3]`` (N) and ``M_ext[1..3]`` (N m),
  an external force and torque on the body at its CoG, world frame (pushes); ``kick_q[1..6]``,
  ``kick_dq[1..6]`` and the Integer ``kick_count``: when the counter changes, the base state
  jumps by those increments at the start of the next step (disturbances).
* outputs ``q[1..18]``, ``dq[1..18]`` (thesis layout), ``contact[1..4]`` (Boolean, FL FR RL RR),
  ``grf[1..12]`` ground reaction forces on the feet and ``p_foot[1..12]`` foot positions, world
  frame, (x, y, z) per leg.
* parameters: every entry of ``params/mech.toml`` as ``section.key`` (vectors ``section.key[i]``),
  including the initial state ``initial.q[1..18]``, ``initial.dq[1..18]``.

No output depends directly on an input (the plant is a state-space system without feedthrough);
:mod:`cosim.build` writes that into ``ModelStructure``.
"""

from __future__ import annotations

from fmu_shell import Block, BlockSlave
from pythonfmu.default_experiment import DefaultExperiment

from params.contract import N_JOINTS, N_LEGS, N_Q
from plant.params import DEFAULT_MECH_FILE, MechParams, validate_mech

#: output name -> inputs it depends on directly (none: no feedthrough)
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: fmi2GetFMUstate/fmi2SetFMUstate are supported (in memory, not serialized)
CAN_GET_AND_SET_STATE = True

IO_BLOCKS = (
    Block("T", N_JOINTS, "input", description="joint torque, joints FL..RR x (HAA, HFE, KFE)",
          unit="N.m"),
    Block("F_ext", 3, "input", description="external force on the body CoG, world frame",
          unit="N"),
    Block("M_ext", 3, "input", description="external torque on the body, world frame",
          unit="N.m"),
    Block("kick_q", 6, "input", description="increment of (x, y, z, roll, pitch, yaw) applied "
          "instantaneously when kick_count changes (m, rad; world frame)"),
    Block("kick_dq", 6, "input", description="increment of the base velocities applied "
          "instantaneously when kick_count changes (m/s, rad/s; world frame, Euler rates)"),
    Block("kick_count", None, "input", kind="Integer",
          description="a change of this counter applies kick_q and kick_dq once, at the start "
          "of the next step"),
    Block("q", N_Q, "output", description="generalized coordinates (thesis §2.5 layout)"),
    Block("dq", N_Q, "output", description="generalized velocities (thesis §2.5 layout)"),
    Block("contact", N_LEGS, "output", kind="Boolean",
          description="foot in contact (z <= 0, eq. 2.6), legs FL, FR, RL, RR"),
    Block("grf", 3 * N_LEGS, "output", description="ground reaction force on each foot, world "
          "frame, (fx, fy, fz) per leg FL, FR, RL, RR", unit="N"),
    Block("p_foot", 3 * N_LEGS, "output", description="foot position, world frame, (x, y, z) "
          "per leg FL, FR, RL, RR", unit="m"),
)


class QuadrupedPlant(BlockSlave):
    """The Exudyn quadruped plant as an FMI 2.0 co-simulation slave."""

    author = "quadcosim"
    description = "Exudyn quadruped (StarlETH-like, thesis ETH 2011) with soft foot contact"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_parameter_file(self.shipped_file("params/mech.toml", DEFAULT_MECH_FILE),
                                MechParams)
        for block in IO_BLOCKS:
            self.add_block(block, 0.0)
        self._core = None
        self._t0 = 0.0
        self._kicks_applied = 0

    # ------------------------------------------------------------------ FMI calls
    def setup_experiment(self, start_time, stop_time, tolerance) -> None:
        self._t0 = float(start_time)

    def enter_initialization_mode(self) -> None:
        # publish the initial outputs already in initialization mode, so that a master's
        # fixed-point iteration there sees the real q0; problems are reported at exit
        try:
            self._build_core()
        except Exception:
            self._core = None

    def _build_core(self) -> None:
        from plant.model import QuadrupedPlant as Core

        mech = self.resolve_parameters()
        validate_mech(mech, f"FMU instance {self.instance_name!r}")
        self._core = Core(mech)
        self._core.reset(mech.initial.q, mech.initial.dq, t0=self._t0)
        self._kicks_applied = int(self.values["kick_count"][0])
        self._publish()

    def exit_initialization_mode(self) -> None:
        try:
            self._build_core()  # again: parameters may have been set in initialization mode
        except Exception as exc:  # reported through the FMI logger, then Fatal (pythonfmu)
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
            return self.fail(
                f"do_step at t = {current_time!r} s but the plant is at t = {core.time!r} s "
                "(the plant cannot go back or skip time)")
        v = self.values
        try:
            if v["kick_count"][0] != self._kicks_applied:
                core.kick(v["kick_q"], v["kick_dq"])
                self._kicks_applied = int(v["kick_count"][0])
                self.log(f"t = {current_time:.6f} s: state kick q += {list(v['kick_q'])}, "
                         f"dq += {list(v['kick_dq'])}")
            core.set_torques(v["T"])
            core.set_wrench(v["F_ext"], v["M_ext"])
            core.step(step_size)
        except Exception as exc:
            return self.fail(f"t = {current_time:.6f} s, step {step_size!r} s: {exc}")
        self._publish()
        return True

    # FMU state (canGetAndSetFMUstate): the whole Exudyn state plus every variable value, so that
    # a rollback continues bit for bit (tests/test_plant_fmu.py)
    def _get_fmu_state(self):
        return {"core": None if self._core is None else self._core.get_state(),
                "values": {k: v.copy() for k, v in self.values.items()},
                "strings": dict(self._strings), "failed": self.failed,
                "kicks": self._kicks_applied}

    def _set_fmu_state(self, state) -> None:
        for k, v in state["values"].items():
            self.values[k][:] = v
        self._strings.update(state["strings"])
        self.failed = state["failed"]
        self._kicks_applied = state["kicks"]
        if state["core"] is not None and self._core is not None:
            self._core.set_state(state["core"])

    def _publish(self) -> None:
        v = self.values
        self._core.write_outputs(v["q"], v["dq"], v["contact"], v["grf"], v["p_foot"])
