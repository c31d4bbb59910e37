"""Why a return map cannot be evaluated: a system it cannot run on, or no trot to linearize."""

from __future__ import annotations

from quadcosim.cosim.errors import CosimError


class ReturnMapError(CosimError):
    """The return map cannot be evaluated (no plant outputs, no kick inputs, ...)."""


class NoPeriodicOrbitError(ReturnMapError):
    """There is no periodic trot to linearize about: the robot fell or stopped hopping."""
