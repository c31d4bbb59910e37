"""Schema of ``params/leg2d.toml``: the planar single leg's mechanical, contact and integrator
parameters.

The leg links, contact, environment, integrator and joint sections are the quadruped's
(:mod:`plant.quadruped.params`); only the body and the initial state differ.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quadcosim.params import PARAMS_DIR, ParameterError, param
from quadcosim.params.contract_leg2d import N_Q
from quadcosim.plant.quadruped.params import (
    Contact,
    Environment,
    Integrator,
    Joint,
    Link,
    _check_inertia,
    validate_mech,
)

from quadcosim import params as _params

DEFAULT_LEG2D_FILE = PARAMS_DIR / "leg2d.toml"


@dataclass(frozen=True)
class Body:
    mass: float = param("kg")
    inertia: tuple[float, float, float] = param("kg m^2", length=3)
    pitch_joint: bool = param("-", kind=bool)

    def __post_init__(self) -> None:
        _check_inertia("body", self.inertia)


@dataclass(frozen=True)
class Initial:
    q: tuple[float, ...] = param("m, rad", check="any", length=N_Q)
    dq: tuple[float, ...] = param("m/s, rad/s", check="any", length=N_Q)


@dataclass(frozen=True)
class Leg2DParams:
    """All parameters of the planar leg; see ``params/leg2d.toml`` for meaning and sources."""

    body: Body
    hip: Link
    thigh: Link
    shank: Link
    joint: Joint
    contact: Contact
    environment: Environment
    integrator: Integrator
    initial: Initial

    @property
    def leg_mass(self) -> float:
        """Mass of the jointed leg (thigh + shank), kg."""
        return self.thigh.mass + self.shank.mass

    @property
    def total_mass(self) -> float:
        """Mass of the whole model (body + hip link + thigh + shank), kg."""
        return self.body.mass + self.hip.mass + self.leg_mass


def validate_leg2d(p: Leg2DParams, source: str) -> None:
    """The link checks of :func:`plant.quadruped.params.validate_mech` (inertia, CoG on the link)
    and a
    standing-height check; raises ParameterError naming ``source``."""
    validate_mech(p, source)
    if p.initial.q[1] <= p.hip.length:
        raise ParameterError(
            f"{source}: initial.q[1] = {p.initial.q[1]} m (body height): expected > hip.length "
            f"= {p.hip.length} m, the hip must start above the ground (only the foot has contact)"
        )


def load_leg2d(path: str | Path = DEFAULT_LEG2D_FILE) -> Leg2DParams:
    """Load and check a planar-leg parameter file (default ``params/leg2d.toml``)."""
    p = _params.load(path, Leg2DParams)
    validate_leg2d(p, str(path))
    return p
