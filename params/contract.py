"""The unit contract (SPEC §4) and the thesis's coordinate layout (§2.5), named once.

Plant, controller and master all import this module; it has no dependencies, so an FMU can
ship it in its resources.

``q = (qb, qr)`` in R^18:

* ``q[0:3]``  body CoG position x, y, z, world frame (m)
* ``q[3:6]``  roll, pitch, yaw (rad): the body orientation is
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, i.e. roll about the world x axis, then pitch about the
  world y axis, then yaw about the world z axis (extrinsic X-Y-Z, equivalently intrinsic
  z-y'-x''). Roll and pitch are therefore measured in the heading frame and do not swap when the
  robot turns.
* ``q[6:18]`` joint angles, legs in the order FL, FR, RL, RR, each (HAA, HFE, KFE) (rad)

``dq`` has the same layout; ``dq[3:6]`` are the Euler-angle *rates*, not the angular velocity.
Torques ``T`` in R^12 follow the joint order of ``q[6:18]``.

Joint sign conventions (right-hand rule, body frame x forward, y left, z up):

* HAA rotates about the body x axis: positive moves the foot towards +y (left).
* HFE rotates about the (abducted) y axis: positive swings the foot backwards (-x).
* KFE rotates about the same y axis: positive is knee *flexion*; the knee points forwards.
  With all joints at 0 the leg hangs straight down.
"""

from __future__ import annotations

LEGS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
JOINTS: tuple[str, ...] = ("HAA", "HFE", "KFE")
N_LEGS = len(LEGS)
N_JOINTS = N_LEGS * len(JOINTS)
N_Q = 6 + N_JOINTS

#: sign of the hip position along body x and y for each leg (front +, left +)
LEG_SIGNS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))

BASE_NAMES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
COORDINATE_NAMES: tuple[str, ...] = BASE_NAMES + tuple(
    f"{leg}_{joint}" for leg in LEGS for joint in JOINTS
)


def joint_index(leg: int, joint: int) -> int:
    """Index into ``q`` of joint ``joint`` (0 HAA, 1 HFE, 2 KFE) of leg ``leg`` (0..3)."""
    return 6 + 3 * leg + joint


# --- FMI variable names of the contract (1-based indices in brackets) ---------------------


def vector_names(base: str, n: int) -> list[str]:
    """``["q[1]", ..., "q[n]"]`` for ``base="q"``."""
    return [f"{base}[{i + 1}]" for i in range(n)]


Q_NAMES = vector_names("q", N_Q)
DQ_NAMES = vector_names("dq", N_Q)
T_NAMES = vector_names("T", N_JOINTS)
CONTACT_NAMES = vector_names("contact", N_LEGS)
GRF_NAMES = vector_names("grf", 3 * N_LEGS)
P_FOOT_NAMES = vector_names("p_foot", 3 * N_LEGS)

#: what every plant must offer: (name, FMI type, causality)
PLANT_CONTRACT: tuple[tuple[str, str, str], ...] = (
    tuple((n, "Real", "input") for n in T_NAMES)
    + tuple((n, "Real", "output") for n in Q_NAMES + DQ_NAMES)
    + tuple((n, "Boolean", "output") for n in CONTACT_NAMES)
)
#: what every controller must offer
CONTROLLER_CONTRACT: tuple[tuple[str, str, str], ...] = (
    tuple((n, "Real", "input") for n in Q_NAMES + DQ_NAMES)
    + tuple((n, "Boolean", "input") for n in CONTACT_NAMES)
    + tuple((n, "Real", "output") for n in T_NAMES)
)
