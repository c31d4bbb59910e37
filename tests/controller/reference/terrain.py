"""What the trot controller knows of the ground: a plane through the feet's last contact points.

Plain functions on plain floats (the controller core is compiled with mypyc). The controller
sees no terrain map, only its own state: when a foot touches down its world position (forward
kinematics from q) is that foot's latest *contact point*; the least-squares plane
``z = a + b x + c y`` through the four latest contact points is the *local terrain*. Before a
foot has touched anything its point lies on the thesis's floor z = 0 under its hip.

Used by :class:`reference.raibert.core.RaibertController` when the switches of ``[terrain]``
in ``params/raibert.toml`` are on: touchdown heights and the energy's height from the plane,
attitude relative to the plane's inclination, and leg forces inside the friction cone about the
plane's normal. All vectors world frame (z up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec3 = tuple[float, float, float]
#: ``(a, b, c)`` of the plane ``z = a + b x + c y`` (m, -, -)
Plane = tuple[float, float, float]

#: the thesis's floor
FLOOR: Plane = (0.0, 0.0, 0.0)
#: below this determinant (m^4) the contact points are too close to a line to give a slope
MIN_SPREAD = 1e-8


def fit_plane(points: Sequence[Vec3]) -> Plane:
    """Least-squares plane ``z = a + b x + c y`` through ``points``; the level plane at their
    mean height if they (nearly) lie on a line."""
    n = float(len(points))
    sx = sy = sz = sxx = syy = sxy = sxz = syz = 0.0
    for x, y, z in points:
        sx += x
        sy += y
        sz += z
        sxx += x * x
        syy += y * y
        sxy += x * y
        sxz += x * z
        syz += y * z
    mx, my, mz = sx / n, sy / n, sz / n
    # centred normal equations for (b, c)
    cxx, cyy, cxy = sxx - n * mx * mx, syy - n * my * my, sxy - n * mx * my
    cxz, cyz = sxz - n * mx * mz, syz - n * my * mz
    det = cxx * cyy - cxy * cxy
    if det < MIN_SPREAD:
        return (mz, 0.0, 0.0)
    b = (cxz * cyy - cyz * cxy) / det
    c = (cyz * cxx - cxz * cxy) / det
    return (mz - b * mx - c * my, b, c)


def new_touchdowns(had_contact: list[bool], contact: Sequence[bool]) -> list[int]:
    """The feet that have contact now and had none at the last sample; ``had_contact`` is
    updated to ``contact``."""
    new = [i for i in range(len(contact)) if contact[i] and not had_contact[i]]
    for i in range(len(contact)):
        had_contact[i] = bool(contact[i])
    return new


def climb_energy(plane: Plane, com: Vec3, v_com: Vec3, period: float, weight: float) -> float:
    """Potential energy (J) the CoM gains until the next touchdown, ``period`` (s) ahead at
    velocity ``v_com`` (m/s), if it keeps its height above the plane: ``weight`` (N) times
    the plane's rise under it."""
    rise = (height(plane, com[0] + v_com[0] * period, com[1] + v_com[1] * period)
            - height(plane, com[0], com[1]))
    return weight * rise


def height(plane: Plane, x: float, y: float) -> float:
    """Height of the plane at world (x, y) (m)."""
    return plane[0] + plane[1] * x + plane[2] * y


def normal(plane: Plane) -> Vec3:
    """Unit upward normal of the plane."""
    b, c = plane[1], plane[2]
    s = 1.0 / math.sqrt(1.0 + b * b + c * c)
    return (-b * s, -c * s, s)


def attitude(plane: Plane, cos_yaw: float, sin_yaw: float) -> tuple[float, float]:
    """(roll, pitch) of a body lying parallel to the plane at the given heading (rad).

    Pitch is positive nose down (``Ry``), so rising ground ahead gives a negative pitch; roll is
    positive left side up (``Rx``), so ground rising to the left gives a positive roll.
    """
    ahead = plane[1] * cos_yaw + plane[2] * sin_yaw
    left = -plane[1] * sin_yaw + plane[2] * cos_yaw
    return math.atan(left), -math.atan(ahead)


def inside_cone(force: Vec3, n: Vec3, mu: float, carried: float = 0.0) -> Vec3:
    """``force`` with its part tangential to ``n`` limited to ``mu`` times its normal part
    plus ``carried`` (N, normal force the foot bears besides ``force``: the leg's own weight),
    keeping the normal part; unchanged if ``force`` pulls (the foot lifts, nothing to keep)."""
    fn = force[0] * n[0] + force[1] * n[1] + force[2] * n[2]
    if fn <= 0.0:
        return force
    t0, t1, t2 = force[0] - fn * n[0], force[1] - fn * n[1], force[2] - fn * n[2]
    ft = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    limit = mu * (fn + carried)
    if ft <= limit:
        return force
    s = limit / ft
    return (fn * n[0] + s * t0, fn * n[1] + s * t1, fn * n[2] + s * t2)
