"""The order in which the master propagates outputs to inputs, and its algebraic loops.

A unit with direct feedthrough must have its inputs set before the units it feeds read its
outputs. The strongly connected components of that graph are the blocks, in dependency order
(:func:`dependencies`); a block of several units (or of one unit that feeds itself) is an
algebraic loop, solved by Gauss-Seidel sweeps until its inputs settle (:func:`settle`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from quadcosim.cosim.errors import CosimError
from quadcosim.cosim.fmi.contract_check import compact

if TYPE_CHECKING:
    from quadcosim.cosim.config.system import Connection
    from quadcosim.cosim.fmi.port import Port
    from quadcosim.cosim.fmi.unit import Unit

#: Gauss-Seidel sweeps allowed in initialization and algebraic loops
MAX_FIXED_POINT_ITERATIONS = 100
#: change of a Real input below which a loop sweep counts as settled: LOOP_RTOL relative or
#: LOOP_ATOL absolute (a loop converging to 0 settles); other types: equal
LOOP_RTOL = 1e-12
LOOP_ATOL = 1e-15


def strongly_connected(names: list[str], succ: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components of a graph (Tarjan), in topological order (a
    component before those it points to; otherwise in ``names`` order), each listed in
    ``names`` order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            found.append(sorted(comp, key=names.index))

    for v in names:
        if v not in index:
            visit(v)
    # the condensation in topological order, ties broken by the order of ``names``
    comp_of = {v: k for k, comp in enumerate(found) for v in comp}
    indeg = [0] * len(found)
    edges: list[set[int]] = [set() for _ in found]
    for v in names:
        for w in succ[v]:
            a, b = comp_of[v], comp_of[w]
            if a != b and b not in edges[a]:
                edges[a].add(b)
                indeg[b] += 1
    rank = [min(names.index(v) for v in comp) for comp in found]
    ready = sorted((k for k in range(len(found)) if indeg[k] == 0), key=rank.__getitem__)
    order: list[list[str]] = []
    while ready:
        k = ready.pop(0)
        order.append(found[k])
        for b in edges[k]:
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
        ready.sort(key=rank.__getitem__)
    return order


@dataclass
class Dependencies:
    """Units grouped and ordered for propagating outputs to inputs.

    Attributes
    ----------
    blocks : list of list of Unit
        The strongly connected components, in dependency order.
    loops : list of list of str
        The blocks that are algebraic loops (unit names, in system order).
    feedthrough : dict
        Unit name -> whether an output of that unit depends directly on an input.
    """

    blocks: list[list[Unit]]
    loops: list[list[str]]
    feedthrough: dict[str, bool]


def dependencies(units: dict[str, Unit], connections: Sequence[Connection]) -> Dependencies:
    """The propagation order of ``units`` coupled by ``connections`` (system order breaks
    ties, so the order is reproducible)."""
    names = list(units)
    ft = {n: units[n].feedthrough() for n in names}
    succ: dict[str, list[str]] = {n: [] for n in names}
    self_loops = set()
    for c in connections:
        if not ft[c.src_unit]:
            continue
        if c.src_unit == c.dst_unit:
            self_loops.add(c.src_unit)
        elif c.dst_unit not in succ[c.src_unit]:
            succ[c.src_unit].append(c.dst_unit)
    blocks = strongly_connected(names, succ)
    loops = [b for b in blocks if len(b) > 1 or b[0] in self_loops]
    return Dependencies([[units[n] for n in b] for b in blocks], loops, ft)


def settled(kind: str, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether input values ``b`` equal ``a`` (Reals: within LOOP_RTOL or LOOP_ATOL)."""
    if kind != "Real":
        return bool(np.array_equal(a, b))
    return bool(np.all(np.abs(b - a) <= LOOP_RTOL * np.maximum(np.abs(a), np.abs(b))
                       + LOOP_ATOL))


def settle(units: list[Unit], ports: list[Port], set_inputs: Callable[[Unit], None],
           get_outputs: Callable[[Unit], None], where: str) -> int:
    """Gauss-Seidel sweeps over ``units`` until their connected input ``ports`` settle.

    A sweep visits the units in order, setting each one's inputs from the newest outputs
    and reading its outputs back; the first unit's outputs (from its current inputs) start
    the first sweep, so a value propagates along a loop instead of swapping between its
    ends. Settled: no input changed over a sweep (Reals within :data:`LOOP_RTOL` or
    :data:`LOOP_ATOL`).
    Returns the number of sweeps.

    Raises
    ------
    CosimError
        After :data:`MAX_FIXED_POINT_ITERATIONS` sweeps, naming the inputs still changing.
    """
    previous: list[np.ndarray] | None = None
    for sweep in range(1, MAX_FIXED_POINT_ITERATIONS + 1):
        for i, u in enumerate(units):
            if sweep > 1 or i:
                set_inputs(u)
            get_outputs(u)
        current = [p.values.copy() for p in ports]
        if previous is not None and all(settled(p.kind, a, b) for p, a, b in
                                        zip(ports, previous, current, strict=True)):
            return sweep
        older, previous = previous, current
    changing = [f"{p.unit.name}.{nm} ({a!r} -> {b!r})"
                for p, old, new in zip(ports, older, previous, strict=True)
                for nm, a, b in zip(p.names, old.tolist(), new.tolist(), strict=True)
                if a != b]
    raise CosimError(f"{where}: the inputs of {', '.join(u.name for u in units)} did not "
                     f"settle after {MAX_FIXED_POINT_ITERATIONS} Gauss-Seidel sweeps (an "
                     f"algebraic loop without a fixed point this iteration reaches); still "
                     f"changing: {compact(changing[:10])}")


def propagation_actions(blocks: list[list[Unit]], loop_units: set[str],
                        feedthrough: dict[str, bool]) -> list[tuple[str, Unit]] | None:
    """The propagation in dependency order as ``("set", u)`` / ``("get", u)`` actions (a
    feedthrough unit's outputs are read again after its inputs are set); None if there is an
    algebraic loop (its sweeps iterate, which only the Python path does)."""
    actions: list[tuple[str, Unit]] = []
    for block in blocks:
        if len(block) != 1 or block[0].name in loop_units:
            return None
        actions.append(("set", block[0]))
        if feedthrough[block[0].name]:
            actions.append(("get", block[0]))
    return actions
