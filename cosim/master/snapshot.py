"""Snapshots of a communication point: every unit's ``fmi2FMUstate`` plus the master's step
counter, exchange buffers and event position, to continue from any number of times,
bit-identically (units must declare ``canGetAndSetFMUstate``). The master keeps its own part
(:meth:`cosim.master.core.Master.save_state`); the FMU states are handled here.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from fmpy.fmi2 import fmi2FMUstate
from quadcosim.cosim.errors import CosimError

if TYPE_CHECKING:
    from quadcosim.cosim.fmi.unit import Unit

log = logging.getLogger(__name__)


@dataclass
class MasterSnapshot:
    """A saved communication point of a :class:`~cosim.master.core.Master` (see
    :meth:`~cosim.master.core.Master.save_state`).

    Attributes
    ----------
    n : int
        Communication steps taken at the snapshot (its time is ``t0 + n h``).
    fmu_states : dict
        Unit name -> the ``fmi2FMUstate`` of that instance (owned by the instance; released by
        :meth:`~cosim.master.core.Master.free_state`).
    buffers : list of ndarray
        Copies of the master's exchange buffers (outputs, connected and free inputs).
    next_event : int
        Index of the next scheduled input event.
    """

    n: int
    fmu_states: dict[str, Any]
    buffers: list[np.ndarray]
    next_event: int


def get_fmu_states(units: Iterable[Unit]) -> dict[str, Any]:
    """``fmi2GetFMUstate`` of every unit (unit name -> state).

    Raises
    ------
    CosimError
        When a unit does not declare ``canGetAndSetFMUstate`` (before any call).
    FmuCallError
        When ``fmi2GetFMUstate`` fails.
    """
    units = list(units)
    cannot = [u.name for u in units if not u.md.coSimulation.canGetAndSetFMUstate]
    if cannot:
        raise CosimError(f"save_state(): unit(s) {', '.join(cannot)} do not declare "
                         "canGetAndSetFMUstate")
    states: dict[str, Any] = {}
    for u in units:
        st = fmi2FMUstate()
        u.call("fmi2GetFMUstate", ctypes.byref(st))
        states[u.name] = st
    return states


def set_fmu_states(units: Iterable[Unit], states: dict[str, Any], t: float) -> None:
    """``fmi2SetFMUstate`` of every unit, which is then at time ``t`` (s) and may step again
    (also after Discard or Error; a unit that returned Fatal cannot be set back)."""
    units = list(units)
    fatal = [u.name for u in units if u.failed_status >= 4]
    if fatal:
        raise CosimError(f"restore_state(): unit(s) {', '.join(fatal)} returned Fatal")
    for u in units:
        u.call("fmi2SetFMUstate", states[u.name])
        u.failed_status = 0
        u.terminated = False
        u.time = t


def free_fmu_states(units: dict[str, Unit], states: dict[str, Any]) -> None:
    """``fmi2FreeFMUstate`` of each state whose instance can still be called (never raises);
    ``states`` is emptied."""
    for name, st in states.items():
        u = units[name]
        if u.fmu is None or u.state == "freed" or u.failed_status >= 4:
            continue
        try:
            u.call("fmi2FreeFMUstate", ctypes.byref(st))
        except CosimError as exc:
            log.error("%s", exc)
    states.clear()
