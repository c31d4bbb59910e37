"""A controller FMU that misses contract variables: it reads only q[1..18] and writes T."""

from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}


class QcBlindController(BlockSlave):
    """No dq, no contact inputs: the master must reject it."""

    author = "quadcosim tests"
    description = "incomplete controller"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("q", 18, "input"), 0.0)
        self.add_block(Block("gain", None, "parameter"), 1.0)
        self.add_block(Block("T", 12, "output"), 0.0)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
