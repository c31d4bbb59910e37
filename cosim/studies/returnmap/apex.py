"""The map's state and the apexes it is taken at.

An **apex** is a flight apex (:mod:`cosim.analysis.frames`): a maximum of the body CoG
height while all four feet are off the ground, interpolated linearly in time to the zero of
the vertical velocity, so that the map is a smooth function of the initial state instead of
jumping by one step when the apex moves across a grid point. The trot has two flights per
stride (pair FL+RR, then FR+RL), so the map goes from apex ``k`` to apex ``k + 2``: the same
phase of the state machine.

The state (:data:`STATE_NAMES`) is the thesis's six: the body CoG velocity in the heading
frame (the frame of the controller's ``vx_des``/``vy_des``), roll, pitch and their
Euler-angle rates. Height, vertical velocity, yaw, the legs and the controller's memory are
left out, as in the thesis: the 6x6 Jacobian is the part of the full Poincaré map that acts
on these six, with the rest at its periodic values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from quadcosim.cosim.analysis.frames import flight_apexes
from quadcosim.params.contract import BASE_NAMES, DQ_NAMES, Q_NAMES

#: the map's state, its units and the scale of a finite-difference step of each state:
#: 0.1 m/s and 0.1 rad are the thesis's disturbances (Figs. 4.1-4.4); a rate of 1 rad/s is
#: 0.1 rad at the stride's angular frequency (2 pi / 0.64 s ~ 10 rad/s)
STATE_NAMES: tuple[str, ...] = ("vx", "vy", "roll", "pitch", "roll_rate", "pitch_rate")
STATE_UNITS: tuple[str, ...] = ("m/s", "m/s", "rad", "rad", "rad/s", "rad/s")
STATE_SCALES = np.array([0.1, 0.1, 0.1, 0.1, 1.0, 1.0])
N_STATES = len(STATE_NAMES)


def _q(coordinate: str) -> str:
    return Q_NAMES[BASE_NAMES.index(coordinate)]


def _dq(coordinate: str) -> str:
    return DQ_NAMES[BASE_NAMES.index(coordinate)]


#: the plant outputs (contract names) the map reads: the apex, the state and the fall check
PLANT_OUTPUTS: dict[str, str] = {
    "z": _q("z"), "roll": _q("roll"), "pitch": _q("pitch"), "yaw": _q("yaw"),
    "vx": _dq("x"), "vy": _dq("y"), "vz": _dq("z"),
    "roll_rate": _dq("roll"), "pitch_rate": _dq("pitch"),
}


@dataclass(frozen=True)
class Apex:
    """One apex: its time (s), height (m) and map state (:data:`STATE_NAMES`, shape (6,))."""

    time: float
    height: float
    state: np.ndarray


def detect_apexes(t: np.ndarray, z: np.ndarray, vz: np.ndarray, airborne: np.ndarray,
                  states: np.ndarray | None = None) -> list[Apex]:
    """All apexes of a recorded run, the map state interpolated as the time and height.

    Parameters
    ----------
    t, z, vz : ndarray, shape (n,)
        Time (s), body height (m) and vertical velocity (m/s).
    airborne : ndarray of bool, shape (n,)
        No foot in contact.
    states : ndarray, shape (n, 6), optional
        The map state at every sample (zeros without it).

    Returns
    -------
    list of Apex
        In time order.
    """
    out = []
    for a in flight_apexes(t, z, vz, airborne):
        i, s = a.index, a.s
        x = (np.zeros(N_STATES) if states is None
             else states[i - 1] + s * (states[i] - states[i - 1]))
        out.append(Apex(a.time, a.height, np.asarray(x, dtype=float)))
    return out
