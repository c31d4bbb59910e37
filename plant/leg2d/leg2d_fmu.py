"""FMI 2.0 co-simulation shell of :class:`plant.leg2d.model.Leg2DPlant` (``quadcosim build``).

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

from pythonfmu.default_experiment import DefaultExperiment
from quadcosim.fmu_shell import Block
from quadcosim.params.contract_leg2d import N_FEET, N_JOINTS, N_Q
from quadcosim.plant.leg2d.params import DEFAULT_LEG2D_FILE, Leg2DParams, validate_leg2d
from quadcosim.plant.plant_fmu import CAN_GET_AND_SET_STATE, OUTPUT_DEPENDENCIES, PlantSlave

__all__ = ["CAN_GET_AND_SET_STATE", "OUTPUT_DEPENDENCIES", "Leg2DPlant"]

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


class Leg2DPlant(PlantSlave):
    """The Exudyn planar single leg as an FMI 2.0 co-simulation slave."""

    author = "quadcosim"
    description = "Exudyn planar single leg (thesis ETH 2011, §2.5.1) with soft foot contact"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)
    PARAMETERS = ("params/leg2d.toml", DEFAULT_LEG2D_FILE, Leg2DParams)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for block in IO_BLOCKS:
            self.add_block(block, 0.0)

    def make_core(self, params):
        from quadcosim.plant.leg2d.model import Leg2DPlant as Core

        validate_leg2d(params, f"FMU instance {self.instance_name!r}")
        core = Core(params)
        core.reset(params.initial.q, params.initial.dq, t0=self._t0)
        return core

    def apply_inputs(self, core, current_time: float) -> None:
        core.set_torques(self.values["T"])

    def publish(self, core) -> None:
        v = self.values
        v["q"][:] = core.q
        v["dq"][:] = core.dq
        v["contact"][:] = core.contact
        v["grf"][:] = core.grf
        v["p_foot"][:] = core.p_foot
