"""A minimal controller in Python that meets the controller contract (docs/contract.md).

It holds every joint at the nominal stand with a joint PD, T = kp (q_ref - q) - kd dq (N m),
the same idea as the project's StandPD, in about forty lines on the project's FMU shell
(`fmu_shell.BlockSlave`: each variable block is a numpy array the FMU binary reads and writes
directly). Build it, run it on the stand system, compare it with StandPD:

    quadcosim build-unit examples/python_controller/joint_pd.py --out build/examples
    quadcosim run --system stand --controller build/examples/JointPD.fmu --out results/joint-pd
    quadcosim run --system stand --out results/standpd
    quadcosim plot results/joint-pd results/standpd --out results/compare

Contract (docs/contract.md): inputs q[1..18], dq[1..18] (thesis layout, world frame for the
body, rad for the joints), contact[1..4] (Boolean, FL FR RL RR) and the commands vx_des,
vy_des, yaw_des; output T[1..12] (N m, joint order of q[7..18]).
"""

from __future__ import annotations

import numpy as np
from quadcosim.fmu_shell import Block, BlockSlave

#: no output depends directly on an input (the torques are computed in do_step)
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: fmi2GetFMUstate/fmi2SetFMUstate: the state is the variables' values
CAN_GET_AND_SET_STATE = True

#: the nominal stand (rad): legs FL, FR, RL, RR, each (HAA, HFE, KFE)
STAND = (0.0, -0.6, 1.2) * 4


class JointPD(BlockSlave):
    """Joint PD holding the nominal stand."""

    author = "quadcosim example"
    description = "Joint PD that holds the nominal stand (example of a Python controller)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("q", 18, "input", description="generalized coordinates"), 0.0)
        self.add_block(Block("dq", 18, "input", description="generalized velocities"), 0.0)
        self.add_block(Block("contact", 4, "input", kind="Boolean",
                             description="foot contact FL, FR, RL, RR"), False)
        for name in ("vx_des", "vy_des", "yaw_des"):  # commands: accepted, not used
            self.add_block(Block(name, None, "input", description="command (unused)"), 0.0)
        self.add_block(Block("T", 12, "output", description="joint torques", unit="N.m"),
                       0.0)
        self.add_block(Block("kp", None, "parameter", description="joint stiffness",
                             unit="N.m/rad"), 100.0)
        self.add_block(Block("kd", None, "parameter", description="joint damping",
                             unit="N.m.s/rad"), 2.0)
        self._q_ref = np.array(STAND)

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        v["T"][:] = v["kp"][0] * (self._q_ref - v["q"][6:]) - v["kd"][0] * v["dq"][6:]
        return True
