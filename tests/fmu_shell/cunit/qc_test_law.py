"""The Python side of QcTestLaw (``laws/qc_test_law.c``), the test law of the C-law FMU shell:
its parameter schema (``laws/qc_test_law.toml``), its robot contract (two coordinates, one
contact flag, two torques, the command ``u_des``: the contract's descriptions and start
value) and the :class:`~cosim.export.c_unit.CLaw` that builds it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quadcosim.cosim.export.c_unit import CLaw
from quadcosim.params import param
from quadcosim.params.contract import Contract, Described

HERE = Path(__file__).parent
TOML = HERE / "laws" / "qc_test_law.toml"
GAIN_SETS = ("soft", "stiff")


@dataclass(frozen=True)
class Control:
    sample_period: float = param("s")


@dataclass(frozen=True)
class Gains:
    k: tuple[float, float] = param("N m", check="nonnegative", length=2)
    d: float = param("N m s", check="nonnegative")


@dataclass(frozen=True)
class Mode:
    gain_set: str = param("-", kind=str, choices=GAIN_SETS)
    enabled: bool = param("-", kind=bool)
    period: int = param("-", kind=int)


@dataclass(frozen=True)
class Limits:
    torque: float = param("N m", check="nonnegative_or_inf")


@dataclass(frozen=True)
class QcTestLawParams:
    control: Control
    gains: Gains
    mode: Mode
    limits: Limits


#: the test law's robot: coordinates a, b; one contact flag; two torques; a command
CONTRACT = Contract(
    "qc_test", ("a", "b"), 2, 1, height="q[2]", tilts=(), forward="q[1]",
    controller_io=(Described("q", "", "coordinates"), Described("dq", "", "velocities"),
                   Described("contact", "", "contact flag"),
                   Described("T", "N.m", "torques, held between samples")),
    commands=(Described("u_des", "rad", "target of both coordinates", 0.25),))

LAW = CLaw("QcTestLaw", HERE / "laws" / "qc_test_law.c", "qc_test_law", TOML, QcTestLawParams,
           (("startTime", 0.0), ("stopTime", 1.0), ("stepSize", 1e-3)), "quadcosim tests",
           CONTRACT)
