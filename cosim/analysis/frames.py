"""Frames and events of the quadruped's motion that the analysis, the figures and the return
map share: the heading frame and the flight apex.

The **heading frame** is the world frame rotated by the yaw ``q[6]`` about the vertical: the
frame of the controller's ``vx_des``/``vy_des`` commands. A **flight apex** is a maximum of
the body CoG height ``q[3]`` while no foot is in contact: where ``dq[3]`` turns from > 0 to
<= 0 between two airborne samples, interpolated linearly in time to the zero of ``dq[3]``.
(The scenario metrics' step peak, :func:`cosim.analysis.scenario_metrics.step_peak_heights`,
is another quantity: the highest sample between two pair touchdowns.)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from quadcosim.params.contract import BASE_DQ_NAMES, BASE_Q_NAMES


def heading_velocity(vx, vy, yaw):
    """World-frame horizontal velocity (m/s) in the heading frame: (forward, sideways).

    Scalars (``math``) or arrays (``numpy``) of the same shape; ``yaw`` in rad.
    """
    if np.ndim(yaw) == 0:
        c, s = math.cos(yaw), math.sin(yaw)
    else:
        c, s = np.cos(yaw), np.sin(yaw)
    return c * vx + s * vy, -s * vx + c * vy


def body_heading_velocity(cols: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Forward and sideways body CoG velocity (m/s) in the heading frame, from the recorded
    columns ``dq[1]``, ``dq[2]`` and ``q[6]`` (a structured array or a dict of arrays)."""
    def col(name: str) -> np.ndarray:
        return np.asarray(cols[name], dtype=float)

    return heading_velocity(col(BASE_DQ_NAMES["x"]), col(BASE_DQ_NAMES["y"]),
                            col(BASE_Q_NAMES["yaw"]))


def heading_error(yaw: np.ndarray, yaw_des: np.ndarray) -> np.ndarray:
    """``yaw - yaw_des`` wrapped to [-pi, pi) (rad): the heading frame against the commanded
    one."""
    e = yaw - yaw_des
    return (e + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class FlightApex:
    """A flight apex: its time (s), body height (m) and the linear interpolation weight
    ``s`` between samples ``index - 1`` and ``index`` (value = a + s (b - a))."""

    time: float
    height: float
    index: int
    s: float


def flight_apexes(t: np.ndarray, z: np.ndarray, vz: np.ndarray,
                  airborne: np.ndarray) -> list[FlightApex]:
    """Every flight apex of a recorded run, in time order.

    Parameters
    ----------
    t, z, vz : ndarray, shape (n,)
        Time (s), body height ``q[3]`` (m) and vertical velocity ``dq[3]`` (m/s).
    airborne : ndarray of bool, shape (n,)
        No foot in contact.
    """
    t, z, vz = (np.asarray(a, dtype=float) for a in (t, z, vz))
    air = np.asarray(airborne, dtype=bool)
    k = np.flatnonzero((vz[:-1] > 0) & (vz[1:] <= 0) & air[:-1] & air[1:]) + 1
    out = []
    for i in k:
        s = vz[i - 1] / (vz[i - 1] - vz[i])
        out.append(FlightApex(float(t[i - 1] + s * (t[i] - t[i - 1])),
                              float(z[i - 1] + s * (z[i] - z[i - 1])), int(i), float(s)))
    return out
