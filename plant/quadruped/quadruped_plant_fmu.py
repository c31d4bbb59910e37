"""FMI 2.0 co-simulation shell of :class:`plant.quadruped.model.QuadrupedPlant` (``quadcosim
build``).

Variables (docs/contract.md; vectors are 1-based scalars ``name[i]``):

* inputs  ``T[1..12]`` joint torques (N m); ``F_ext[1..3]`` (N) and ``M_ext[1..3]`` (N m),
  an external force and torque on the body at its CoG, world frame (pushes); ``kick_q[1..6]``,
  ``kick_dq[1..6]`` and the Integer ``kick_count``: when the counter changes, the base state
  jumps by those increments at the start of the next step (disturbances).
* outputs ``q[1..18]``, ``dq[1..18]`` (thesis layout), ``contact[1..4]`` (Boolean, FL FR RL RR),
  ``grf[1..12]`` ground reaction forces on the feet, ``p_foot[1..12]`` foot positions and
  ``v_slip[1..12]`` the feet's velocities along the terrain in contact, world frame, (x, y, z)
  per leg; ``slipping[1..4]`` (Boolean): the foot's friction force is at its limit.
* parameters: every entry of ``params/mech.toml`` as ``section.key`` (vectors ``section.key[i]``),
  including the initial state ``initial.q[1..18]``, ``initial.dq[1..18]`` and the ground
  ``ground.*`` (terrain, friction, contact law).

No output depends directly on an input (the plant is a state-space system without feedthrough);
:mod:`cosim.export.builder` writes that into ``ModelStructure``.
"""

from __future__ import annotations

from pythonfmu.default_experiment import DefaultExperiment
from quadcosim.fmu_shell import Block
from quadcosim.params.contract import N_JOINTS, N_LEGS, N_Q
from quadcosim.plant.plant_fmu import CAN_GET_AND_SET_STATE, OUTPUT_DEPENDENCIES, PlantSlave
from quadcosim.plant.quadruped.params import DEFAULT_MECH_FILE, MechParams, validate_mech

__all__ = ["CAN_GET_AND_SET_STATE", "OUTPUT_DEPENDENCIES", "QuadrupedPlant"]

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
    Block("v_slip", 3 * N_LEGS, "output", description="foot velocity tangential to the terrain "
          "while in contact (0 in the air), world frame, (x, y, z) per leg FL, FR, RL, RR",
          unit="m/s"),
    Block("slipping", N_LEGS, "output", kind="Boolean",
          description="foot slipping: its tangential force at the Coulomb limit mu f_n "
          "(ground.mu), legs FL, FR, RL, RR"),
)


class QuadrupedPlant(PlantSlave):
    """The Exudyn quadruped plant as an FMI 2.0 co-simulation slave."""

    author = "quadcosim"
    description = "Exudyn quadruped (StarlETH-like, thesis ETH 2011) with soft foot contact"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)
    PARAMETERS = ("params/mech.toml", DEFAULT_MECH_FILE, MechParams)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        buffers = self.shared_buffers(IO_BLOCKS)
        for block in IO_BLOCKS:
            self.add_block(block, 0.0, buffer=buffers[block.name])
        self._kicks_applied = 0

    def make_core(self, mech):
        from quadcosim.plant.quadruped.model import QuadrupedPlant as Core

        validate_mech(mech, f"FMU instance {self.instance_name!r}")
        core = Core(mech)
        core.reset(mech.initial.q, mech.initial.dq, t0=self._t0)
        self._kicks_applied = int(self.values["kick_count"][0])
        return core

    def apply_inputs(self, core, current_time: float) -> None:
        v = self.values
        if v["kick_count"][0] != self._kicks_applied:
            core.kick(v["kick_q"], v["kick_dq"])
            self._kicks_applied = int(v["kick_count"][0])
            self.log(f"t = {current_time:.6f} s: state kick q += {list(v['kick_q'])}, "
                     f"dq += {list(v['kick_dq'])}")
        core.set_torques(v["T"])
        core.set_wrench(v["F_ext"], v["M_ext"])

    def publish(self, core) -> None:
        v = self.values
        core.write_outputs(v["q"], v["dq"], v["contact"], v["grf"], v["p_foot"], v["v_slip"],
                           v["slipping"])

    def extra_state(self) -> dict:
        return {"kicks": self._kicks_applied}

    def restore_extra_state(self, state: dict) -> None:
        self._kicks_applied = state["kicks"]
