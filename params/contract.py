"""The unit contract (docs/contract.md) and the thesis's coordinate layout (§2.5), named once.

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

:class:`Contract` is the contract of one robot as data (its vector lengths, the names the
master's fall monitor and the figures read); :data:`QUADRUPED` is built from this module's
layout, ``params.contract_leg2d.LEG2D`` from the planar leg's, and
:func:`params.contracts.contracts` names both:
the master and the analysis take what they need from a :class:`Contract`, so a third robot is one
more instance, not new code there.

Joint sign conventions (right-hand rule, body frame x forward, y left, z up):

* HAA rotates about the body x axis: positive moves the foot towards +y (left).
* HFE rotates about the (abducted) y axis: positive swings the foot backwards (-x).
* KFE rotates about the same y axis: positive is knee *flexion*; the knee points forwards.
  With all joints at 0 the leg hangs straight down.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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

#: indices into ``q`` (and ``dq``) of the body coordinates, in the order of :data:`BASE_NAMES`
X, Y, Z, ROLL, PITCH, YAW = range(len(BASE_NAMES))
#: indices of the legs, in the order of :data:`LEGS` (of ``contact``, of the blocks of ``T``)
FL, FR, RL, RR = range(N_LEGS)
#: slices of ``q``: body CoG position, body attitude (roll, pitch, yaw), joint angles
POSITION = slice(X, Z + 1)
ATTITUDE = slice(ROLL, YAW + 1)
JOINT_ANGLES = slice(len(BASE_NAMES), N_Q)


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
#: the quadruped plant's external wrench on the body CoG, world frame (inputs beyond the contract)
F_EXT_NAMES = vector_names("F_ext", 3)
M_EXT_NAMES = vector_names("M_ext", 3)
#: the quadruped plant's ground outputs beyond the contract: foot velocity along the terrain
#: in contact, world frame (x, y, z) per leg (m/s), and whether the foot slips (friction limit)
V_SLIP_NAMES = vector_names("v_slip", 3 * N_LEGS)
SLIPPING_NAMES = vector_names("slipping", N_LEGS)


def q_name(i: int) -> str:
    """FMI name of ``q`` element ``i`` (0-based, as in the layout above): ``q_name(Z)`` is
    ``"q[3]"``."""
    return Q_NAMES[i]


def dq_name(i: int) -> str:
    """FMI name of ``dq`` element ``i`` (0-based): ``dq_name(YAW)`` is ``"dq[6]"``."""
    return DQ_NAMES[i]


def contact_name(leg: int) -> str:
    """FMI name of the contact flag of leg ``leg`` (0..3, :data:`LEGS` order)."""
    return CONTACT_NAMES[leg]


def torque_name(leg: int, joint: int) -> str:
    """FMI name of the torque of joint ``joint`` (0 HAA, 1 HFE, 2 KFE) of leg ``leg``."""
    return T_NAMES[joint_index(leg, joint) - len(BASE_NAMES)]


def grf_name(leg: int, axis: int) -> str:
    """FMI name of component ``axis`` (0 x, 1 y, 2 z, world frame) of the ground reaction
    force on the foot of leg ``leg``."""
    return GRF_NAMES[3 * leg + axis]


def vector_span(names: list[str]) -> str:
    """How a message names a whole vector: ``"q[1..18]"`` for :data:`Q_NAMES`."""
    return f"{names[0].partition('[')[0]}[1..{len(names)}]"


#: FMI names of the body coordinates and of their rates by :data:`BASE_NAMES`:
#: ``BASE_Q_NAMES["z"]`` is ``"q[3]"``, ``BASE_DQ_NAMES["yaw"]`` is ``"dq[6]"``
BASE_Q_NAMES: dict[str, str] = {name: q_name(i) for i, name in enumerate(BASE_NAMES)}
BASE_DQ_NAMES: dict[str, str] = {name: dq_name(i) for i, name in enumerate(BASE_NAMES)}
#: FMI names of the vertical ground reaction force on each foot, :data:`LEGS` order
GRF_Z_NAMES: tuple[str, ...] = tuple(grf_name(leg, 2) for leg in range(N_LEGS))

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


@dataclass(frozen=True)
class Described:
    """How a controller's model description states one contract vector or command input."""

    #: FMI name (of a vector: its base name, ``"q"``; elements ``q[1]``.. in FMI 2.0)
    name: str
    #: SI unit, "" when none is stated (a vector of mixed units such as ``q``, a flag)
    unit: str
    description: str
    #: the input's start value (commands)
    start: float = 0.0


@dataclass(frozen=True)
class Contract:
    """The unit contract of one robot (docs/contract.md): which variables a plant and a
    controller of it offer, and what the master and the analysis read from them.

    Attributes
    ----------
    name : str
        ``"quadruped"``, ``"leg2d"``, ...
    coordinates : tuple of str
        Names of the entries of ``q`` (and ``dq``), in order.
    n_joints, n_feet : int
        Lengths of ``T`` and ``contact``.
    height : str
        FMI name of the body height coordinate (world z, m).
    tilts : tuple of str
        FMI names of the body angles whose magnitude the fall monitor bounds (rad).
    forward : str
        FMI name of the body's forward position (world x, m).
    grf_z : tuple of str
        FMI names of the vertical ground reaction force on each foot (N; figures).
    controller_io : tuple of Described
        How a controller FMU of this robot describes ``q``, ``dq``, ``contact`` and ``T``.
    commands : tuple of Described
        The command inputs a controller of this robot takes beyond the contract, in order,
        with units and start values (docs/contract.md).
    """

    name: str
    coordinates: tuple[str, ...]
    n_joints: int
    n_feet: int
    height: str
    tilts: tuple[str, ...]
    forward: str
    grf_z: tuple[str, ...] = field(default=())
    controller_io: tuple[Described, ...] = field(default=())
    commands: tuple[Described, ...] = field(default=())

    @property
    def n_q(self) -> int:
        return len(self.coordinates)

    @property
    def q_names(self) -> list[str]:
        return vector_names("q", self.n_q)

    @property
    def dq_names(self) -> list[str]:
        return vector_names("dq", self.n_q)

    @property
    def t_names(self) -> list[str]:
        return vector_names("T", self.n_joints)

    @property
    def contact_names(self) -> list[str]:
        return vector_names("contact", self.n_feet)

    @property
    def plant(self) -> tuple[tuple[str, str, str], ...]:
        """What every plant must offer: (name, FMI type, causality)."""
        return (tuple((n, "Real", "input") for n in self.t_names)
                + tuple((n, "Real", "output") for n in self.q_names + self.dq_names)
                + tuple((n, "Boolean", "output") for n in self.contact_names))

    @property
    def controller(self) -> tuple[tuple[str, str, str], ...]:
        """What every controller must offer: (name, FMI type, causality)."""
        return (tuple((n, "Real", "input") for n in self.q_names + self.dq_names)
                + tuple((n, "Boolean", "input") for n in self.contact_names)
                + tuple((n, "Real", "output") for n in self.t_names))

    def label(self, fmi_name: str) -> str:
        """``"roll q[4]"`` for a ``q`` element (its coordinate's name first), else the name."""
        if fmi_name in self.q_names:
            return f"{self.coordinates[self.q_names.index(fmi_name)]} {fmi_name}"
        return fmi_name

    def role(self, role: str) -> tuple[tuple[str, str, str], ...]:
        """:attr:`plant` or :attr:`controller`."""
        return {"plant": self.plant, "controller": self.controller}[role]


#: how our controller FMUs describe the quadruped's contract vectors (cosim/export/c_unit.py)
CONTROLLER_IO: tuple[Described, ...] = (
    Described("q", "", "plant generalized coordinates (thesis §2.5 layout)"),
    Described("dq", "", "plant generalized velocities (thesis §2.5 layout)"),
    Described("contact", "", "foot contact flags FL, FR, RL, RR"),
    Described("T", "N.m", "joint torques, held between samples"),
)
#: the quadruped controller's commands, in this order, starting at rest
COMMANDS: tuple[Described, ...] = (
    Described("vx_des", "m/s", "desired forward velocity of the CoM, heading frame (world "
              "rotated by the yaw)"),
    Described("vy_des", "m/s", "desired sideways velocity of the CoM, heading frame"),
    Described("yaw_des", "rad", "desired yaw angle, world frame"),
)

#: the quadruped's contract (this module's layout)
QUADRUPED = Contract("quadruped", COORDINATE_NAMES, N_JOINTS, N_LEGS,
                     height=BASE_Q_NAMES["z"],
                     tilts=(BASE_Q_NAMES["roll"], BASE_Q_NAMES["pitch"]),
                     forward=BASE_Q_NAMES["x"], grf_z=GRF_Z_NAMES,
                     controller_io=CONTROLLER_IO, commands=COMMANDS)
assert QUADRUPED.plant == PLANT_CONTRACT and QUADRUPED.controller == CONTROLLER_CONTRACT
