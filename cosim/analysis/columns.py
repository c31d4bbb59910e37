"""Which robot's contract a run's recorded columns follow (docs/contract.md).

A run records its plant's outputs under the FMI names of the plant's contract
(:func:`params.contract.contracts`: the quadruped's ``q[1..18]``, the planar leg's ``q[1..5]``,
any other robot's). The runner writes the contract the plant met into ``summary.json``
(``units.<name>.contract``); :func:`run_contract` reads it, and for results without a summary
:func:`contract_of` takes the contract whose whole ``q`` the columns hold and no element past
it. Nothing here names a robot: metrics, figures and the fall monitor take the names they need
from the :class:`params.contract.Contract`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from quadcosim.params.contract import Contract, vector_names
from quadcosim.params.contracts import contracts

if TYPE_CHECKING:
    from quadcosim.cosim.results.reading import RunData

#: recorded columns by FMI name: a structured array (``RunData.results``) or a dict of arrays
Columns = Mapping[str, Any]


def column_names(cols: Columns | Iterable[str]) -> tuple[str, ...]:
    """Names of the columns of a structured array, a dict of arrays or a list of names."""
    names = getattr(getattr(cols, "dtype", None), "names", None)
    return tuple(names) if names is not None else tuple(cols)


def contract_of(cols: Columns | Iterable[str]) -> Contract | None:
    """The robot contract whose whole ``q`` the columns hold and no element past it, or
    None."""
    names = set(column_names(cols))
    for robot in contracts().values():
        if names.issuperset(robot.q_names) and vector_names("q", robot.n_q + 1)[-1] not in names:
            return robot
    return None


def run_contract(run: RunData) -> Contract | None:
    """The contract of the run's plant: as its summary records it, else :func:`contract_of`
    its columns."""
    for unit in (run.summary.get("units") or {}).values():
        if unit.get("role") == "plant" and unit.get("contract") in contracts():
            return contracts()[unit["contract"]]
    return contract_of(run.results)
