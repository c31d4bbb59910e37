"""Checking an FMU against the unit contracts (docs/contract.md; ``params.contract``).

A role unit meets the contract of one robot (:func:`params.contract.contracts`: the
quadruped's, the planar leg's). The planar leg's names are the quadruped's with shorter vectors,
so that the master's checks by role (contract inputs driven, :data:`CONTRACTS`) hold for every
robot unchanged; a unit meets a shorter contract only with exactly its vector lengths (a 2D unit
has no ``q[6]``), so no unit meets two contracts, and a unit that meets none is judged by the
quadruped's (the first).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from quadcosim.params.contract import QUADRUPED, Contract
from quadcosim.params.contracts import contracts

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

#: role -> (name, FMI type, causality) of every variable the role needs (the quadruped's
#: contract, whose names every robot's contract shares)
CONTRACTS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "plant": QUADRUPED.plant,
    "controller": QUADRUPED.controller,
}
#: where users read the contracts
CONTRACT_DOC = "docs/contract.md"

_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def compact(names: Iterable[str]) -> str:
    """``q[1], q[2], q[3], x`` -> ``q[1..3], x`` (keeps the order of first appearance)."""
    groups: list[tuple[str, list[int]] | str] = []
    for name in names:
        m = _INDEXED.match(name)
        if m:
            base, i = m.group(1), int(m.group(2))
            last = groups[-1] if groups else None
            if isinstance(last, tuple) and last[0] == base and last[1][-1] == i - 1:
                last[1].append(i)
                continue
            groups.append((base, [i]))
        else:
            groups.append(name)
    out = []
    for g in groups:
        if isinstance(g, str):
            out.append(g)
        elif len(g[1]) == 1:
            out.append(f"{g[0]}[{g[1][0]}]")
        else:
            out.append(f"{g[0]}[{g[1][0]}..{g[1][-1]}]")
    return ", ".join(out)


@dataclass
class ContractReport:
    """Result of :func:`check_contract`."""

    role: str
    missing: list[str]  # "q[1] (Real input)" entries
    wrong: list[str]  # "contact[1]: Real input, expected Boolean input"
    offered_inputs: list[str]
    offered_outputs: list[str]
    contract: str = QUADRUPED.name  # the robot whose contract was checked
    matched: int = 0  # contract variables present with the right type and causality
    robot: Contract = QUADRUPED

    @property
    def ok(self) -> bool:
        return not self.missing and not self.wrong

    def message(self, unit: str, fmu: str) -> str:
        """One message listing what is missing and what the FMU offers."""
        parts = [f"unit '{unit}' ({fmu}) does not meet the {self.role} contract "
                 f"({self.contract}, {CONTRACT_DOC})"]
        if self.missing:
            parts.append(f"missing: {_group_by_kind(self.missing)}")
        if self.wrong:
            parts.append("wrong type or causality: " + "; ".join(self.wrong))
        parts.append(f"it offers inputs: {compact(self.offered_inputs) or 'none'}; "
                     f"outputs: {compact(self.offered_outputs) or 'none'}")
        return ". ".join(parts)


def _group_by_kind(entries: list[str]) -> str:
    """``["q[1] (Real input)", "q[2] (Real input)"]`` -> ``q[1..2] (Real input)``."""
    by_kind: dict[str, list[str]] = {}
    for e in entries:
        name, _, kind = e.partition(" (")
        by_kind.setdefault(kind.rstrip(")"), []).append(name)
    return "; ".join(f"{compact(names)} ({kind})" for kind, names in by_kind.items())


def check_contract(md: ModelDescription, role: str) -> ContractReport:
    """Compare a model description with the contract of ``role`` (``plant``/``controller``).

    The report is that of the quadruped unless the FMU has exactly the vector lengths of
    another robot's contract and meets it, or fails it with fewer problems while sharing
    variables with it (then the message names what the 2D unit lacks, not the whole quadruped
    contract).
    """
    robots = list(contracts().values())
    report = _check(md, role, robots[0])
    if report.ok:
        return report
    for robot in robots[1:]:
        if _beyond_length(md, robot.role(role)):
            continue
        alt = _check(md, role, robot)
        if alt.ok or (alt.matched and len(alt.missing) + len(alt.wrong)
                      < len(report.missing) + len(report.wrong)):
            return alt
    return report


def unit_contract(md: ModelDescription, role: str) -> Contract | None:
    """The robot contract a unit of ``role`` meets, if any."""
    report = check_contract(md, role)
    return report.robot if report.ok else None


def _check(md: ModelDescription, role: str, robot: Contract) -> ContractReport:
    contract = robot.role(role)
    variables = {v.name: v for v in md.modelVariables}
    missing, wrong = [], []
    for name, kind, causality in contract:
        v = variables.get(name)
        if v is None:
            missing.append(f"{name} ({kind} {causality})")
        elif v.type != kind or v.causality != causality:
            wrong.append(f"{name}: {v.type} {v.causality}, expected {kind} {causality}")
    return ContractReport(
        role=role, missing=missing, wrong=wrong,
        offered_inputs=[v.name for v in md.modelVariables if v.causality == "input"],
        offered_outputs=[v.name for v in md.modelVariables if v.causality == "output"],
        contract=robot.name, matched=len(contract) - len(missing) - len(wrong), robot=robot,
    )


def _beyond_length(md: ModelDescription, contract: tuple[tuple[str, str, str], ...]) -> bool:
    """Whether the FMU has an element past the end of a vector of ``contract`` (``q[6]``)."""
    length: dict[str, int] = {}
    for var, _, _ in contract:
        m = _INDEXED.match(var)
        if m:
            length[m.group(1)] = max(length.get(m.group(1), 0), int(m.group(2)))
    names = {v.name for v in md.modelVariables}
    return any(f"{base}[{n + 1}]" in names for base, n in length.items())


def roles_met(md: ModelDescription) -> list[str]:
    """The contract roles an FMU meets (possibly none)."""
    return [role for role in CONTRACTS if check_contract(md, role).ok]
