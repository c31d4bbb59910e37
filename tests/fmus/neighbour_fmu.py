"""A second, unrelated pythonfmu FMU with module-level state, to run beside the plant FMU."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

#: module-level global shared by every instance of this FMU in a process
STEPS_TAKEN = [0]


class Neighbour(Fmi2Slave):
    """y = number of do_step calls made by all instances so far (a deliberately global count)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        STEPS_TAKEN[0] += 1
        self.y = float(STEPS_TAKEN[0])
        return True
