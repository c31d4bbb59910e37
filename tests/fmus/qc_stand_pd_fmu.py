"""A StandPD-like test controller: T = K (q0 - q) - D dq per joint, sampled every step.

Meets the controller contract (params.contract): inputs q, dq, contact; outputs T. Gains
K = (30, 60, 60) N m/rad and D = (1, 2, 2) N m s/rad per leg (HAA, HFE, KFE), nominal stand
q0 = (0, -0.6, 1.2) per leg. Sampled with period ``Ts`` (a multiple of the step): at every
sample the torques are computed in do_step from the inputs at the start of the step and held
until the next sample. No direct feedthrough.
"""

import numpy as np
from quadcosim.fmu_shell import Block, BlockSlave

N_LEGS, N_Q, N_T = 4, 18, 12
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}


class QcStandPD(BlockSlave):
    """Joint PD towards the nominal stand."""

    author = "quadcosim tests"
    description = "joint PD stand controller for master tests"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("q", N_Q, "input"), 0.0)
        self.add_block(Block("dq", N_Q, "input"), 0.0)
        self.add_block(Block("contact", N_LEGS, "input", kind="Boolean"), False)
        self.add_block(Block("K", N_T, "parameter", unit="N.m/rad"), [30.0, 60.0, 60.0] * N_LEGS)
        self.add_block(Block("D", N_T, "parameter"), [1.0, 2.0, 2.0] * N_LEGS)
        self.add_block(Block("q0", N_T, "parameter"), [0.0, -0.6, 1.2] * N_LEGS)
        self.add_block(Block("Ts", None, "parameter", unit="s"), 1e-3)
        self.add_block(Block("T", N_T, "output", unit="N.m"), 0.0)
        self._n = 0

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        every = max(round(v["Ts"][0] / step_size), 1)
        if self._n % every == 0:
            v["T"][:] = v["K"] * (v["q0"] - v["q"][6:]) - v["D"] * v["dq"][6:]
        self._n += 1
        return bool(np.all(np.isfinite(v["T"])))
