"""The master's exception hierarchy.

* :class:`ConfigError` (a ``ValueError``): a system description, scenario, start value or
  command-line option is wrong; raised before any FMU is stepped.
* :class:`ContractError`: a unit does not offer the variables its role needs (docs/contract.md).
* :class:`CosimError` (a ``RuntimeError``): the co-simulation failed while running.
* :class:`FmuCallError`: an FMI call returned Discard, Error or Fatal; carries the unit, the
  call, the simulation time and the status.
"""

from __future__ import annotations

#: FMI 2.0 status codes -> names
STATUS_NAMES: tuple[str, ...] = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class ConfigError(ValueError):
    """A configuration problem found before the first step; the message names the culprit."""


class ContractError(ConfigError):
    """A unit misses variables of the unit contract (its role: plant or controller)."""


class CosimError(RuntimeError):
    """The co-simulation cannot go on (or was used in the wrong order)."""


class FmuCallError(CosimError):
    """An FMI call failed.

    Attributes
    ----------
    unit : str
        Instance name of the unit.
    call : str
        FMI function, e.g. ``"fmi2DoStep"``.
    time : float or None
        Simulation time of the call (s); ``None`` before the experiment is set up.
    status : int
        FMI status returned (2 Discard, 3 Error, 4 Fatal); -1 if the call raised otherwise.
    """

    def __init__(self, unit: str, call: str, time: float | None, status: int,
                 detail: str = "") -> None:
        self.unit, self.call, self.time, self.status = unit, call, time, status
        self.detail = detail
        what = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else "an exception"
        at = "" if time is None else f" at t = {time:.9g} s"
        msg = f"unit '{unit}': {call}{at} returned {what}"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)

    @property
    def status_name(self) -> str:
        """``"Discard"``, ``"Error"``, ``"Fatal"`` (or ``"exception"``)."""
        s = self.status
        return STATUS_NAMES[s] if 0 <= s < len(STATUS_NAMES) else "exception"
