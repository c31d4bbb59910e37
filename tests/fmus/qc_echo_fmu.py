"""Test FMU for connections and the coupling delay.

* ``held`` (no feedthrough): after ``do_step`` from t_n, the value ``u`` had at t_n;
* ``direct`` (direct feedthrough, declared in ``OUTPUT_DEPENDENCIES``): ``2 u`` at once;
* ``flag_out`` (Boolean, no feedthrough): ``flag_in`` held like ``held``;
* ``count_out`` (Integer, feedthrough): ``count_in + 1``.
"""

from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {"direct": ["u"], "count_out": ["count_in"]}


class QcEcho(BlockSlave):
    """Echoes its inputs with and without delay."""

    author = "quadcosim tests"
    description = "held = u of the previous step, direct = 2 u"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("u", None, "input"), 0.0)
        self.add_block(Block("flag_in", None, "input", kind="Boolean"), False)
        self.add_block(Block("count_in", None, "input", kind="Integer"), 0)
        self.add_block(Block("held", None, "output"), -1.0)
        self.add_block(Block("direct", None, "output"), 0.0)
        self.add_block(Block("flag_out", None, "output", kind="Boolean"), False)
        self.add_block(Block("count_out", None, "output", kind="Integer"), 1)

    def _feedthrough(self) -> None:
        v = self.values
        v["direct"][0] = 2.0 * v["u"][0]
        v["count_out"][0] = v["count_in"][0] + 1

    def set_real(self, vrs, values) -> None:
        super().set_real(vrs, values)
        self._feedthrough()

    def set_integer(self, vrs, values) -> None:
        super().set_integer(vrs, values)
        self._feedthrough()

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        v["held"][0] = v["u"][0]
        v["flag_out"][0] = v["flag_in"][0]
        return True
