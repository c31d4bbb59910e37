"""Test FMU for our FMU binary: Integers that go through the unit's Python getter and setter.

``wide`` (Integer input) and ``echo`` (Integer output, ``wide + 2**40`` after a step) are plain
pythonfmu variables (no block), so the binary passes their values through Python: an FMI 3.0
Int64 must arrive and come back with all 64 bits (2**40 + 1 in, 2**41 + 1 out), and an FMI 2.0
get of ``echo`` (never within 32 bits) must be an error that names it. The unit declares no
log categories (a binary once leaked the empty list of them).
"""

from typing import ClassVar

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu.variables import Integer
from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
CAN_GET_AND_SET_STATE = True


class QcWidePy(BlockSlave):
    """An integrator with a 64-bit integer passed through Python."""

    author = "quadcosim tests"
    description = "Int64 values through the unit's getter and setter"
    log_categories: ClassVar[dict[str, str]] = {}

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("u", None, "input"), 1.0)
        self.add_block(Block("y", None, "output"), 0.0)
        self.wide = 0
        self.echo = 2**40
        self.register_variable(Integer("wide", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Integer("echo", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete))

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.echo = int(self.wide) + 2**40
        self.values["y"][0] += self.values["u"][0] * step_size
        return True

    def _get_fmu_state(self):
        return {"y": self.values["y"].copy(), "u": self.values["u"].copy(), "wide": self.wide,
                "echo": self.echo}

    def _set_fmu_state(self, state) -> None:
        self.values["y"][:] = state["y"]
        self.values["u"][:] = state["u"]
        self.wide = state["wide"]
        self.echo = state["echo"]
