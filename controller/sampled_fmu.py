"""What both controller FMUs share: the contract variables, sampling with zero-order hold.

Not an FMU by itself: :mod:`controller.raibert.raibert_fmu` and
:mod:`controller.standpd.standpd_fmu` each
define one subclass (the FMU class) that names its core, its parameter file and its diagnostic
outputs.

Sampling: the master steps the FMU at its communication step h; the controller's sample period
``control.sample_period`` Ts must be an integer multiple m of h (checked at the first
``do_step``, the first time h is known; the master checks it before initialization too). At
every m-th step, at time t_k = t0 + k Ts, the core is called with the inputs the master set for
that time; the resulting torques are the output from then on until the next sample (zero-order
hold). Before the first sample the torque output is 0. No output depends directly on an input,
so a master can step plant and controller in parallel (Jacobi); the torques computed at t_k
then act on the plant over [t_k + h, t_k + h + Ts): one communication step of delay.
"""

from __future__ import annotations

import math

import numpy as np

from controller.base import module_build
from fmu_shell import Block, BlockSlave
from params.contract import N_JOINTS, N_LEGS, N_Q

#: no output depends directly on an input (sampled controller, see module docstring)
OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
#: relative tolerance on the communication step: a master that counts time in integers
#: (libcosim: ns) passes t_{n+1} - t_n, which for 1 ms varies in the last bit
_STEP_RTOL = 1e-9
#: fmi2GetFMUstate/fmi2SetFMUstate: a deep copy of the core and of every variable (in memory)
CAN_GET_AND_SET_STATE = True

#: the quadruped's controller contract (SPEC §4)
CONTRACT_BLOCKS = (
    Block("q", N_Q, "input", description="plant generalized coordinates (thesis §2.5 layout)"),
    Block("dq", N_Q, "input", description="plant generalized velocities (thesis §2.5 layout)"),
    Block("contact", N_LEGS, "input", kind="Boolean",
          description="foot contact flags FL, FR, RL, RR"),
    Block("T", N_JOINTS, "output", description="joint torques, held between samples",
          unit="N.m"),
)
#: the quadruped's command inputs with their start values, in the order the core expects them
COMMANDS = (
    (Block("vx_des", None, "input", description="desired forward velocity of the CoM, heading "
           "frame (world rotated by the yaw)", unit="m/s"), 0.0),
    (Block("vy_des", None, "input", description="desired sideways velocity of the CoM, "
           "heading frame", unit="m/s"), 0.0),
    (Block("yaw_des", None, "input", description="desired yaw angle, world frame", unit="rad"),
     0.0),
)


def core_state(core) -> dict:
    """A copy of a controller core's attributes but ``params``: plain numbers, tuples and
    lists (the cores keep nothing else), also when the core is compiled with mypyc."""
    import copy

    return copy.deepcopy({k: v for k, v in core.__getstate__().items() if k != "params"})


def restore_core(core, state: dict) -> None:
    """Give ``core`` the attributes of :func:`core_state` (its own ``params`` kept)."""
    import copy

    full = dict(core.__getstate__())
    full.update(copy.deepcopy(state))
    if hasattr(core, "__setstate__"):  # mypyc's classes
        core.__setstate__(full)
    else:
        core.__dict__.update(full)


class SampledController(BlockSlave):
    """Base of the controller FMU classes; subclasses set the class attributes below."""

    #: (relative path in resources, repository fallback, schema class)
    PARAMETERS: tuple = ()
    #: contract blocks (inputs q, dq, contact; output T) and the number of torques
    CONTRACT: tuple[Block, ...] = CONTRACT_BLOCKS
    N_TORQUES: int = N_JOINTS
    #: command input blocks with start values, in the order of the core's ``command`` argument
    COMMANDS: tuple[tuple[Block, float], ...] = COMMANDS
    #: extra output blocks (diagnostics) and how to read them from the core
    DIAGNOSTICS: tuple[tuple[Block, object], ...] = ()

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        rel, fallback, schema = self.PARAMETERS
        self.add_parameter_file(self.shipped_file(rel, fallback), schema)
        buffers = self.shared_buffers(self.CONTRACT + tuple(b for b, _ in self.DIAGNOSTICS))
        for block in self.CONTRACT:
            self.add_block(block, 0.0, buffer=buffers[block.name])
        # the commands side by side in one array: handed to the core as its command vector
        self._commands = np.zeros(len(self.COMMANDS))
        for k, (block, start) in enumerate(self.COMMANDS):
            self.add_block(block, start, buffer=self._commands[k:k + 1])
        for block, _ in self.DIAGNOSTICS:
            self.add_block(block, 0, buffer=buffers[block.name])
        self._diagnostics = tuple((self.values[b.name], read) for b, read in self.DIAGNOSTICS)
        self._core = None
        self._t0 = 0.0
        self._every = 0  # steps per sample, known at the first do_step
        self._h = 0.0
        self._n = 0

    # subclasses: build the core from the resolved parameters; return its sample period
    def make_core(self, params):  # pragma: no cover - abstract
        raise NotImplementedError

    def sample_period(self, params) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def setup_experiment(self, start_time, stop_time, tolerance) -> None:
        self._t0 = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            self._params = self.resolve_parameters()
            self._core = self.make_core(self._params)
            self._core.reset(self._t0, self.values["q"], self.values["dq"])
        except Exception as exc:
            self.fail(f"initialization failed: {exc}")
            raise
        self._n = 0
        self.log(f"controller core {type(self._core).__name__}: "
                 f"{module_build(type(self._core).__module__)}")

    def _get_fmu_state(self):
        # plain data (fmu_shell.state_codec): the core's attributes but its parameters, which
        # the unit holds anyway (self._params)
        return {"core": None if self._core is None else core_state(self._core),
                "values": {k: v.copy() for k, v in self.values.items()},
                "strings": dict(self._strings), "failed": self.failed,
                "grid": (self._t0, self._every, self._h, self._n)}

    def _set_fmu_state(self, state) -> None:
        for k, v in state["values"].items():
            self.values[k][:] = v
        self._strings.update(state["strings"])
        self.failed = state["failed"]
        if state["core"] is None:
            self._core = None
        else:
            if self._core is None:  # e.g. after fmi2Reset: the parameters as they are now
                self._params = self.resolve_parameters()
                self._core = self.make_core(self._params)
            restore_core(self._core, state["core"])
        self._t0, self._every, self._h, self._n = state["grid"]

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failed is not None:
            return self.fail(f"do_step at t = {current_time} s after an earlier failure: "
                             f"{self.failed}")
        if self._core is None:
            return self.fail("do_step called before initialization")
        if self._every == 0:
            from controller.params import check_sample_period

            try:
                self._every = check_sample_period(self.sample_period(self._params), step_size)
            except Exception as exc:
                return self.fail(f"t = {current_time} s: {exc}")
            self._h = step_size
        elif abs(step_size - self._h) > _STEP_RTOL * self._h:  # round-off (libcosim) is fine
            return self.fail(f"t = {current_time} s: communication step changed from "
                             f"{self._h!r} s to {step_size!r} s; the sample grid needs a fixed "
                             "step")
        expected = self._t0 + self._n * self._h
        if abs(current_time - expected) > 1e-9 * max(1.0, abs(expected)):
            return self.fail(f"do_step at t = {current_time!r} s, expected t = {expected!r} s "
                             "(fixed-step grid t0 + n h)")
        if self._n % self._every == 0:
            v = self.values
            try:
                torques = self._core.step(current_time, v["q"], v["dq"], v["contact"],
                                          self._commands)
                if not (isinstance(torques, np.ndarray) and torques.shape == (self.N_TORQUES,)):
                    torques = np.asarray(torques, dtype=float)
            except Exception as exc:
                return self.fail(f"controller core failed at t = {current_time:.6f} s: "
                                 f"{type(exc).__name__}: {exc}")
            if torques.shape != (self.N_TORQUES,) or not math.isfinite(torques.dot(torques)):
                if torques.shape != (self.N_TORQUES,) or not np.isfinite(torques).all():
                    return self.fail(f"controller core returned non-finite or malformed torques "
                                     f"at t = {current_time:.6f} s: {torques.tolist()}")
            v["T"][:] = torques
            for out, read in self._diagnostics:
                out[:] = read(self._core)
        self._n += 1
        return True
