"""The unit contract of the planar single leg (thesis §2.5.1), named once.

The 2D leg plant (:mod:`plant.leg2d.model`) and the hopper controller's build
(``controller/c/hopper.c`` through :mod:`cosim.export.c_unit`) both import this module; like
:mod:`params.contract` it has no dependencies, so an FMU can ship it.

The model lives in the world x-z plane (x forward, z up, ground z = 0; y points left, so a
positive rotation about y turns x towards -z). ``q`` in R^5:

* ``q[0]`` x      body CoG, world frame (m)
* ``q[1]`` z      body CoG height above the ground (m)
* ``q[2]`` pitch  body rotation about the world y axis (rad), positive nose down as the
  quadruped's pitch; identically 0 when the plant's pitch joint is locked
  (``body.pitch_joint = false`` in ``params/leg2d.toml``)
* ``q[3]`` hip    hip flexion (the quadruped's HFE, rad): positive swings the foot backwards
* ``q[4]`` knee   knee flexion (the quadruped's KFE, rad): positive flexes, the knee points
  forwards

With all angles 0 the leg hangs straight down. ``dq`` has the same layout; torques
``T = (T_hip, T_knee)`` (N m) act on the thigh (hip) and on the shank (knee), the reactions on
the parent link. ``contact[1]`` is true while the foot touches the ground (eq. 2.6).

The names are the quadruped's (docs/contract.md) with shorter vectors (``q[1..5]`` instead of
``q[1..18]``): :data:`LEG2D` is the same :class:`params.contract.Contract` with this layout.
:mod:`cosim.fmi.contract_check` tells the two apart by vector length: a 2D unit has no
``q[6]``, a quadruped unit has.
"""

from __future__ import annotations

from quadcosim.params.contract import Contract, Described, vector_names

COORDINATE_NAMES: tuple[str, ...] = ("x", "z", "pitch", "hip", "knee")
X, Z, PITCH, HIP, KNEE = range(len(COORDINATE_NAMES))
JOINTS: tuple[str, ...] = ("hip", "knee")
N_Q = len(COORDINATE_NAMES)
N_JOINTS = len(JOINTS)
N_FEET = 1
#: index into q of each joint, order of T
JOINT_INDEX: tuple[int, ...] = (HIP, KNEE)


def q_name_2d(i: int) -> str:
    """FMI name of ``q`` element ``i`` (0-based) of the planar leg."""
    return vector_names("q", N_Q)[i]


#: how our controller FMUs describe the planar leg's contract vectors
CONTROLLER_IO: tuple[Described, ...] = (
    Described("q", "", "plant coordinates (x, z, pitch, hip, knee), params/contract_leg2d.py"),
    Described("dq", "", "plant velocities (x, z, pitch, hip, knee)"),
    Described("contact", "", "foot contact flag"),
    Described("T", "N.m", "joint torques (hip, knee), held between samples"),
)
#: the planar leg controller's commands: a standing start, the apex 5 cm above the body CoG's
#: touchdown height of params/hopper.toml [placement]
COMMANDS: tuple[Described, ...] = (
    Described("vx_des", "m/s", "desired forward speed of the CoM, world x"),
    Described("apex_des", "m", "desired apex height of the body CoG above the ground", 0.45),
)

#: the planar leg's contract: the quadruped's names with these lengths
LEG2D = Contract("leg2d", COORDINATE_NAMES, N_JOINTS, N_FEET, height=q_name_2d(Z),
                 tilts=(q_name_2d(PITCH),), forward=q_name_2d(X),
                 grf_z=("grf[2]",), controller_io=CONTROLLER_IO, commands=COMMANDS)
Q_NAMES = LEG2D.q_names
DQ_NAMES = LEG2D.dq_names
T_NAMES = LEG2D.t_names
CONTACT_NAMES = LEG2D.contact_names
#: what a 2D leg plant must offer: (name, FMI type, causality)
PLANT_CONTRACT: tuple[tuple[str, str, str], ...] = LEG2D.plant
#: what a 2D leg controller must offer
CONTROLLER_CONTRACT: tuple[tuple[str, str, str], ...] = LEG2D.controller
