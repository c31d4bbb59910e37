"""One sample's kinematics for the Raibert controller, in plain floats (compiled with mypyc
with :mod:`reference.raibert.core`): foot positions and Jacobians in the hip frames, the whole
robot's CoM and its velocity (world frame) from q, dq."""

from __future__ import annotations

from math import cos, sin

from quadcosim.params.contract import N_LEGS, joint_index

from reference.kinematics import Mat3, chain_fk_jacobian, omega_world, rotate, rotation

#: index into q of each leg's first joint (HAA)
Q_HAA: tuple[int, ...] = tuple(joint_index(i, 0) for i in range(N_LEGS))


def sample_kinematics(qv: list[float], dv: list[float], foot_chain: tuple[float, float, float],
                      com_chain: tuple[float, float, float],
                      hip_com: tuple[float, ...]) -> Kin:
    """Everything the laws need from one sample of q, dq.

    ``foot_chain`` and ``com_chain`` are the leg's link lengths to the foot and its CoM chain
    (:attr:`controller.params.Robot.foot_chain`, ``com_chain``); ``hip_com`` the hips' share of
    the CoM offset from the body CoG, body frame (m).
    """
    rot = rotation(qv[3], qv[4], qv[5])
    w = omega_world(qv[3], qv[4], qv[5], dv[3], dv[4], dv[5])
    l0, l1, l2 = foot_chain
    m0, m1, m2 = com_chain
    ox, oy, oz = hip_com  # CoM offset from the body CoG, body frame
    ux = uy = uz = 0.0  # its rate of change due to the joints, body frame
    feet = []
    jacs = []
    com_jacs = []
    for i in range(N_LEGS):
        j0 = Q_HAA[i]
        a, b, c = qv[j0], qv[j0 + 1], qv[j0 + 2]
        da, db, dc = dv[j0], dv[j0 + 1], dv[j0 + 2]
        pf, jf = chain_fk_jacobian(a, b, c, l0, l1, l2)
        feet.append(pf)
        jacs.append(jf)
        pc, jc = chain_fk_jacobian(a, b, c, m0, m1, m2)
        com_jacs.append(jc)
        ox += pc[0]
        oy += pc[1]
        oz += pc[2]
        ux += jc[1] * db + jc[2] * dc
        uy += jc[3] * da + jc[4] * db + jc[5] * dc
        uz += jc[6] * da + jc[7] * db + jc[8] * dc
    r = rot
    # CoM offset in world axes, and the CoM position and velocity
    wx_, wy_, wz_ = rotate(r, ox, oy, oz)
    com = (qv[0] + wx_, qv[1] + wy_, qv[2] + wz_)
    v_com = (
        dv[0] + w[1] * wz_ - w[2] * wy_ + r[0] * ux + r[1] * uy + r[2] * uz,
        dv[1] + w[2] * wx_ - w[0] * wz_ + r[3] * ux + r[4] * uy + r[5] * uz,
        dv[2] + w[0] * wy_ - w[1] * wx_ + r[6] * ux + r[7] * uy + r[8] * uz,
    )
    return Kin(qv, dv, rot, com, v_com, feet, jacs, com_jacs)


class Kin:
    """One sample's kinematics in plain floats (world frame unless said otherwise)."""

    __slots__ = ("com", "com_jacs", "cos_yaw", "dq", "feet", "jacs", "q", "rot", "sin_yaw",
                 "v_com")

    def __init__(
        self,
        q: list[float],
        dq: list[float],
        rot: tuple[float, ...],
        com: tuple[float, float, float],
        v_com: tuple[float, float, float],
        feet: list[tuple[float, float, float]],
        jacs: list[Mat3],
        com_jacs: list[Mat3],
    ) -> None:
        self.q, self.dq, self.rot, self.com, self.v_com = q, dq, rot, com, v_com
        self.feet, self.jacs = feet, jacs  # hip frame positions and Jacobians per leg
        self.com_jacs = com_jacs  # Jacobians of each leg's share of the CoM (com_chain)
        self.cos_yaw, self.sin_yaw = cos(q[5]), sin(q[5])  # heading frame = world rotated by yaw
