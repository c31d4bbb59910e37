"""The joint-PD controller of examples/python_controller/ written with plain pythonfmu (no
project code): what a user of pythonfmu writes. Build and check it:

    pythonfmu build -f examples/pythonfmu_controller/joint_pd_plain.py --dest build/units
    quadcosim validate build/units/JointPDPlain.fmu --role controller
    quadcosim fix-description build/units/JointPDPlain.fmu   # the repair validate proposes

then run it as any controller: ``quadcosim run --system stand --controller
build/units/JointPDPlain.fmu``. pythonfmu's own binary runs it inside the host's Python.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: the nominal stand (rad): legs FL, FR, RL, RR, each (HAA, HFE, KFE)
STAND = (0.0, -0.6, 1.2) * 4


class JointPDPlain(Fmi2Slave):
    """Joint PD holding the nominal stand, T = kp (q_ref - q) - kd dq (N m)."""

    author = "quadcosim example"
    description = "Joint PD that holds the nominal stand (plain pythonfmu)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.kp, self.kd = 100.0, 2.0
        self.register_variable(Real("kp", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("kd", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.q, self.dq, self.contact, self.T = [0.0] * 18, [0.0] * 18, [False] * 4, [0.0] * 12
        for name, n in (("q", 18), ("dq", 18)):
            for i in range(n):
                self.register_variable(Real(f"{name}[{i + 1}]", causality=Fmi2Causality.input,
                                            getter=self._get(name, i),
                                            setter=self._set(name, i)))
        for i in range(4):  # pythonfmu gives Booleans variability continuous unless told
            self.register_variable(Boolean(f"contact[{i + 1}]", causality=Fmi2Causality.input,
                                           variability=Fmi2Variability.discrete,
                                           getter=self._get("contact", i),
                                           setter=self._set("contact", i)))
        for i in range(12):
            self.register_variable(Real(f"T[{i + 1}]", causality=Fmi2Causality.output,
                                        getter=self._get("T", i)))

    def _get(self, name: str, i: int):
        return lambda: getattr(self, name)[i]

    def _set(self, name: str, i: int):
        return lambda value: getattr(self, name).__setitem__(i, value)

    def do_step(self, current_time: float, step_size: float) -> bool:
        for j in range(12):
            self.T[j] = self.kp * (STAND[j] - self.q[6 + j]) - self.kd * self.dq[6 + j]
        return True
