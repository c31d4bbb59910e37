"""Schema of ``params/hopper.toml``: the Raibert hopper controller of the planar leg.

Same rules as :mod:`controller.params` (every entry ``{ value, unit, doc }``, unknown keys and
bad values rejected with a :class:`params.ParameterError` naming file and key). The sections
``[stance]``, ``[virtual_leg]`` and ``[placement]`` are the trot controller's
(:mod:`controller.params`); ``[robot]`` is the controller's own copy of the planar leg's geometry
(``params/leg2d.toml``; ``tests/controller/hopper/test_hopper_law.py`` checks that they agree).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quadcosim.controller.params import LegChain, Placement, Stance, VirtualLeg
from quadcosim.params import PARAMS_DIR, ParameterError, param
from quadcosim.params.contract_leg2d import N_JOINTS

from quadcosim import params as _params

DEFAULT_HOPPER_FILE = PARAMS_DIR / "hopper.toml"


@dataclass(frozen=True)
class Control:
    sample_period: float = param("s")


@dataclass(frozen=True)
class Robot(LegChain):
    """The planar leg: one leg below the body CoG."""

    @property
    def total_mass(self) -> float:
        """Mass of the whole planar leg (body, hip link, thigh, shank), kg."""
        return self.body_mass + self.hip_mass + self.thigh_mass + self.shank_mass


@dataclass(frozen=True)
class Guards:
    min_stance: float = param("s", check="nonnegative")
    min_flight: float = param("s", check="nonnegative")


@dataclass(frozen=True)
class Hop:
    apex_gain: float = param("-", check="unit_interval")
    max_bias: float = param("m", check="nonnegative")
    max_thrust: float = param("N", check="nonnegative")


@dataclass(frozen=True)
class Swing:
    kp: tuple[float, float] = param("N m/rad", check="nonnegative", length=N_JOINTS)
    kd: tuple[float, float] = param("N m s/rad", check="nonnegative", length=N_JOINTS)
    torque_limit: float = param("N m")
    clearance: float = param("m", check="nonnegative")


@dataclass(frozen=True)
class Gains:
    k_foot: float = param("s", check="nonnegative")
    k_foot_int: float = param("-", check="nonnegative")
    k_pitch: float = param("N m/rad", check="nonnegative")
    d_pitch: float = param("N m s/rad", check="nonnegative")


@dataclass(frozen=True)
class Limits:
    torque: float = param("N m")


@dataclass(frozen=True)
class HopperParams:
    """All parameters of the hopper; meaning, units and sources in ``params/hopper.toml``."""

    control: Control
    robot: Robot
    stance: Stance
    guards: Guards
    virtual_leg: VirtualLeg
    hop: Hop
    placement: Placement
    swing: Swing
    gains: Gains
    limits: Limits

    def __post_init__(self) -> None:
        if self.swing.torque_limit > self.limits.torque:
            raise ParameterError(
                f"swing.torque_limit = {self.swing.torque_limit} N m: expected <= "
                f"limits.torque = {self.limits.torque} N m"
            )
        reach = self.robot.thigh_length + self.robot.shank_length
        if self.placement.touchdown_height >= reach:
            raise ParameterError(
                f"placement.touchdown_height = {self.placement.touchdown_height} m: expected < "
                f"the leg's reach {reach:g} m (hip to foot, straight knee)"
            )
        if self.swing.clearance >= self.placement.touchdown_height:
            raise ParameterError(
                f"swing.clearance = {self.swing.clearance} m: expected < "
                f"placement.touchdown_height = {self.placement.touchdown_height} m"
            )


def load_hopper(path: str | Path = DEFAULT_HOPPER_FILE) -> HopperParams:
    """Load and check a hopper parameter file (default ``params/hopper.toml``)."""
    return _params.load(path, HopperParams)
