"""Test FMU with a known discrete solution: x_{n+1} = a x_n + b u_n, output y = x.

With a constant input u the closed form is ``x_n = a^n x0 + b u (1 - a^n) / (1 - a)``. It also
outputs ``t_seen``, the ``current_time + step_size`` of its last ``do_step`` (the grid the
master drives), and ``steps``, the number of steps taken.
"""

from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}


class QcLinear(BlockSlave):
    """Discrete first-order system for master tests."""

    author = "quadcosim tests"
    description = "x[n+1] = a x[n] + b u[n]"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name, start in (("a", 0.9), ("b", 0.5), ("x0", 1.0)):
            self.add_block(Block(name, None, "parameter"), start)
        self.add_block(Block("u", None, "input"), 2.0)
        self.add_block(Block("y", None, "output"), 0.0)
        self.add_block(Block("t_seen", None, "output"), 0.0)
        self.add_block(Block("steps", None, "output", kind="Integer"), 0)

    def exit_initialization_mode(self) -> None:
        self.values["y"][0] = self.values["x0"][0]

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        v["y"][0] = v["a"][0] * v["y"][0] + v["b"][0] * v["u"][0]
        v["t_seen"][0] = current_time + step_size
        v["steps"][0] += 1
        return True
