"""How the return map is evaluated: settle time, finite-difference steps, check and Markov
runs (:class:`ReturnMapOptions`), with the defaults of ``quadcosim eig``."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.studies.returnmap.apex import N_STATES, STATE_NAMES
from quadcosim.cosim.studies.returnmap.numerics import ERA_TOLERANCE

#: relative finite-difference steps of the step-size study (step_j = eps * STATE_SCALES[j])
DEFAULT_EPS_STUDY: tuple[float, ...] = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5)
#: the trot is taken as settled from this time on (s): the start from standing takes ~2 s,
#: and the slow mode of the tuned set's velocity integrator (time constant 2 s) decays by
#: e^-2.5 by 5 s
DEFAULT_SETTLE_TIME = 5.0
#: strides of the linearization check (each one map step, apex k -> k + 2)
DEFAULT_CHECK_STRIDES = 6
#: sizes of the linearization-check perturbations in units of STATE_SCALES; empty: the chosen
#: relative step eps, i.e. a perturbation of the size the Jacobian was measured at
DEFAULT_CHECK_AMPLITUDES: tuple[float, ...] = ()
#: strides of the Markov-parameter runs (the 12 runs at the chosen step, continued): the
#: full-state modes come from their Hankel matrix (ERA), which needs >= 2 of them
DEFAULT_MARKOV_STRIDES = 6


@dataclass(frozen=True)
class ReturnMapOptions:
    """How the map is evaluated.

    Attributes
    ----------
    settle_time : float
        Trot until this time before the first apex is taken (s).
    eps : tuple of float
        Relative finite-difference steps; one value: no study; several: the study, and
        :func:`~.numerics.choose_step` picks one.
    check_strides : int
        Strides of the reference run and of the linearization check (0: no check).
    check_amplitudes : tuple of float
        Sizes of the check's perturbations in units of :data:`~.apex.STATE_SCALES` (one run
        each); empty: the chosen ``eps``.
    check_direction : tuple of float
        Direction of the check's perturbation in scaled units (normalized; default: all six
        states equally).
    markov_strides : int
        Strides of the 12 runs at the chosen step for the Markov parameters and the full-state
        eigenvalues (< 2: none).
    era_tolerance : float
        Hankel singular values below this fraction of the largest are dropped
        (:func:`~.numerics.era`).
    plant : str
        Unit whose outputs are the plant's (default: the unit with role ``plant``, else the
        unit named ``plant``).
    """

    settle_time: float = DEFAULT_SETTLE_TIME
    eps: tuple[float, ...] = DEFAULT_EPS_STUDY
    check_strides: int = DEFAULT_CHECK_STRIDES
    check_amplitudes: tuple[float, ...] = DEFAULT_CHECK_AMPLITUDES
    check_direction: tuple[float, ...] = (1.0,) * N_STATES
    markov_strides: int = DEFAULT_MARKOV_STRIDES
    era_tolerance: float = ERA_TOLERANCE
    plant: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.settle_time) and self.settle_time >= 0):
            raise ConfigError(f"settle_time = {self.settle_time!r}: expected a number >= 0 (s)")
        if not self.eps or any(not (math.isfinite(e) and e > 0) for e in self.eps):
            raise ConfigError(f"eps = {self.eps!r}: expected one or more numbers > 0")
        if self.check_strides < 0:
            raise ConfigError(f"check_strides = {self.check_strides!r}: expected >= 0")
        if any(not (math.isfinite(a) and a > 0) for a in self.check_amplitudes):
            raise ConfigError(f"check_amplitudes = {self.check_amplitudes!r}: expected "
                              "numbers > 0")
        if self.markov_strides < 0:
            raise ConfigError(f"markov_strides = {self.markov_strides!r}: expected >= 0")
        d = np.asarray(self.check_direction, dtype=float)
        if d.shape != (N_STATES,) or not np.isfinite(d).all() or not d.any():
            raise ConfigError(f"check_direction = {self.check_direction!r}: expected "
                              f"{N_STATES} finite numbers, not all zero ({', '.join(STATE_NAMES)})")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data (tuples as lists)."""
        d = asdict(self)
        for k in ("eps", "check_direction", "check_amplitudes"):
            d[k] = list(getattr(self, k))
        return d
