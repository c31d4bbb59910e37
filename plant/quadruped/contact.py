"""Foot kinematics and the thesis's soft ground contact (eqs. 2.3-2.6) as one compiled kernel.

The Exudyn kinematic tree computes the rigid-body dynamics; this module supplies the generalized
forces that act on it: the four foot contacts, the joint torques with joint damping, and an
external body wrench. It is called by Exudyn at every right-hand-side evaluation of the
integrator (Exudyn's ``forceUserFunction`` of ``ObjectKinematicTree``), so the contact law is
evaluated inside the integrator, not once per communication step.

Everything here works on the kinematic tree's coordinate order, which is the thesis layout with
the three Euler angles reversed (the tree's joints are Px, Py, Pz, Rz, Ry, Rx so that
``R = Rz(yaw) Ry(pitch) Rx(roll)``)::

    tree = (x, y, z, yaw, pitch, roll, legs...)     thesis q = (x, y, z, roll, pitch, yaw, legs...)

The kernel is compiled with numba when it is installed; without numba the same code runs as
plain Python (slowly, but with the same results up to the last bits of libm).

Contact law per foot i with world position p = (x, y, z) and velocity v (eq. 2.6: contact if
z <= 0 on the thesis's flat floor)::

    f_z = max(0, -k_z z - d_z zdot)                          (2.5)
    f_x = -k_xy (x - x0) - d_xy xdot,  f_y likewise          (2.3), (2.4)

(x0, y0) is the touchdown point, stored when the foot first reaches the ground (see
:class:`plant.quadruped.model.QuadrupedPlant`) and released when it lifts off. Until the anchor is
stored (at most one integrator step after touchdown) the horizontal spring displacement is taken
as zero and only the damper acts. Terrain, friction and the nonlinear law 2.1 generalize this
(:func:`foot_force`; the law and its parameters are described in :mod:`plant.quadruped.ground`);
with the default ground it is exactly the law above.

Every compiled function the kernels call lives in this one file: numba's on-disk cache of a
function is invalidated by changes to its own source file only, so a callee in another module
could be served stale.
"""

from __future__ import annotations

import math

import numpy as np

from plant.kernels import HAVE_NUMBA, njit, state_is_sane  # noqa: F401 - part of the API
from plant.quadruped.ground import (
    FLAT,
    G_COS,
    G_EDGES,
    G_GRID,
    G_HEIGHTS,
    G_HM,
    G_KN,
    G_LAMBDA,
    G_LAW,
    G_MU,
    G_N,
    G_NSTEPS,
    G_RAMP,
    G_S0,
    G_SIN,
    G_TAN,
    G_TERRAIN,
    HEIGHTMAP,
    LINEAR,
    SLOPE,
)

#: tree-order indices of the base coordinates
TX, TY, TZ, TYAW, TPITCH, TROLL = 0, 1, 2, 3, 4, 5
#: permutation between thesis q and tree coordinates (its own inverse)
Q_TO_TREE = np.array([0, 1, 2, 5, 4, 3, *range(6, 18)], dtype=np.int64)

#: layout of the geometry vector handed to the kernel
GEOM_SIZE = 4 * 3 + 3


#: packed arrays of :class:`plant.quadruped.model.QuadrupedPlant` (fewer arguments per kernel call:
#: numba's dispatcher costs ~70 ns per argument, and the kernel runs at every RK stage).
#: parameters: geometry (15), contact k_z d_z k_xy d_xy (4), joint damping (1), then the packed
#: ground (:func:`plant.quadruped.ground.ground_vector`, its size depends on the terrain)
PAR_SIZE = GEOM_SIZE + 4 + 1
#: inputs: joint torques (12), body wrench force + torque, world frame (6)
INP_SIZE = 12 + 6
#: outputs: generalized forces (18, tree order), foot positions, velocities, ground forces
#: (4 x 3 each, world frame), foot heights above the terrain (4), slip velocities (4 x 3, world
#: frame), slipping flags (4, 1.0 = slipping)
OUT_SIZE = 18 + 3 * 12 + 4 + 12 + 4
#: offsets in the outputs
O_POS, O_VEL, O_GRF, O_GAP, O_SLIP, O_SLIPPING = 18, 30, 42, 54, 58, 70


def geometry_vector(hip_offsets, l_hip: float, l_thigh: float, l_shank: float) -> np.ndarray:
    """Pack the leg geometry for the kernel: 4 hip offsets (body frame, m), then link lengths."""
    g = np.zeros(GEOM_SIZE)
    g[:12] = np.asarray(hip_offsets, dtype=float).reshape(12)
    g[12:15] = (l_hip, l_thigh, l_shank)
    return g


@njit(cache=True, fastmath=False)
def _rot_zyx(yaw, pitch, roll, R):
    """R = Rz(yaw) Ry(pitch) Rx(roll), written into ``R`` (3, 3)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr


@njit(cache=True, fastmath=False, inline="always")
def _mv(R, x, y, z):
    """R @ (x, y, z) as a tuple (no allocation)."""
    return (R[0, 0] * x + R[0, 1] * y + R[0, 2] * z,
            R[1, 0] * x + R[1, 1] * y + R[1, 2] * z,
            R[2, 0] * x + R[2, 1] * y + R[2, 2] * z)


@njit(cache=True, fastmath=False, inline="always")
def _set_cross(jac, i, j, a0, a1, a2, b0, b1, b2):
    """jac[i, :, j] = a x b."""
    jac[i, 0, j] = a1 * b2 - a2 * b1
    jac[i, 1, j] = a2 * b0 - a0 * b2
    jac[i, 2, j] = a0 * b1 - a1 * b0


@njit(cache=True, fastmath=False)
def foot_jacobians(qt, geom, pos, jac):
    """World foot positions and their Jacobians with respect to the tree coordinates.

    Parameters
    ----------
    qt : ndarray, shape (18,)
        Tree coordinates.
    geom : ndarray, shape (15,)
        From :func:`geometry_vector`.
    pos : ndarray, shape (4, 3)
        Output: foot positions, world frame (m).
    jac : ndarray, shape (4, 3, 9)
        Output: for each foot the 3x9 Jacobian columns (x, y, z, yaw, pitch, roll, HAA, HFE,
        KFE of that leg); all other columns are zero.
    """
    yaw, pitch, roll = qt[TYAW], qt[TPITCH], qt[TROLL]
    R = np.empty((3, 3))
    _rot_zyx(yaw, pitch, roll, R)
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    l_hip, l_thigh, l_shank = geom[12], geom[13], geom[14]
    bx, by, bz = qt[TX], qt[TY], qt[TZ]
    for i in range(4):
        haa, hfe, kfe = qt[6 + 3 * i], qt[7 + 3 * i], qt[8 + 3 * i]
        ca, sa = math.cos(haa), math.sin(haa)
        c1, s1 = math.cos(hfe), math.sin(hfe)
        c12, s12 = math.cos(hfe + kfe), math.sin(hfe + kfe)
        # body-frame vectors from the HAA joint: the leg is planar (x, z) in the HAA frame and
        # Rx(haa) maps (vx, 0, vz) to (vx, -sa vz, ca vz)
        th_x, th_z = -l_thigh * s1, -l_thigh * c1
        sh_x, sh_z = -l_shank * s12, -l_shank * c12
        hfe_b = (0.0, l_hip * sa, -l_hip * ca)
        knee_b = (th_x, hfe_b[1] - sa * th_z, hfe_b[2] + ca * th_z)
        foot_b = (knee_b[0] + sh_x, knee_b[1] - sa * sh_z, knee_b[2] + ca * sh_z)
        h = _mv(R, geom[3 * i], geom[3 * i + 1], geom[3 * i + 2])
        f = _mv(R, foot_b[0], foot_b[1], foot_b[2])
        e1 = _mv(R, hfe_b[0], hfe_b[1], hfe_b[2])
        k = _mv(R, knee_b[0], knee_b[1], knee_b[2])
        # foot relative to the base (r), the HAA, HFE and KFE joints, world frame
        r0, r1, r2 = h[0] + f[0], h[1] + f[1], h[2] + f[2]
        pos[i, 0], pos[i, 1], pos[i, 2] = bx + r0, by + r1, bz + r2
        for a in range(3):
            for b in range(3):
                jac[i, a, b] = 1.0 if a == b else 0.0
        # Euler joints: yaw about z, pitch about Rz e_y, roll about Rz Ry e_x
        _set_cross(jac, i, 3, 0.0, 0.0, 1.0, r0, r1, r2)
        _set_cross(jac, i, 4, -sy, cy, 0.0, r0, r1, r2)
        _set_cross(jac, i, 5, cy * cp, sy * cp, -sp, r0, r1, r2)
        # leg joints: HAA about body x; HFE and KFE about Rx(haa) e_y
        ay = _mv(R, 0.0, ca, sa)
        _set_cross(jac, i, 6, R[0, 0], R[1, 0], R[2, 0], f[0], f[1], f[2])
        _set_cross(jac, i, 7, ay[0], ay[1], ay[2], f[0] - e1[0], f[1] - e1[1], f[2] - e1[2])
        _set_cross(jac, i, 8, ay[0], ay[1], ay[2], f[0] - k[0], f[1] - k[1], f[2] - k[2])


# ------------------------------------------------- ground (parameters: plant.quadruped.ground)

@njit(cache=True, fastmath=False)
def _steps_height(gv, s):
    """Height and slope dh/ds of the steps terrain at distance ``s`` along the heading."""
    h = 0.0
    half = 0.5 * gv[G_RAMP]
    for i in range(int(gv[G_NSTEPS])):
        e, hi = gv[G_EDGES + i], gv[G_HEIGHTS + i]
        if s >= e + half:
            h = hi
        elif s > e - half:
            rate = (hi - h) / gv[G_RAMP]
            return h + rate * (s - (e - half)), rate
        else:
            break
    return h, 0.0


@njit(cache=True, fastmath=False)
def _heightmap(gv, x, y):
    """Bilinear height and gradient (dh/dx, dh/dy) of the height map at (x, y)."""
    nx, ny = int(gv[G_HM]), int(gv[G_HM + 1])
    sp = gv[G_HM + 4]
    u = (x - gv[G_HM + 2]) / sp
    w = (y - gv[G_HM + 3]) / sp
    inside_u = 0.0 <= u <= nx - 1
    inside_w = 0.0 <= w <= ny - 1
    u = min(max(u, 0.0), nx - 1.0)
    w = min(max(w, 0.0), ny - 1.0)
    i = min(int(u), nx - 2)
    j = min(int(w), ny - 2)
    fu, fw = u - i, w - j
    b = G_GRID + j * nx + i
    h00, h10 = gv[b], gv[b + 1]
    h01, h11 = gv[b + nx], gv[b + nx + 1]
    h = (h00 * (1 - fu) + h10 * fu) * (1 - fw) + (h01 * (1 - fu) + h11 * fu) * fw
    gx = ((h10 - h00) * (1 - fw) + (h11 - h01) * fw) / sp if inside_u else 0.0
    gy = ((h01 - h00) * (1 - fu) + (h11 - h10) * fu) / sp if inside_w else 0.0
    return h, gx, gy


@njit(cache=True, fastmath=False)
def terrain(gv, x, y):
    """Terrain height h (m) and unit normal (nx, ny, nz) at world (x, y)."""
    kind = int(gv[G_TERRAIN])
    if kind == FLAT:
        return 0.0, 0.0, 0.0, 1.0
    if kind == HEIGHTMAP:
        h, gx, gy = _heightmap(gv, x, y)
    else:
        c, sn = gv[G_COS], gv[G_SIN]
        s = x * c + y * sn
        if kind == SLOPE:
            if s >= gv[G_S0]:
                h, rate = gv[G_TAN] * s, gv[G_TAN]
            else:
                h, rate = gv[G_TAN] * gv[G_S0], 0.0
        else:
            h, rate = _steps_height(gv, s)
        gx, gy = rate * c, rate * sn
    norm = math.sqrt(1.0 + gx * gx + gy * gy)
    return h, -gx / norm, -gy / norm, 1.0 / norm


@njit(cache=True, fastmath=False)
def gap(gv, x, y, z):
    """Height of a point above the terrain, world z (m); contact iff <= 0 (eq. 2.6)."""
    return z - terrain(gv, x, y)[0]


@njit(cache=True, fastmath=False)
def foot_force(gv, contact, p, v, anchor, anchored, f, v_slip):
    """Ground force on one foot; returns (gap, slipping).

    Parameters
    ----------
    gv : ndarray
        Packed ground (:func:`plant.quadruped.ground.ground_vector`).
    contact : ndarray, shape (4,)
        k_z, d_z, k_xy, d_xy of ``[contact]``.
    p, v : ndarray, shape (3,)
        Foot position (m) and velocity (m/s).
    anchor : ndarray, shape (3,)
        Stored touchdown point (used if ``anchored``).
    f, v_slip : ndarray, shape (3,)
        Output: the force on the foot (N) and the tangential foot velocity (m/s, zero out of
        contact).
    """
    h, nx, ny, nz = terrain(gv, p[0], p[1])
    g = p[2] - h
    f[0] = f[1] = f[2] = 0.0
    v_slip[0] = v_slip[1] = v_slip[2] = 0.0
    if not g <= 0.0:  # eq. 2.6
        return g, False
    k_z, d_z, k_xy, d_xy = contact[0], contact[1], contact[2], contact[3]
    delta = -g * nz
    vn = v[0] * nx + v[1] * ny + v[2] * nz
    if int(gv[G_LAW]) == LINEAR:
        fn = max(0.0, k_z * delta - d_z * vn)  # eq. 2.5
    else:
        dn = delta ** gv[G_N]
        fn = max(0.0, dn * (gv[G_KN] - gv[G_LAMBDA] * vn))  # eq. 2.1
    dx = p[0] - anchor[0] if anchored else 0.0
    dy = p[1] - anchor[1] if anchored else 0.0
    dz = p[2] - anchor[2] if anchored else 0.0
    if nz == 1.0:  # level ground: the thesis's expressions, operation for operation
        vt0, vt1, vt2 = v[0], v[1], 0.0
        ft0 = -k_xy * dx - d_xy * vt0  # eq. 2.3
        ft1 = -k_xy * dy - d_xy * vt1  # eq. 2.4
        ft2 = 0.0
    else:  # the same in the tangent plane
        dd = dx * nx + dy * ny + dz * nz
        vt0, vt1, vt2 = v[0] - vn * nx, v[1] - vn * ny, v[2] - vn * nz
        ft0 = -k_xy * (dx - dd * nx) - d_xy * vt0
        ft1 = -k_xy * (dy - dd * ny) - d_xy * vt1
        ft2 = -k_xy * (dz - dd * nz) - d_xy * vt2
    slipping = False
    mu = gv[G_MU]
    if mu < math.inf:
        mag = math.sqrt(ft0 * ft0 + ft1 * ft1 + ft2 * ft2)
        limit = mu * fn
        if mag > limit:
            scale = limit / mag
            ft0, ft1, ft2 = ft0 * scale, ft1 * scale, ft2 * scale
            slipping = True
    if nz == 1.0:
        f[0], f[1], f[2] = ft0, ft1, fn
    else:
        f[0], f[1], f[2] = ft0 + fn * nx, ft1 + fn * ny, ft2 + fn * nz
    v_slip[0], v_slip[1], v_slip[2] = vt0, vt1, vt2
    return g, slipping


@njit(cache=True, fastmath=False)
def touchdown_point(gv, prev, pos, anchor):
    """Where the straight path from ``prev`` to ``pos`` (the foot in the last step) crossed the
    terrain, written into ``anchor`` (3,), z on the terrain; returns the fraction of the path."""
    g0 = gap(gv, prev[0], prev[1], prev[2])
    g1 = gap(gv, pos[0], pos[1], pos[2])
    s = g0 / (g0 - g1) if g0 > 0.0 else 1.0
    anchor[0] = prev[0] + s * (pos[0] - prev[0])
    anchor[1] = prev[1] + s * (pos[1] - prev[1])
    anchor[2] = terrain(gv, anchor[0], anchor[1])[0]
    return s


@njit(cache=True, fastmath=False)
def slide_anchor(gv, contact, p, f, anchor):
    """Move a slipping foot's anchor so that its spring alone is at the Coulomb limit.

    ``f`` is the (limited) force on the foot at the end of the step; its tangential part,
    of magnitude mu f_n, gives the direction. The anchor is put at ``p + (mu f_n / k_xy) u``
    with u that direction (tangent plane), i.e. behind the sliding foot.
    """
    _, nx, ny, nz = terrain(gv, p[0], p[1])
    fn = f[0] * nx + f[1] * ny + f[2] * nz
    t0, t1, t2 = f[0] - fn * nx, f[1] - fn * ny, f[2] - fn * nz
    k_xy = contact[2]
    c = 1.0 / k_xy if k_xy > 0.0 else 0.0
    anchor[0] = p[0] + c * t0
    anchor[1] = p[1] + c * t1
    anchor[2] = p[2] + c * t2


# ------------------------------------------------------------------ the quadruped's feet

@njit(cache=True, fastmath=False)
def generalized_forces(qt, qt_t, geom, contact, ground, anchors, anchored, torques,
                       joint_damping, wrench, out_q, out_pos, out_vel, out_grf, out_gap,
                       out_slip, out_slipping):
    """Generalized forces (tree order) of contact, joint torques, joint damping and a body wrench.

    Parameters
    ----------
    qt, qt_t : ndarray, shape (18,)
        Tree coordinates and velocities.
    geom : ndarray, shape (15,)
        Leg geometry (:func:`geometry_vector`).
    contact : ndarray, shape (4,)
        k_z, d_z, k_xy, d_xy.
    ground : ndarray
        Packed ground (:func:`plant.quadruped.ground.ground_vector`).
    anchors : ndarray, shape (4, 3)
        Stored touchdown points, world frame (m).
    anchored : ndarray of bool, shape (4,)
        Whether a touchdown point is stored for each foot.
    torques : ndarray, shape (12,)
        Joint torques (N m), joint order of the thesis.
    joint_damping : float
        Viscous joint friction (N m s/rad).
    wrench : ndarray, shape (6,)
        External force (N) and torque (N m) on the body at its CoG, world frame.
    out_q : ndarray, shape (18,)
        Output: generalized forces in tree order.
    out_pos, out_vel, out_grf, out_slip : ndarray, shape (4, 3)
        Output: foot positions, foot velocities, ground reaction forces on the feet and the
        feet's tangential (slip) velocities, world frame.
    out_gap, out_slipping : ndarray, shape (4,)
        Output: foot heights above the terrain (m; contact iff <= 0) and 1.0 where a foot
        slips (its tangential force is at the Coulomb limit).
    """
    jac = np.empty((4, 3, 9))
    foot_jacobians(qt, geom, out_pos, jac)
    for j in range(18):
        out_q[j] = 0.0
    for i in range(4):
        cols = (0, 1, 2, 3, 4, 5, 6 + 3 * i, 7 + 3 * i, 8 + 3 * i)
        for k in range(3):
            acc = 0.0
            for j in range(9):
                acc += jac[i, k, j] * qt_t[cols[j]]
            out_vel[i, k] = acc
        g, slipping = foot_force(ground, contact, out_pos[i], out_vel[i], anchors[i],
                                 anchored[i], out_grf[i], out_slip[i])
        out_gap[i] = g
        out_slipping[i] = 1.0 if slipping else 0.0
        fx, fy, fz = out_grf[i, 0], out_grf[i, 1], out_grf[i, 2]
        for j in range(9):
            out_q[cols[j]] += jac[i, 0, j] * fx + jac[i, 1, j] * fy + jac[i, 2, j] * fz
    for j in range(12):
        out_q[6 + j] += torques[j] - joint_damping * qt_t[6 + j]
    # body wrench: force on the translational joints, torque projected on the Euler joint axes
    yaw, pitch = qt[TYAW], qt[TPITCH]
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    out_q[TX] += wrench[0]
    out_q[TY] += wrench[1]
    out_q[TZ] += wrench[2]
    out_q[TYAW] += wrench[5]
    out_q[TPITCH] += -sy * wrench[3] + cy * wrench[4]
    out_q[TROLL] += cy * cp * wrench[3] + sy * cp * wrench[4] - sp * wrench[5]


@njit(cache=True, fastmath=False)
def latch_anchors(ground, pos, gaps, prev, anchors, anchored):
    """Store the touchdown point of every foot that reached the ground (``gaps`` <= 0) and
    release lifted feet.

    The stored point is where the straight path from the previous foot position ``prev`` to
    ``pos`` crossed the terrain (:func:`touchdown_point`). ``prev`` is
    updated to ``pos``. Returns True if any anchor changed.
    """
    changed = False
    for i in range(4):
        if gaps[i] <= 0.0 and not anchored[i]:
            touchdown_point(ground, prev[i], pos[i], anchors[i])
            anchored[i] = True
            changed = True
        elif gaps[i] > 0.0 and anchored[i]:
            anchored[i] = False
            changed = True
        for k in range(3):
            prev[i, k] = pos[i, k]
    return changed


@njit(cache=True, fastmath=False)
def slide_anchors(ground, contact, out, anchors, anchored):
    """Move the anchors of slipping feet after them (:func:`slide_anchor`);
    True if any moved."""
    moved = False
    for i in range(4):
        if out[O_SLIPPING + i] != 0.0 and anchored[i]:
            slide_anchor(ground, contact, out[O_POS + 3 * i:O_POS + 3 * i + 3],
                         out[O_GRF + 3 * i:O_GRF + 3 * i + 3], anchors[i])
            moved = True
    return moved


@njit(cache=True, fastmath=False)
def packed_forces(qt, qt_t, par, inp, anchors, anchored, out):
    """:func:`generalized_forces` on the packed arrays (layouts: :data:`PAR_SIZE`,
    :data:`INP_SIZE`, :data:`OUT_SIZE`)."""
    g = GEOM_SIZE
    generalized_forces(qt, qt_t, par[:g], par[g:g + 4], par[g + 5:], anchors,
                       anchored, inp[:12], par[g + 4], inp[12:18], out[:18],
                       out[O_POS:O_VEL].reshape((4, 3)), out[O_VEL:O_GRF].reshape((4, 3)),
                       out[O_GRF:O_GAP].reshape((4, 3)), out[O_GAP:O_SLIP],
                       out[O_SLIP:O_SLIPPING].reshape((4, 3)), out[O_SLIPPING:OUT_SIZE])


#: a touchdown this close to either end of an inner step (as a fraction of it) is not split off
SPLIT_MARGIN = 1e-6
#: :func:`finish_step` results other than a split fraction
STEP_DONE, STATE_NOT_SANE = 2.0, -1.0


@njit(cache=True, fastmath=False)
def touchdown_fraction(ground, prev, gaps, anchored):
    """Where in the last inner step the first foot reached the ground, as a fraction of the
    step: where the straight path from ``prev`` to the foot's new position (height ``gaps``
    above the terrain) crossed the terrain, smallest over the feet that were above the ground
    (without an anchor) and are not anymore; 2.0 if none.

    The new position is the end of a step in which the contact force already acted, so this lies a
    little after the foot's free-flight crossing (0.04 of the step for a 1 cm drop). Splitting
    there was 3-18x more accurate against a 20x finer step, standing and trotting, than
    splitting at the crossing extrapolated from the start of the step (measured; why is not
    understood yet), so this is the one used.
    """
    s_min = STEP_DONE
    for i in range(4):
        z1 = gaps[i]
        if z1 > 0.0 or anchored[i]:
            continue
        z0 = gap(ground, prev[i, 0], prev[i, 1], prev[i, 2])
        if z0 > 0.0:
            s = z0 / (z0 - z1)
            if s < s_min:
                s_min = s
    return s_min


@njit(cache=True, fastmath=False)
def finish_step(qt, qt_t, par, inp, anchors, anchored, prev, max_position, max_velocity, out,
                split):
    """Everything the quadruped does after an inner step, in one call (packed arrays).

    Returns :data:`STATE_NOT_SANE` (changing nothing) if the state is not sane
    (:func:`state_is_sane`). With ``split`` true, a touchdown inside the step away from its
    ends (:func:`touchdown_fraction`) is returned as its fraction s of the step, with nothing
    stored: the caller redoes the step in two parts, so that the integrator does not step
    across the jump of the contact damper force at z = 0 (eqs. 2.3-2.5). Otherwise evaluates
    the kernel outputs at the new state, stores/releases touchdown points
    (:func:`latch_anchors`), evaluates again if one changed, and returns :data:`STEP_DONE`.
    """
    if not state_is_sane(qt, qt_t, max_position, max_velocity):
        return STATE_NOT_SANE
    packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
    ground = par[GEOM_SIZE + 5:]
    pos = out[O_POS:O_VEL].reshape((4, 3))
    gaps = out[O_GAP:O_SLIP]
    if split:
        s = touchdown_fraction(ground, prev, gaps, anchored)
        if SPLIT_MARGIN < s < 1.0 - SPLIT_MARGIN:
            return s
    if latch_anchors(ground, pos, gaps, prev, anchors, anchored):
        packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
    if slide_anchors(ground, par[GEOM_SIZE:GEOM_SIZE + 4], out, anchors, anchored):
        packed_forces(qt, qt_t, par, inp, anchors, anchored, out)
    return STEP_DONE


@njit(cache=True, fastmath=False)
def write_outputs(qt, qt_t, out, q, dq, contact, grf_out, p_foot, v_slip, slipping):
    """Copy the plant outputs into the FMU's arrays: q, dq in thesis order (18,), contact flags
    (4,) of eq. 2.6, grf, foot positions and slip velocities (12,) as (x, y, z) per leg, world
    frame, slipping flags (4,)."""
    for j in range(18):
        k = j
        if j == TROLL:
            k = 3
        elif j == 3:
            k = TROLL
        q[j] = qt[k]
        dq[j] = qt_t[k]
    for i in range(4):
        contact[i] = out[O_GAP + i] <= 0.0
        slipping[i] = out[O_SLIPPING + i] != 0.0
        for k in range(3):
            grf_out[3 * i + k] = out[O_GRF + 3 * i + k]
            p_foot[3 * i + k] = out[O_POS + 3 * i + k]
            v_slip[3 * i + k] = out[O_SLIP + 3 * i + k]
