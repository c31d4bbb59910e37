"""Leg and body kinematics of the quadruped, in the conventions of :mod:`params.contract`.

Frames
------
* world: x, y horizontal, z up; the ground is z = 0.
* body: origin at the main-body CoG, x forward, y left, z up;
  ``p_world = p_body_cog + R @ p_body`` with ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
* hip frame of a leg: body-aligned axes, origin on the HAA axis at the leg's hip offset
  (``sx * L/2, sy * W/2, 0``) in the body frame.

The leg chain (thesis §3.1.2, the ``x(q_L)`` of eq. 3.8), for joint angles ``(a, b, c)`` =
(HAA, HFE, KFE) and link lengths ``(l0, l1, l2)`` = (hip, thigh, shank)::

    p_HFE  = Rx(a) [0, 0, -l0]
    p_KFE  = p_HFE + Rx(a) Ry(b) [0, 0, -l1]
    p_foot = p_KFE + Rx(a) Ry(b) Ry(c) [0, 0, -l2]

Positive HAA moves the foot to +y, positive HFE swings it backwards (-x), positive KFE flexes the
knee (the knee points forwards).

Implementation note: the kernels (``chain_*``) work on plain floats for one leg. The controller
calls them in its per-sample loop, where numpy's per-call overhead (about 1 us per ufunc) on
arrays of 3 or 4 elements would cost more than the arithmetic; the array functions below
(shape (4, 3), legs in :data:`params.contract.LEGS` order) loop over legs with the same kernels,
so there is one implementation of each formula.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import acos, atan2, cos, hypot, sin

import numpy as np
from quadcosim.params.contract import N_LEGS

#: a foot this close to the HAA axis (m) has no defined HAA angle; IK then returns HAA = 0
AXIS_EPS = 1e-12
#: a target this far beyond the reach shell (m) counts as outside the workspace
REACH_TOL = 1e-12

Vec3 = tuple[float, float, float]
#: 3x3 matrix as a row-major 9-tuple
Mat3 = tuple[float, float, float, float, float, float, float, float, float]


# --- one leg, plain floats ----------------------------------------------------------------


def chain_fk(a: float, b: float, c: float, l0: float, l1: float, l2: float) -> Vec3:
    """End point of the HAA-HFE-KFE chain in the hip frame (m).

    Parameters
    ----------
    a, b, c : float
        HAA, HFE, KFE angles (rad).
    l0, l1, l2 : float
        Hip, thigh and shank lengths (m). Other lengths give other points of the leg, e.g. the
        mass-weighted CoM chain :attr:`controller.params.Robot.com_chain`.

    Returns
    -------
    tuple of float
        ``(x, y, z)`` in the hip frame (m).
    """
    sb, cb, sc, cc = sin(b), cos(b), sin(c), cos(c)
    sbc, cbc = sb * cc + cb * sc, cb * cc - sb * sc  # sin, cos of b + c (no overflow of b + c)
    u = -l1 * sb - l2 * sbc
    w = -l0 - l1 * cb - l2 * cbc
    return (u, -sin(a) * w, cos(a) * w)


def chain_fk_jacobian(
    a: float, b: float, c: float, l0: float, l1: float, l2: float
) -> tuple[Vec3, Mat3]:
    """End point and Jacobian ``J = d p / d (a, b, c)`` (eq. 3.8) of the chain.

    Returns
    -------
    p : tuple of float
        ``(x, y, z)`` in the hip frame (m).
    J : tuple of float
        Row-major 3x3 Jacobian, rows x, y, z, columns HAA, HFE, KFE (m/rad).
    """
    sa, ca = sin(a), cos(a)
    sb, cb, sc, cc = sin(b), cos(b), sin(c), cos(c)
    sbc, cbc = sb * cc + cb * sc, cb * cc - sb * sc  # sin, cos of b + c (no overflow of b + c)
    # the leg-plane coordinates (u along x, w along the abducted -z) and their derivatives
    u = -l1 * sb - l2 * sbc
    w = -l0 - l1 * cb - l2 * cbc
    u_b = -l1 * cb - l2 * cbc
    u_c = -l2 * cbc
    w_b = l1 * sb + l2 * sbc
    w_c = l2 * sbc
    p = (u, -sa * w, ca * w)
    jac = (0.0, u_b, u_c,
           -ca * w, -sa * w_b, -sa * w_c,
           -sa * w, ca * w_b, ca * w_c)  # fmt: skip
    return p, jac


def chain_ik(x: float, y: float, z: float, l0: float, l1: float, l2: float) -> tuple[
    float, float, float, bool
]:
    """Joint angles that put the chain's end point at ``(x, y, z)`` (hip frame, m).

    Solution branch: the foot lies below the HAA axis in the abducted leg plane and the knee
    flexion is in ``[0, pi]`` (knee forwards), so ``a = atan2(y, -z)``.

    Policy outside the workspace: the workspace is the shell
    ``|l1 - l2| <= d <= l1 + l2`` of the distance ``d`` from the HFE axis to the target in the
    leg plane. A target outside it is moved onto the nearest shell boundary along the ray from
    the HFE axis (HAA angle kept), the angles for that point are returned and the flag is True.
    The controller must always produce a torque, so IK never raises.

    Returns
    -------
    a, b, c : float
        HAA, HFE, KFE angles (rad).
    clamped : bool
        True if the target was outside the workspace (by more than :data:`REACH_TOL`).
    """
    r = hypot(y, z)
    a = atan2(y, -z) if r > AXIS_EPS else 0.0
    # target relative to the HFE axis, in the leg plane (u along x, w along the abducted z)
    u = x
    w = l0 - r
    d = hypot(u, w)
    d_hi = l1 + l2
    d_lo = abs(l1 - l2)
    clamped = False
    if d > d_hi:
        clamped = d - d_hi > REACH_TOL
        u, w, d = u * d_hi / d, w * d_hi / d, d_hi
    elif d < d_lo:
        clamped = d_lo - d > REACH_TOL
        if d > 0.0:
            u, w = u * d_lo / d, w * d_lo / d
        else:
            u, w = 0.0, -d_lo
        d = d_lo
    cos_c = (d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    c = acos(min(1.0, max(-1.0, cos_c)))
    b = atan2(-u, -w) - atan2(l2 * sin(c), l1 + l2 * cos(c))
    return a, b, c, clamped


def rotation(roll: float, pitch: float, yaw: float) -> Mat3:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (body to world) as a row-major 9-tuple."""
    sr, cr = sin(roll), cos(roll)
    sp, cp = sin(pitch), cos(pitch)
    sy, cy = sin(yaw), cos(yaw)
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)  # fmt: skip


def rotate(r: tuple[float, ...], x: float, y: float, z: float) -> Vec3:
    """``R v``: the body-frame vector ``v`` in world axes (``r`` from :func:`rotation`)."""
    return (r[0] * x + r[1] * y + r[2] * z,
            r[3] * x + r[4] * y + r[5] * z,
            r[6] * x + r[7] * y + r[8] * z)  # fmt: skip


def rotate_back(r: tuple[float, ...], x: float, y: float, z: float) -> Vec3:
    """``R^T v``: the world-frame vector ``v`` in body axes (``r`` from :func:`rotation`)."""
    return (r[0] * x + r[3] * y + r[6] * z,
            r[1] * x + r[4] * y + r[7] * z,
            r[2] * x + r[5] * y + r[8] * z)  # fmt: skip


def omega_world(roll: float, pitch: float, yaw: float,
                droll: float, dpitch: float, dyaw: float) -> Vec3:  # fmt: skip
    """Angular velocity of the body in the world frame from the Euler-angle rates (rad/s).

    For ``R = Rz(yaw) Ry(pitch) Rx(roll)``:
    ``omega = dyaw e_z + dpitch Rz(yaw) e_y + droll Rz(yaw) Ry(pitch) e_x``.
    """
    sp, cp = sin(pitch), cos(pitch)
    sy, cy = sin(yaw), cos(yaw)
    return (cy * cp * droll - sy * dpitch,
            sy * cp * droll + cy * dpitch,
            dyaw - sp * droll)  # fmt: skip


def omega_body(roll: float, pitch: float, yaw: float,
               droll: float, dpitch: float, dyaw: float) -> Vec3:  # fmt: skip
    """Angular velocity of the body in the body frame from the Euler-angle rates (rad/s)."""
    sr, cr = sin(roll), cos(roll)
    sp, cp = sin(pitch), cos(pitch)
    return (droll - sp * dyaw,
            cr * dpitch + sr * cp * dyaw,
            -sr * dpitch + cr * cp * dyaw)  # fmt: skip


# --- arrays over legs ---------------------------------------------------------------------


def _legs(arr: np.ndarray | Sequence[Sequence[float]], name: str) -> np.ndarray:
    out = np.asarray(arr, dtype=float)
    if out.shape != (N_LEGS, 3):
        raise ValueError(f"{name}: expected shape ({N_LEGS}, 3), got {out.shape}")
    return out


class LegKinematics:
    """Forward/inverse kinematics and Jacobians of the four legs.

    Parameters
    ----------
    lengths : tuple of float
        ``(l_hip, l_thigh, l_shank)`` (m), e.g. :attr:`controller.params.Robot.foot_chain`.
    hip_offsets : array_like, shape (4, 3)
        HAA joint positions in the body frame (m), legs FL, FR, RL, RR.
    """

    def __init__(self, lengths: Sequence[float], hip_offsets: Sequence[Sequence[float]]):
        self.lengths: tuple[float, float, float] = tuple(float(v) for v in lengths)  # type: ignore[assignment]
        if len(self.lengths) != 3 or min(self.lengths) <= 0.0:
            raise ValueError(f"lengths = {lengths!r}: expected three lengths > 0 (m)")
        self.hip_offsets = _legs(hip_offsets, "hip_offsets")

    def fk(self, joints: np.ndarray) -> np.ndarray:
        """Foot positions in the hip frames.

        Parameters
        ----------
        joints : ndarray, shape (4, 3)
            (HAA, HFE, KFE) per leg (rad).

        Returns
        -------
        ndarray, shape (4, 3)
            Feet relative to their hips, body-aligned axes (m).
        """
        j = _legs(joints, "joints")
        l0, l1, l2 = self.lengths
        return np.array([chain_fk(a, b, c, l0, l1, l2) for a, b, c in j.tolist()])

    def jacobian(self, joints: np.ndarray) -> np.ndarray:
        """Leg Jacobians ``d p_foot / d q_leg`` (eq. 3.8), shape (4, 3, 3) (m/rad)."""
        j = _legs(joints, "joints")
        l0, l1, l2 = self.lengths
        return np.array(
            [chain_fk_jacobian(a, b, c, l0, l1, l2)[1] for a, b, c in j.tolist()]
        ).reshape(N_LEGS, 3, 3)

    def ik(self, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles for foot positions in the hip frames; see :func:`chain_ik` for the policy.

        Parameters
        ----------
        feet : ndarray, shape (4, 3)
            Feet relative to their hips (m).

        Returns
        -------
        joints : ndarray, shape (4, 3)
            (HAA, HFE, KFE) per leg (rad).
        clamped : ndarray of bool, shape (4,)
            True where the target was outside the workspace and was moved onto its boundary.
        """
        f = _legs(feet, "feet")
        l0, l1, l2 = self.lengths
        sol = [chain_ik(x, y, z, l0, l1, l2) for x, y, z in f.tolist()]
        return np.array([s[:3] for s in sol]), np.array([s[3] for s in sol], dtype=bool)

    def feet_body(self, joints: np.ndarray) -> np.ndarray:
        """Foot positions in the body frame, shape (4, 3) (m)."""
        return self.hip_offsets + self.fk(joints)

    def feet_world(self, q: np.ndarray) -> np.ndarray:
        """Foot positions in the world frame for generalized coordinates ``q`` (shape (18,))."""
        q = np.asarray(q, dtype=float)
        return body_to_world(q[:3], q[3:6], self.feet_body(q[6:].reshape(N_LEGS, 3)))


def rotation_matrix(rpy: Sequence[float] | np.ndarray) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape (3, 3), body to world."""
    return np.array(rotation(*(float(v) for v in rpy))).reshape(3, 3)


def yaw_matrix(yaw: float) -> np.ndarray:
    """``Rz(yaw)``, shape (3, 3): heading frame to world."""
    return rotation_matrix((0.0, 0.0, yaw))


def body_to_world(
    position: Sequence[float] | np.ndarray, rpy: Sequence[float] | np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Map points from the body frame to the world frame.

    Parameters
    ----------
    position : array_like, shape (3,)
        Body CoG in the world frame (m).
    rpy : array_like, shape (3,)
        Roll, pitch, yaw (rad).
    points : ndarray, shape (..., 3)
        Points in the body frame (m).
    """
    return np.asarray(position, float) + np.asarray(points, float) @ rotation_matrix(rpy).T


def world_to_body(
    position: Sequence[float] | np.ndarray, rpy: Sequence[float] | np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Inverse of :func:`body_to_world`; ``points`` shape (..., 3) in the world frame (m)."""
    return (np.asarray(points, float) - np.asarray(position, float)) @ rotation_matrix(rpy)


def euler_rates_to_omega(
    rpy: Sequence[float], rates: Sequence[float], frame: str = "world"
) -> np.ndarray:
    """Angular velocity (rad/s), shape (3,), from roll/pitch/yaw and their rates ``dq[3:6]``.

    Parameters
    ----------
    frame : {"world", "body"}
        Frame in which the angular velocity is expressed.
    """
    if frame == "world":
        return np.array(omega_world(*map(float, rpy), *map(float, rates)))
    if frame == "body":
        return np.array(omega_body(*map(float, rpy), *map(float, rates)))
    raise ValueError(f"frame = {frame!r}: expected 'world' or 'body'")
