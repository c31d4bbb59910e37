"""Every robot's unit contract by name: the quadruped's (:mod:`params.contract`) and the planar
leg's (:mod:`params.contract_leg2d`). A third robot is one more entry here. Imports those two
modules only."""

from __future__ import annotations

from quadcosim.params.contract import QUADRUPED, Contract
from quadcosim.params.contract_leg2d import LEG2D


def contracts() -> dict[str, Contract]:
    """Every robot's contract by name (the quadruped's first: it is checked first)."""
    return {QUADRUPED.name: QUADRUPED, LEG2D.name: LEG2D}
