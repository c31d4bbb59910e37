"""The Python side of QcTestLaw (``laws/qc_test_law.c``), the test law of the C-law FMU shell:
its parameter schema (``laws/qc_test_law.toml``) and the FMU-class attributes the builder
(:mod:`cosim.export.c_unit`) reads for contract and command descriptions, diagnostics and the
default experiment, and the :class:`~cosim.export.c_unit.CLaw` that builds it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pythonfmu.default_experiment import DefaultExperiment

from cosim.export.c_unit import CLaw
from fmu_shell import Block
from params import param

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


class QcTestLawFmu:
    """What a Python FMU class of this unit would declare (read by the builder only)."""

    author = "quadcosim tests"
    description = "Test law of the C-law FMU shell"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    PARAMETERS = ("params/qc_test_law.toml", TOML, QcTestLawParams)
    CONTRACT = (
        Block("q", 2, "input", description="coordinates"),
        Block("dq", 2, "input", description="velocities"),
        Block("contact", 1, "input", kind="Boolean", description="contact flag"),
        Block("T", 2, "output", description="torques, held between samples", unit="N.m"),
    )
    COMMANDS = ((Block("u_des", None, "input", description="target of both coordinates",
                       unit="rad"), 0.25),)
    DIAGNOSTICS = (
        (Block("phase", None, "output", kind="Integer", description="phase"), None),
        (Block("effort", None, "output", description="effort", unit="N.m"), None),
        (Block("F", 2, "output", description="forces", unit="N"), None),
    )


LAW = CLaw("QcTestLaw", HERE / "laws" / "qc_test_law.c", "qc_test_law", QcTestLawFmu)
