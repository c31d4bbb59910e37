"""The control laws of thesis chapter 3, one small function per equation, on plain floats.

:class:`reference.raibert.core.RaibertController` composes these; each is unit-tested against
hand-computed values. Frames are named per argument: "world" (z up), "heading" (world rotated by
the yaw), "body". Forces are those the leg exerts *on the body* at its hip unless said otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import cos, pi, sin, sqrt

Vec3 = tuple[float, float, float]

#: below this spring length (m) the virtual leg has no direction and exerts no force
MIN_SPRING_LENGTH = 1e-9
_TWO_PI = 2.0 * pi


def saturate(x: float, limit: float) -> float:
    """Clip ``x`` to ``[-limit, limit]``; a NaN becomes 0 (the output must stay finite)."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x if x == x else 0.0


def wrap_angle(x: float) -> float:
    """Map an angle (rad) to ``[-pi, pi)``."""
    return (x + pi) % _TWO_PI - pi


def guard_liftoff(
    knees: Sequence[float], force_z: float, touched: Sequence[bool], contact: Sequence[bool],
    knee_liftoff: float, elapsed: float, min_stance: float, all_lost: bool = False,
) -> bool:
    """Guard G(stance, flight), eq. 3.9, for the stance pair.

    ``elapsed >= min_stance and (any(knee < knee_liftoff) or F_z < 0 or a stance leg lost
    contact)``; with ``all_lost`` the last condition is "every stance leg lost contact".

    Parameters
    ----------
    knees : sequence of float
        KFE angles of the stance legs (rad).
    force_z : float
        World-vertical component of the virtual-leg force, eqs. 3.13 + 3.19, before the
        push-only bound (N).
    touched : sequence of bool
        Whether each stance leg has had ground contact since this stance began.
    contact : sequence of bool
        Current contact of each stance leg.
    knee_liftoff : float
        Knee threshold (thesis 0.9 rad).
    elapsed : float
        Time since the stance began (s).
    min_stance : float
        Dwell time before the guard may fire (s); 0 is the thesis.
    all_lost : bool
        False: one stance leg that lost contact ends the stance (thesis); true: only when all
        did (a disturbance that lifts one foot of the pair must not start a flight while the
        other carries the robot).

    Notes
    -----
    Two departures from a literal reading, both for touchdown transients of a soft ground:

    * "lost contact" means touched and now not in contact: right after the touchdown that
      started the stance (guard 3.10 needs only one foot down) the other foot may not have
      landed yet;
    * the dwell ``min_stance``: in the first milliseconds the feet bounce on the ground spring
      (the contact flag flickers) and sink into it faster than the CoM descends (so
      ``|r| > |r0|`` and ``F_z < 0`` for a moment); without the dwell either ends the stance
      at once and the state machine races through the phases.
    """
    if elapsed < min_stance:
        return False
    if force_z < 0.0:
        return True
    lost = [was and not now for was, now in zip(touched, contact, strict=True)]
    if any(knee < knee_liftoff for knee in knees):
        return True
    return all(lost) if all_lost else any(lost)


def guard_touchdown(
    knees: Sequence[float], contact: Sequence[bool], knee_touchdown: float
) -> bool:
    """Guard G(flight, stance), eq. 3.10, for the pair preparing for stance.

    ``any(knee >= knee_touchdown) and any(contact)``.
    """
    return any(k >= knee_touchdown for k in knees) and any(contact)


def measure_stance_time(
    estimate: float, measured: float, weight: float, t_min: float, t_max: float
) -> float:
    """Update the stance-duration estimate T_st (§3.2.3) with one measured stance (s).

    ``T_st <- (1 - weight) T_st + weight * clip(measured, t_min, t_max)``; ``weight = 1`` is the
    thesis (the last measurement); the clip keeps one aborted stance from wrecking eq. 3.1.
    """
    m = min(t_max, max(t_min, measured)) if measured == measured else estimate
    return (1.0 - weight) * estimate + weight * m


def virtual_leg_force(r: Vec3, r0_length: float, stiffness: float) -> tuple[Vec3, float]:
    """Virtual-leg spring force, eqs. 3.12-3.13.

    ``F = k (|r0| - |r|) r / |r|`` with ``r = virtual hip - virtual foot``. Signed: the guard
    3.9 tests its sign; the controller applies only its pushing part (a leg cannot pull on the
    ground).

    Parameters
    ----------
    r : tuple of float
        Virtual hip minus virtual foot, world frame (m).
    r0_length : float
        ``|r0|``, the spring length at touchdown (m).
    stiffness : float
        k (N/m).

    Returns
    -------
    force : tuple of float
        Force on the virtual hip, world frame (N).
    length : float
        ``|r|`` (m).
    """
    length = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if length < MIN_SPRING_LENGTH:
        return (0.0, 0.0, 0.0), length
    s = stiffness * (r0_length - length) / length
    return (s * r[0], s * r[1], s * r[2]), length


def leg_thrust(line: Vec3, thrust: float) -> Vec3:
    """One stance leg's share of the virtual-leg force: ``thrust`` along ``line`` (N, world).

    Raibert's rules for the virtual leg (§3.1.1): each leg exerts half the virtual leg's axial
    thrust. ``line`` runs from the leg's foot to where its hip belongs relative to the virtual
    hip (the CoM plus the heading-rotated hip offset). With the feet placed by eqs. 3.4-3.5 and
    no yaw correction the two lines are parallel to ``r`` of eq. 3.13, so the pair's resultant
    is eq. 3.13 through the CoM. A foot rotation beta (3.6) tilts the two lines oppositely, and
    that couple is the yaw moment of Fig. 3.6; with equal parallel shares rotating the feet
    would make no yaw moment at all.

    The own lines also make the yaw rate unstable on its own (a hip moving sideways past its
    foot is pushed further, as in forward hopping), which the neutral-point term of
    :func:`yaw_angle` and its damping cancel. Without yaw control the controller therefore
    passes ``line = r`` for both legs: equal parallel shares, no yaw moment, the yaw drifts
    freely as in the thesis.
    """
    n = sqrt(line[0] * line[0] + line[1] * line[1] + line[2] * line[2])
    if n < MIN_SPRING_LENGTH:
        return (0.0, 0.0, 0.0)
    s = thrust / n
    return (s * line[0], s * line[1], s * line[2])


def energy(mass: float, gravity: float, height: float, velocity: Vec3) -> float:
    """Energy of eq. 3.18, ``E = m g z + m/2 |v|^2`` (J), CoM height (m) and velocity (m/s)."""
    v2 = velocity[0] * velocity[0] + velocity[1] * velocity[1] + velocity[2] * velocity[2]
    return mass * gravity * height + 0.5 * mass * v2


def energy_force(
    energy_error: float, max_error: float, r0_length: float, length: float, c: float
) -> float:
    """Vertical energy-shaping force, eq. 3.19, ``F_E = dE (|r0| - |r|) c`` (N, world z).

    ``dE = E_ref - E_touchdown`` is first bounded to ``[-max_error, max_error]`` (J): after a
    roll disturbance one foot lands early, the touchdown energy is wrong and an unbounded dE
    overshoots.
    """
    return saturate(energy_error, max_error) * (r0_length - length) * c


def attitude_force(angle: float, rate: float, k: float, d: float) -> float:
    """Roll or pitch control force, eqs. 3.14 (pitch) and 3.15 (roll): ``F = k phi + d dphi``.

    Parameters
    ----------
    angle, rate : float
        Pitch (or roll) angle (rad) and its rate (rad/s), the heading/body-frame angles of
        ``q[3:5]`` (see :mod:`params.contract`), desired value 0.
    k, d : float
        Gains (N/rad, N s/rad).

    Returns
    -------
    float
        Magnitude F (N). Each stance hip gets ``+sx F_pitch - sy F_roll`` vertically (see
        :func:`stance_hip_force`), which pushes the low side up.
    """
    return k * angle + d * rate


def stance_hip_force(sx: float, sy: float, f_pitch: float, f_roll: float) -> float:
    """Vertical force (N, world z) added at a stance hip with body-frame signs ``(sx, sy)``.

    Positive pitch is nose down (``Ry``), so the front hip (``sx = +1``) is pushed up by
    ``F_pitch``; positive roll is the left side up (``Rx``), so the left hip (``sy = +1``) is
    pushed down by ``F_roll``. On a diagonal pair the two forces are opposite and form a couple.
    """
    return sx * f_pitch - sy * f_roll


def compensation_torques(
    sx: float, sy: float, f_pitch: float, f_roll: float, length: float, width: float
) -> tuple[float, float]:
    """Hip torques cancelling the unwanted moment of the attitude forces, eqs. 3.16-3.17.

    A diagonal pair with vertical forces ``+-F`` at hips ``(+-L/2, +-W/2)`` makes the wanted
    moment about one axis and ``W F`` (pitch force) or ``L F`` (roll force) about the other.
    Each stance leg cancels its half with a joint torque (the joint's reaction on the body is
    minus the torque):

    * HAA: ``M_pitch = sx sy b F_pitch / 2`` (3.16), about the body x axis;
    * HFE: ``M_roll  = sx sy l F_roll / 2`` (3.17), about the body y axis.

    Returns
    -------
    tau_haa, tau_hfe : float
        Torques added to the leg's HAA and HFE actuators (N m).
    """
    s = sx * sy
    return s * width * f_pitch / 2.0, s * length * f_roll / 2.0


def foot_placement(
    velocity: float, velocity_des: float, stance_time: float, k_foot: float, integral: float
) -> float:
    """Foot offset from the virtual hip along one heading axis, eq. 3.1 (and the first terms
    of 3.4-3.5): ``x_f = v T_st / 2 + k_foot (v - v_des) + integral`` (m).

    ``integral`` is ``k_foot_int * integral of (v - v_des) dt`` (m), zero in the thesis's gain
    sets. The thesis's Fig. 3.4 caption has the direction of the speed effect the other way
    round; the equation (foot ahead when too fast, which brakes) is the one implemented.
    """
    return 0.5 * velocity * stance_time + k_foot * (velocity - velocity_des) + integral


def yaw_angle(
    yaw: float, yaw_des: float, yaw_rate: float, stance_time: float, k: float, d: float,
    max_angle: float,
) -> float:
    """Foot rotation angle beta about the virtual hip for yaw control, eq. 3.6 finished (rad).

    ``beta = dyaw T_st / 2 - [k (yaw_des - yaw) - d dyaw]``, bounded to ``+-max_angle``.

    Rotating the touchdown points by ``+beta`` about the virtual hip makes a yaw moment of sign
    ``-beta``, just as a foot placed ahead brakes in eq. 3.1; so the thesis's beta of eq. 3.6
    enters with a minus sign, and ``dyaw T_st / 2`` is the rotational neutral point (the
    analogue of ``v T_st / 2``). The yaw error is wrapped to ``[-pi, pi)``.
    """
    beta = 0.5 * yaw_rate * stance_time - (k * wrap_angle(yaw_des - yaw) - d * yaw_rate)
    return saturate(beta, max_angle)


def placement_offset(
    hip_x: float, hip_y: float, beta: float, dx: float, dy: float, max_offset: float
) -> tuple[float, float]:
    """Foot target relative to the virtual hip in the heading frame, eqs. 3.4-3.5 (m).

    ``(x_f, y_f) = Rz(beta) (hip_x, hip_y) + clip((dx, dy))``: with
    ``D = sqrt(hip_x^2 + hip_y^2) = sqrt(L^2 + W^2) / 2`` and ``beta_0 = atan2(hip_y, hip_x)``
    the first term is the thesis's ``D (cos(beta + beta_0), sin(beta + beta_0))``. (The thesis
    prints ``D = sqrt(W^2/2 + L^2/2)``, which would put the feet sqrt(2) times too far out; the
    half diagonal places them under the hips at beta = 0.) The velocity terms ``(dx, dy)`` of
    eq. 3.1 are bounded in length by ``max_offset``.
    """
    n = sqrt(dx * dx + dy * dy)
    if n > max_offset:
        dx, dy = dx * max_offset / n, dy * max_offset / n
    cb, sb = cos(beta), sin(beta)
    return cb * hip_x - sb * hip_y + dx, sb * hip_x + cb * hip_y + dy


def leg_weight_torques(
    jac_foot: Sequence[float], jac_com: Sequence[float], up_body: Vec3, total_mass: float,
    leg_mass: float, gravity: float,
) -> Vec3:
    """Joint torques that let a stance leg carry its own weight to the ground (N m).

    Added to ``T = J^T F`` of eq. 3.7, which holds for a massless leg. ``up_body`` is the world
    z axis in the body frame (``R^T e_z``); ``jac_foot`` the foot Jacobian and ``jac_com`` that
    of the leg's share of the robot CoM (``sum m_l p_l / M``), both row-major 3x3, hip frame.
    With the ground force ``F + m_leg g e_z`` on the foot, the static balance of the leg gives

    ``tau_g = g (M J_com - m_leg J_foot)^T R^T e_z``,

    so that the leg still exerts ``F`` on the body and the ground, not the hip, carries the leg.
    """
    ux, uy, uz = up_body
    out = []
    for j in range(3):
        out.append(gravity * ((total_mass * jac_com[j] - leg_mass * jac_foot[j]) * ux
                              + (total_mass * jac_com[3 + j] - leg_mass * jac_foot[3 + j]) * uy
                              + (total_mass * jac_com[6 + j] - leg_mass * jac_foot[6 + j]) * uz))
    return (out[0], out[1], out[2])


def swing_pd(q_des: float, q: float, dq: float, kp: float, kd: float, limit: float) -> float:
    """Joint PD of a leg without ground contact, eq. 3.11, torque-limited (N m).

    ``T = kp (q_des - q) + kd (0 - dq)``, clipped to ``+-limit``: the limit stops the knee from
    chattering when a foot drags after lift-off.
    """
    return saturate(kp * (q_des - q) - kd * dq, limit)
