"""What every controller core offers, and the input checks they share.

A controller core is plain Python: :meth:`Controller.reset` once, then :meth:`Controller.step`
once per sample period Ts with the sampled plant outputs. Holding the torques between samples
(zero-order hold) is the job of the FMU shell or the master, not of the core.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
from quadcosim.params.contract import N_JOINTS, N_LEGS, N_Q

#: length of the command vector: (vx_des, vy_des) in the heading frame (m/s), yaw_des (rad)
N_COMMAND = 3


@runtime_checkable
class Controller(Protocol):
    """The controller side of the unit contract (docs/contract.md) as a Python interface."""

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray) -> None:
        """Start at time ``t0`` (s) from state ``q``, ``dq`` (shape (18,) each)."""
        ...

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        contact: Sequence[bool],
        command: Sequence[float],
    ) -> np.ndarray:
        """Joint torques, shape (12,) (N m), for the sample at time ``t`` (s)."""
        ...


def as_floats(x: np.ndarray | Sequence[float], n: int, name: str) -> list[float]:
    """``x`` as a list of ``n`` Python floats (fast path for ndarrays); ValueError otherwise."""
    out = x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
    if len(out) != n:
        raise ValueError(f"{name}: expected {n} values, got {len(out)}")
    return out


def as_state(q: np.ndarray | Sequence[float], dq: np.ndarray | Sequence[float]) -> tuple[
    list[float], list[float]
]:
    """Check and convert ``q`` and ``dq`` (shape (18,) each)."""
    return as_floats(q, N_Q, "q"), as_floats(dq, N_Q, "dq")


def as_contact(contact: np.ndarray | Sequence[bool]) -> list[bool]:
    """Check and convert the four contact flags (FL, FR, RL, RR)."""
    out = [bool(c) for c in (contact.tolist() if isinstance(contact, np.ndarray) else contact)]
    if len(out) != N_LEGS:
        raise ValueError(f"contact: expected {N_LEGS} flags, got {len(out)}")
    return out


__all__ = ["N_COMMAND", "N_JOINTS", "Controller", "as_contact", "as_floats", "as_state"]
