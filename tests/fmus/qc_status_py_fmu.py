"""Test FMU for our FMU binary: every status a Python unit can give, and its log messages.

``fmi2DoStep`` acts on the Integer input ``mode``:

====  =====================================================================
0     OK; ``y += u * h`` (an integrator, so a state to save and restore)
1     returns ``Fmi2Status.warning``
2     returns False: Discard (the step is not taken)
3     returns ``Fmi2Status.error``
4     ``self.fail(..., fatal=True)``: Fatal
5     raises ``ZeroDivisionError``: Error with the exception in the log
6     ends the simulation: ``terminated = True`` and Discard
7     logs a message with ``%`` signs at status OK and returns OK
====  =====================================================================

``label`` (String parameter) and ``y`` (Real output), a tunable parameter ``gain``.
"""

from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Real
from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
CAN_GET_AND_SET_STATE = True


class QcStatusPy(BlockSlave):
    """Returns the status its ``mode`` input asks for."""

    author = "quadcosim tests"
    description = "every fmi2Status from the Python side"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_block(Block("u", None, "input"), 1.0)
        self.add_block(Block("mode", None, "input", kind="Integer"), 0)
        self.add_block(Block("y", None, "output"), 0.0)
        self.add_block(Block("flag", None, "output", kind="Boolean"), False)
        self.add_string("label", "start")
        self.gain = 1.0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable,
                                    description="a plain pythonfmu variable (Python getter)"))
        self.terminated = False

    def do_step(self, current_time: float, step_size: float):
        v = self.values
        mode = int(v["mode"][0])
        if mode == 1:
            self.log("mode 1: a warning", Fmi2Status.warning)
            return Fmi2Status.warning
        if mode == 2:
            return False
        if mode == 3:
            self.log("mode 3: an error", Fmi2Status.error)
            return Fmi2Status.error
        if mode == 4:
            return self.fail("mode 4: fatal", fatal=True)
        if mode == 5:
            return 1 / 0
        if mode == 6:
            self.terminated = True
            return False
        if mode == 7:
            self.log(f"100% of {self._strings['label']} at %d %s t = {current_time}")
        v["y"][0] += self.gain * v["u"][0] * step_size
        v["flag"][0] = v["y"][0] > 0.5
        return True

    def _get_fmu_state(self):
        return {"values": {k: a.copy() for k, a in self.values.items()},
                "strings": dict(self._strings), "gain": self.gain}

    def _set_fmu_state(self, state) -> None:
        for k, a in state["values"].items():
            self.values[k][:] = a
        self._strings.update(state["strings"])
        self.gain = state["gain"]
