"""A controller FMU that fails on purpose in the closed loop with the plant.

Meets the controller contract (inputs q, dq, contact; outputs T) with the joint PD of
``qc_stand_pd_fmu.py`` (K = (30, 60, 60) N m/rad, D = (1, 2, 2) N m s/rad per leg, stand pose
(0, -0.6, 1.2) rad), until ``t >= fail_time`` (s); then, as the Integer parameter ``mode``
says: 1 ``do_step`` raises (pythonfmu returns Fatal), 2 the torques become NaN, 3 the torques
become +inf, 4 ``do_step`` returns False after logging an error (Discard). Mode 0 never fails.
"""

import numpy as np
from quadcosim.fmu_shell import Block, BlockSlave

N_LEGS, N_Q, N_T = 4, 18, 12
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: mode -> what happens once t >= fail_time
MODES = {0: "none", 1: "raise", 2: "nan", 3: "inf", 4: "discard"}


class QcFaultController(BlockSlave):
    """Joint PD that breaks at ``fail_time`` in the way ``mode`` picks."""

    author = "quadcosim tests"
    description = "controller that fails on purpose"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("q", N_Q, "input"), 0.0)
        self.add_block(Block("dq", N_Q, "input"), 0.0)
        self.add_block(Block("contact", N_LEGS, "input", kind="Boolean"), False)
        self.add_block(Block("mode", None, "parameter", kind="Integer"), 0)
        self.add_block(Block("fail_time", None, "parameter", unit="s"), 0.05)
        self.add_block(Block("T", N_T, "output", unit="N.m"), 0.0)

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        v["T"][:] = (np.array([30.0, 60.0, 60.0] * N_LEGS) * (np.array([0.0, -0.6, 1.2] * N_LEGS)
                     - v["q"][6:]) - np.array([1.0, 2.0, 2.0] * N_LEGS) * v["dq"][6:])
        if current_time < v["fail_time"][0] - 1e-12:
            return True
        mode = int(v["mode"][0])
        if mode == 1:
            raise RuntimeError(f"controller exception at t = {current_time:.6f} s")
        if mode == 2:
            v["T"][4] = float("nan")
        elif mode == 3:
            v["T"][:] = float("inf")
        elif mode == 4:
            return self.fail(f"controller gives up at t = {current_time:.6f} s")
        return True
