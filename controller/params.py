"""Schemas of the controllers' parameter files: ``params/raibert.toml`` and ``params/standpd.toml``.

They are the build-time checks of the controller FMUs (:mod:`cosim.export.c_unit` loads each
file with its schema: start values, units, bounds and docs of the FMU parameters) and what the
C laws' binding (:mod:`controller.c.binding`) is built from; the C laws' ``init`` re-checks
every constraint at run time. Both files follow the rules of :mod:`params`: every entry is
``{ value, unit, doc }``, unknown sections and keys, wrong units and values that break a
constraint are rejected with a :class:`params.ParameterError` that names the file and the key.
Cross-checks between entries live in the ``__post_init__`` of the section that owns them.

The controller keeps its own copy of the robot geometry (``[robot]``) so that it does not import
``plant`` at run time; ``tests/controller/test_controller_params.py`` checks that the copy agrees
with ``params/mech.toml``.

Gain sets are data: ``[gains.empirical]`` (thesis table 4.1), ``[gains.optimized]`` (thesis
table 4.2, eigenvalue optimization) and ``[gains.tuned]``; ``control.gain_set`` selects one, and
:func:`load_raibert` takes the same choice as one argument.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from quadcosim.params import PARAMS_DIR, ParameterError, param
from quadcosim.params.contract import LEG_SIGNS, N_JOINTS

from quadcosim import params as _params

DEFAULT_RAIBERT_FILE = PARAMS_DIR / "raibert.toml"
DEFAULT_STANDPD_FILE = PARAMS_DIR / "standpd.toml"

#: relative tolerance when checking that a sample period is an integer multiple of a step
_MULTIPLE_RTOL = 1e-9


def check_sample_period(sample_period: float, communication_step: float) -> int:
    """Return ``n`` with ``sample_period == n * communication_step``, n >= 1.

    Parameters
    ----------
    sample_period : float
        Controller sample period Ts (s).
    communication_step : float
        Communication step of the master (s).

    Raises
    ------
    ParameterError
        If either is not a finite positive number or the ratio is not a positive integer; the
        message gives both numbers.
    """
    if not (math.isfinite(sample_period) and sample_period > 0.0):
        raise ParameterError(f"sample period Ts = {sample_period!r} s: expected a number > 0")
    if not (math.isfinite(communication_step) and communication_step > 0.0):
        raise ParameterError(
            f"communication step = {communication_step!r} s: expected a number > 0"
        )
    ratio = sample_period / communication_step
    n = round(ratio)
    if n < 1 or abs(ratio - n) > _MULTIPLE_RTOL * max(1.0, ratio):
        raise ParameterError(
            f"controller sample period Ts = {sample_period!r} s is not an integer multiple of the "
            f"communication step {communication_step!r} s (ratio {ratio:.9g})"
        )
    return n


# --- [control] ----------------------------------------------------------------------------


@dataclass(frozen=True)
class GainSet:
    """Attitude (eqs. 3.14-3.15) and foot-placement (eqs. 3.1, 3.4-3.5) gains."""

    k_pitch: float = param("N/rad", check="nonnegative")
    d_pitch: float = param("N s/rad", check="nonnegative")
    k_roll: float = param("N/rad", check="nonnegative")
    d_roll: float = param("N s/rad", check="nonnegative")
    k_foot: float = param("s", check="nonnegative")
    k_foot_int: float = param("-", check="nonnegative")


@dataclass(frozen=True)
class GainSets:
    empirical: GainSet
    optimized: GainSet
    tuned: GainSet


GAIN_SETS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GainSets))


@dataclass(frozen=True)
class Control:
    sample_period: float = param("s")
    gain_set: str = param("-", kind=str, choices=GAIN_SETS)


# --- [robot]: the controller's copy of the geometry -----------------------------------------


@dataclass(frozen=True)
class LegChain:
    """The controller's model of a leg on a body (shared by the quadruped and the 2D hopper)."""

    body_mass: float = param("kg")
    hip_mass: float = param("kg")
    hip_length: float = param("m")
    hip_com: float = param("m", check="nonnegative")
    thigh_mass: float = param("kg")
    thigh_length: float = param("m")
    thigh_com: float = param("m", check="nonnegative")
    shank_mass: float = param("kg")
    shank_length: float = param("m")
    shank_com: float = param("m", check="nonnegative")
    gravity: float = param("m/s^2")

    @property
    def total_mass(self) -> float:  # pragma: no cover - each robot defines it
        raise NotImplementedError

    @property
    def foot_chain(self) -> tuple[float, float, float]:
        """Link lengths (hip, thigh, shank) of the leg chain, m."""
        return (self.hip_length, self.thigh_length, self.shank_length)

    @property
    def com_chain(self) -> tuple[float, float, float]:
        """Mass-weighted chain lengths whose end point is one leg's share of the robot CoM.

        The chain with these lengths, evaluated with the leg's joint angles, gives
        ``sum_links m_link * p_link_com / M_total`` relative to the leg's first joint (m),
        because every link CoG lies on the -z axis of its link frame. See
        ``qc_chain_fk_jacobian`` in ``controller/c/kinematics.c``.
        """
        m = self.total_mass
        return (
            (self.hip_mass * self.hip_com + (self.thigh_mass + self.shank_mass) * self.hip_length)
            / m,
            (self.thigh_mass * self.thigh_com + self.shank_mass * self.thigh_length) / m,
            self.shank_mass * self.shank_com / m,
        )

    def __post_init__(self) -> None:
        for name in ("hip", "thigh", "shank"):
            com, length = getattr(self, f"{name}_com"), getattr(self, f"{name}_length")
            if com > length:
                raise ParameterError(
                    f"robot.{name}_com = {com}: the CoG must lie on the link, expected "
                    f"<= robot.{name}_length = {length} m"
                )


@dataclass(frozen=True)
class Robot(LegChain):
    """The quadruped: four legs at the body corners."""

    body_length: float = param("m")
    body_width: float = param("m")

    @property
    def leg_mass(self) -> float:
        """Mass of one leg (hip + thigh + shank), kg."""
        return self.hip_mass + self.thigh_mass + self.shank_mass

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot, kg."""
        return self.body_mass + 4 * self.leg_mass

    @property
    def hip_offsets(self) -> tuple[tuple[float, float, float], ...]:
        """HAA joint positions in the body frame, legs FL, FR, RL, RR, shape (4, 3) (m)."""
        return tuple(
            (sx * self.body_length / 2, sy * self.body_width / 2, 0.0) for sx, sy in LEG_SIGNS
        )


# --- the control laws' sections -------------------------------------------------------------


@dataclass(frozen=True)
class Stance:
    t_initial: float = param("s")
    filter: float = param("-", check="unit_interval")
    t_min: float = param("s")
    t_max: float = param("s")

    def __post_init__(self) -> None:
        if not self.t_min <= self.t_initial <= self.t_max:
            raise ParameterError(
                f"stance.t_initial = {self.t_initial} s: expected within "
                f"[stance.t_min, stance.t_max] = [{self.t_min}, {self.t_max}] s"
            )
        if self.filter == 0.0:
            raise ParameterError(
                "stance.filter = 0: the stance time would never be measured; expected (0, 1]"
            )


@dataclass(frozen=True)
class Guards:
    knee_liftoff: float = param("rad")
    knee_touchdown: float = param("rad")
    min_stance: float = param("s", check="nonnegative")

    def __post_init__(self) -> None:
        if self.knee_liftoff >= self.knee_touchdown:
            raise ParameterError(
                f"guards.knee_liftoff = {self.knee_liftoff} rad: expected < "
                f"guards.knee_touchdown = {self.knee_touchdown} rad (hysteresis between "
                "eqs. 3.9 and 3.10)"
            )


@dataclass(frozen=True)
class VirtualLeg:
    stiffness: float = param("N/m")


@dataclass(frozen=True)
class Extensions:
    """Departures from the thesis's laws, each switchable (evidence in params/raibert.toml)."""

    carry_leg_weight: bool = param("-", kind=bool)
    rest_length_floor: bool = param("-", kind=bool)
    lateral_integral: bool = param("-", kind=bool)
    liftoff_all_feet_lost: bool = param("-", kind=bool)


@dataclass(frozen=True)
class Terrain:
    """Coping with terrain and friction (controller/c/terrain.c; evidence in
    params/raibert.toml)."""

    contact_heights: bool = param("-", kind=bool)
    attitude: bool = param("-", kind=bool)
    friction_cone: bool = param("-", kind=bool)
    mu: float = param("-", check="nonnegative")

    @property
    def any(self) -> bool:
        """Whether the controller estimates the terrain at all."""
        return self.contact_heights or self.attitude or self.friction_cone


@dataclass(frozen=True)
class Placement:
    touchdown_height: float = param("m")
    max_offset: float = param("m")
    max_integral: float = param("m", check="nonnegative")


@dataclass(frozen=True)
class Swing:
    kp: tuple[float, float, float] = param("N m/rad", check="nonnegative", length=3)
    kd: tuple[float, float, float] = param("N m s/rad", check="nonnegative", length=3)
    torque_limit: float = param("N m")
    retract_foot: tuple[float, float, float] = param("m", check="any", length=3)


ENERGY_REFERENCES: tuple[str, ...] = ("apex", "first_touchdown")
ENERGY_MODES: tuple[str, ...] = ("extension", "stance")


@dataclass(frozen=True)
class Energy:
    c: float = param("1/m^2", check="nonnegative")
    max_error: float = param("J", check="nonnegative")
    hop_height: float = param("m", check="nonnegative")
    reference: str = param("-", kind=str, choices=ENERGY_REFERENCES)
    mode: str = param("-", kind=str, choices=ENERGY_MODES)


@dataclass(frozen=True)
class Yaw:
    enabled: bool = param("-", kind=bool)
    k: float = param("-", check="nonnegative")
    d: float = param("s", check="nonnegative")
    max_angle: float = param("rad")


@dataclass(frozen=True)
class Limits:
    torque: float = param("N m")


@dataclass(frozen=True)
class RaibertParams:
    """All parameters of the Raibert trot controller; meaning, units, sources in the TOML file."""

    control: Control
    robot: Robot
    stance: Stance
    guards: Guards
    virtual_leg: VirtualLeg
    extensions: Extensions
    terrain: Terrain
    placement: Placement
    swing: Swing
    energy: Energy
    yaw: Yaw
    limits: Limits
    gains: GainSets

    @property
    def active_gains(self) -> GainSet:
        """The gain set named by ``control.gain_set``."""
        return getattr(self.gains, self.control.gain_set)

    def __post_init__(self) -> None:
        if self.swing.torque_limit > self.limits.torque:
            raise ParameterError(
                f"swing.torque_limit = {self.swing.torque_limit} N m: expected <= "
                f"limits.torque = {self.limits.torque} N m"
            )
        # eq. 3.19 must not flip the sign of the leg force that guard 3.9 tests
        bound = self.energy.c * self.energy.max_error
        if bound >= self.virtual_leg.stiffness:
            raise ParameterError(
                f"energy.c * energy.max_error = {bound:g} N/m: expected < "
                f"virtual_leg.stiffness = {self.virtual_leg.stiffness:g} N/m, so that the energy "
                "force (3.19) cannot reverse the virtual-leg force (3.13)"
            )
        reach = self.robot.thigh_length + self.robot.shank_length + self.robot.hip_length
        if self.placement.touchdown_height >= reach:
            raise ParameterError(
                f"placement.touchdown_height = {self.placement.touchdown_height} m: expected < "
                f"the leg's reach {reach:g} m"
            )


def load_raibert(
    path: str | Path = DEFAULT_RAIBERT_FILE, gain_set: str | None = None
) -> RaibertParams:
    """Load and check a Raibert parameter file.

    Parameters
    ----------
    path : str or Path
        TOML file, default ``params/raibert.toml``.
    gain_set : str, optional
        One of :data:`GAIN_SETS`; overrides ``control.gain_set`` of the file.

    Raises
    ------
    ParameterError
        For every problem in the file or an unknown gain set.
    """
    p = _params.load(path, RaibertParams)
    if gain_set is not None:
        p = _params.replace(p, {"control.gain_set": gain_set}, source=f"{path}: gain_set")
    return p


# --- StandPD ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class StandControl:
    sample_period: float = param("s")


@dataclass(frozen=True)
class Pose:
    joints: tuple[float, ...] = param("rad", check="any", length=N_JOINTS)


@dataclass(frozen=True)
class JointPD:
    kp: tuple[float, float, float] = param("N m/rad", check="nonnegative", length=3)
    kd: tuple[float, float, float] = param("N m s/rad", check="nonnegative", length=3)
    torque_limit: float = param("N m")


@dataclass(frozen=True)
class StandPDParams:
    """Parameters of the standing joint-PD controller (``params/standpd.toml``)."""

    control: StandControl
    pose: Pose
    gains: JointPD


def load_standpd(path: str | Path = DEFAULT_STANDPD_FILE) -> StandPDParams:
    """Load and check a StandPD parameter file (default ``params/standpd.toml``)."""
    return _params.load(path, StandPDParams)
