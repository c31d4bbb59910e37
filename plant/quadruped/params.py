"""Schema of ``params/mech.toml``: the plant's mechanical, contact and integrator parameters."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quadcosim.params import PARAMS_DIR, ParameterError, param
from quadcosim.params.contract import LEG_SIGNS, N_Q

from quadcosim import params as _params

DEFAULT_MECH_FILE = PARAMS_DIR / "mech.toml"


def _check_inertia(name: str, inertia: tuple[float, float, float]) -> None:
    """Principal moments of a rigid body obey the triangle inequality I_a <= I_b + I_c."""
    a, b, c = inertia
    for i, (x, y, z) in enumerate(((a, b, c), (b, a, c), (c, a, b))):
        if x > y + z:
            raise ParameterError(
                f"{name}.inertia = {list(inertia)}: entry {i} ({x}) exceeds the sum of the other "
                f"two ({y} + {z}); principal inertias of a rigid body must satisfy the triangle "
                "inequality"
            )


@dataclass(frozen=True)
class Body:
    mass: float = param("kg")
    inertia: tuple[float, float, float] = param("kg m^2", length=3)
    length: float = param("m")
    width: float = param("m")
    height: float = param("m")

    def __post_init__(self) -> None:
        _check_inertia("body", self.inertia)


@dataclass(frozen=True)
class Link:
    mass: float = param("kg")
    inertia: tuple[float, float, float] = param("kg m^2", length=3)
    length: float = param("m")
    com: float = param("m", check="nonnegative")


@dataclass(frozen=True)
class Joint:
    damping: float = param("N m s/rad", check="nonnegative")


@dataclass(frozen=True)
class Contact:
    k_z: float = param("N/m", check="nonnegative")
    d_z: float = param("N s/m", check="nonnegative")
    k_xy: float = param("N/m", check="nonnegative")
    d_xy: float = param("N s/m", check="nonnegative")


#: terrain kinds of ``[ground] terrain`` (see :mod:`plant.quadruped.ground`)
TERRAINS = ("flat", "slope", "steps", "heightmap")
#: vertical contact laws of ``[ground] law``: thesis eq. 2.5 and eq. 2.1
CONTACT_LAWS = ("linear", "nonlinear")
#: number of step edges the ``steps`` terrain holds (FMU parameters have a fixed size)
MAX_STEP_EDGES = 8


@dataclass(frozen=True)
class Ground:
    terrain: str = param("-", kind=str, choices=TERRAINS)
    heading: float = param("rad", check="any")
    slope: float = param("rad", check="any")
    slope_start: float = param("m", check="any")
    step_count: int = param("-", check="nonnegative", kind=int)
    step_edges: tuple[float, ...] = param("m", check="any", length=MAX_STEP_EDGES)
    step_heights: tuple[float, ...] = param("m", check="any", length=MAX_STEP_EDGES)
    step_ramp: float = param("m")
    heightmap_file: str = param("-", kind=str)
    heightmap_origin: tuple[float, float] = param("m", check="any", length=2)
    heightmap_spacing: float = param("m")
    mu: float = param("-", check="nonnegative_or_inf")
    law: str = param("-", kind=str, choices=CONTACT_LAWS)
    k_n: float = param("N/m^n")
    lambda_n: float = param("N s/m^(n+1)", check="nonnegative")
    n: float = param("-")

    def __post_init__(self) -> None:
        if not abs(self.slope) < 1.2:
            raise ParameterError(f"ground.slope = {self.slope}: expected |slope| < 1.2 rad "
                                 "(69 deg); the contact acts along the surface normal")
        if self.step_count > MAX_STEP_EDGES:
            raise ParameterError(f"ground.step_count = {self.step_count}: expected at most "
                                 f"{MAX_STEP_EDGES} (the length of ground.step_edges)")
        edges = self.step_edges[:self.step_count]
        for i in range(1, len(edges)):
            if not edges[i] - edges[i - 1] > self.step_ramp:
                raise ParameterError(
                    f"ground.step_edges = {list(self.step_edges)}: the first step_count = "
                    f"{self.step_count} edges must increase by more than ground.step_ramp = "
                    f"{self.step_ramp} m (edge {i + 1}: {edges[i]} after {edges[i - 1]})")
        if self.terrain == "heightmap" and not self.heightmap_file:
            raise ParameterError("ground.terrain = 'heightmap' needs ground.heightmap_file "
                                 "(a CSV file of heights, see params/mech.toml)")


@dataclass(frozen=True)
class Environment:
    gravity: float = param("m/s^2", check="nonnegative")


@dataclass(frozen=True)
class Integrator:
    method: str = param("-", kind=str, choices=("RK4",))
    inner_step: float = param("s")
    split_touchdown: bool = param("-", kind=bool)


@dataclass(frozen=True)
class Initial:
    q: tuple[float, ...] = param("m, rad", check="any", length=N_Q)
    dq: tuple[float, ...] = param("m/s, rad/s", check="any", length=N_Q)


@dataclass(frozen=True)
class MechParams:
    """All plant parameters; see ``params/mech.toml`` for meaning, units and sources."""

    body: Body
    hip: Link
    thigh: Link
    shank: Link
    joint: Joint
    contact: Contact
    ground: Ground
    environment: Environment
    integrator: Integrator
    initial: Initial

    @property
    def leg_mass(self) -> float:
        """Mass of one leg (hip + thigh + shank), kg."""
        return self.hip.mass + self.thigh.mass + self.shank.mass

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot, kg."""
        return self.body.mass + 4 * self.leg_mass

    @property
    def hip_offsets(self) -> tuple[tuple[float, float, float], ...]:
        """HAA joint positions in the body frame, legs FL, FR, RL, RR (m)."""
        return tuple(
            (sx * self.body.length / 2, sy * self.body.width / 2, 0.0) for sx, sy in LEG_SIGNS
        )


def validate_mech(mech: MechParams, source: str) -> None:
    """Cross-checks that a single entry cannot express; raises ParameterError naming ``source``."""
    for name in ("hip", "thigh", "shank"):
        link: Link = getattr(mech, name)
        try:
            _check_inertia(name, link.inertia)
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None
        if link.com > link.length:
            raise ParameterError(
                f"{source}: {name}.com = {link.com}: the CoG must lie on the link, expected "
                f"<= {name}.length = {link.length} m"
            )


def load_mech(path: str | Path = DEFAULT_MECH_FILE) -> MechParams:
    """Load and check a mechanical parameter file (default ``params/mech.toml``)."""
    mech = _params.load(path, MechParams)
    validate_mech(mech, str(path))
    return mech
