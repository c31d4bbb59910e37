"""Test FMU that fails on purpose: parameter ``mode`` picks how, ``fail_time`` when (s).

mode 0 never fails; 1 ``do_step`` returns False after logging an error (FMPy sees Discard);
2 ``do_step`` raises (pythonfmu turns it into Fatal); 3 logs a warning-level message each
step and goes on; 4 returns a non-finite output.
"""

from pythonfmu.enums import Fmi2Status
from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}


class QcFaulty(BlockSlave):
    """y = time; fails as ``mode`` says once t >= fail_time."""

    author = "quadcosim tests"
    description = "fails on purpose"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("mode", None, "parameter", kind="Integer"), 0)
        self.add_block(Block("fail_time", None, "parameter"), 0.05)
        self.add_block(Block("u", None, "input"), 0.0)
        self.add_block(Block("y", None, "output"), 0.0)

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        mode = int(v["mode"][0])
        if current_time >= v["fail_time"][0] - 1e-12:
            if mode == 1:
                return self.fail(f"cannot step from t = {current_time:.6f} s (mode 1)")
            if mode == 2:
                raise RuntimeError(f"exception in do_step at t = {current_time:.6f} s")
            if mode == 3:
                self.log(f"suspicious at t = {current_time:.6f} s", Fmi2Status.warning)
            if mode == 4:
                v["y"][0] = float("nan")
                return True
        v["y"][0] = current_time + step_size
        return True
