"""The Raibert hopper (thesis §3.1.1) for the planar single leg, as a plain Python core.

Raibert's three parts on a knee leg, with the trot controller's laws (:mod:`reference.laws`)
wherever the thesis has one:

* **speed** by foot placement in flight, eq. 3.1: the foot is put ``v T_st / 2 + k_foot
  (v - v_des)`` ahead of the CoM (the virtual hip, as in :mod:`reference.raibert.core`) and
  ``placement.touchdown_height`` below it, through IK to joint targets for the swing PD 3.11;
  while the CoM rises the foot is held ``swing.clearance`` higher, so that it clears the ground;
* **hopping height** by thrust in stance: a virtual leg spring (3.12-3.13) from the CoM to the
  foot with the touchdown length as rest length, mapped to joint torques by ``T = -J^T F``
  (3.7-3.8, sign as in :mod:`reference.raibert.core`); at the bottom (the CoM stops approaching the
  foot) a constant axial thrust adds the energy (3.18) still missing to reach the apex set
  point (see ``params/hopper.toml`` [hop]) over the rest of the stroke;
* **attitude** (with the plant's pitch joint) by the hip in stance, eq. 3.3:
  ``tau_y = k_p (0 - pitch) - d_p dpitch`` on the body, i.e. ``-tau_y`` at the hip actuator.

Phases, the value of :attr:`Hopper.phase`: 0 flight, 1 compression (touchdown to bottom),
2 thrust (bottom to lift-off). Lift-off: the virtual leg is back at its rest length, or the
foot lost contact (after ``guards.min_stance``). Touchdown: contact, after ``guards.min_flight``.

The apex (highest body CoG height in a flight) is measured every flight; the next CoM apex
target is the set point minus the body-CoM offset seen at that apex plus a bias that integrates
the apex error (``hop.apex_gain`` per hop), which absorbs the losses the energy balance leaves
out (ground damping, the leg's own motion at lift-off).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
from quadcosim.controller.hopper.params import HopperParams
from quadcosim.params.contract_leg2d import HIP, KNEE, N_FEET, N_Q, PITCH, X, Z

from reference import laws
from reference.base import as_floats
from reference.kinematics import chain_fk_jacobian, chain_ik

_log = logging.getLogger(__name__)

FLIGHT, COMPRESSION, THRUST = 0, 1, 2
PHASE_NAMES: tuple[str, ...] = ("flight", "compression", "thrust")
#: length of the command vector: (vx_des (m/s), apex_des (m))
N_COMMAND = 2


def attitude_torque(pitch: float, rate: float, k: float, d: float) -> float:
    """Torque on the body about y for attitude, eq. 3.3: ``tau_y = k (0 - pitch) - d dpitch``
    (N m), desired pitch 0; the hip actuator applies ``-tau_y`` (its reaction acts on the
    body)."""
    return -k * pitch - d * rate


def thrust_force(energy_missing: float, stroke: float, limit: float) -> float:
    """Constant axial thrust (N) that adds ``energy_missing`` (J) over ``stroke`` (m), bounded
    to ``+-limit``; 0 without a stroke (the leg did not compress)."""
    if stroke <= laws.MIN_SPRING_LENGTH:
        return 0.0
    return laws.saturate(energy_missing / stroke, limit)


class Kinematics:
    """One sample's kinematics in plain floats (:meth:`Hopper.kinematics`).

    Attributes
    ----------
    com, v_com : tuple of float
        Whole-leg CoM (m) and its velocity (m/s), world (x, z).
    foot : tuple of float
        Foot point, world (x, z) (m).
    jac : tuple of float
        Row-major 2x2 ``d (u, w) / d (hip, knee)`` of the foot in the body frame (u forward,
        w up) (m/rad).
    cos_p, sin_p : float
        Cosine and sine of the pitch.
    """

    __slots__ = ("com", "cos_p", "foot", "jac", "sin_p", "v_com")

    def __init__(self, com, v_com, foot, jac, cos_p, sin_p) -> None:
        self.com, self.v_com, self.foot = com, v_com, foot
        self.jac = jac
        self.cos_p, self.sin_p = cos_p, sin_p


def vmc_torques(k: Kinematics, fx: float, fz: float) -> tuple[float, float]:
    """Hip and knee torques (N m) with which a massless leg exerts the force ``(fx, fz)`` (N,
    world) on the body, eq. 3.7: ``T = -J^T R^T F`` (the thesis writes the force on the ground,
    ``T = J^T F``)."""
    bx = k.cos_p * fx - k.sin_p * fz  # body frame
    bz = k.sin_p * fx + k.cos_p * fz
    j = k.jac
    return -(j[0] * bx + j[2] * bz), -(j[1] * bx + j[3] * bz)


class Hopper:
    """Sampled Raibert hopper for the planar leg; call :meth:`reset`, then :meth:`step`.

    Parameters
    ----------
    params : HopperParams
        From :func:`controller.hopper.params.load_hopper`.

    Attributes
    ----------
    phase : int
        0 flight, 1 compression, 2 thrust.
    stance_time : float
        Current estimate of the stance duration T_st (s), §3.2.3.
    apex : float
        Body CoG height at the apex of the last flight that began with a lift-off (m); 0
        before the first.
    thrust : float
        Axial thrust of the current stance (N), 0 outside the thrust phase.
    """

    def __init__(self, params: HopperParams) -> None:
        self.params = params
        rb = params.robot
        self._mass = rb.total_mass
        self._gravity = rb.gravity
        self._foot_chain = rb.foot_chain
        self._com_chain = rb.com_chain
        self._ready = False

    # --- public ---------------------------------------------------------------------------

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray) -> None:
        """Start in flight at time ``t0`` (s) from state ``q``, ``dq`` (shape (5,) each, layout
        of :mod:`params.contract_leg2d`); a foot on the ground starts the stance at once."""
        qv, dv = as_floats(q, N_Q, "q"), as_floats(dq, N_Q, "dq")
        k = self.kinematics(qv, dv)
        self._t_prev = self._t_event = float(t0)
        self.phase = FLIGHT
        self.stance_time = self.params.stance.t_initial
        self.apex = 0.0
        self.thrust = 0.0
        self._bias = 0.0
        self._integral = 0.0
        self._offset = qv[Z] - k.com[1]  # body CoG above the CoM, until an apex is measured
        self._z_max = qv[Z]
        self._r0 = 0.0
        self._apex_com: float | None = None  # CoM height at this flight's apex, once passed
        self._after_liftoff = False  # the flight began with a lift-off (not at reset)
        self._ready = True

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, contact: Sequence[bool],
             command: Sequence[float]) -> np.ndarray:
        """Hip and knee torques for one sample.

        Parameters
        ----------
        t : float
            Sample time (s), not decreasing.
        q, dq : ndarray, shape (5,)
            Sampled plant state (x, z, pitch, hip, knee) and its rates (m, rad, m/s, rad/s).
        contact : sequence of bool, shape (1,)
            Foot contact.
        command : sequence of float, shape (2,)
            ``(vx_des, apex_des)``: desired forward CoM speed (m/s) and body CoG apex height
            above the ground (m).

        Returns
        -------
        ndarray, shape (2,)
            Torques (hip, knee) (N m), bounded by ``limits.torque``.
        """
        if not self._ready:
            raise RuntimeError("Hopper.step() before reset()")
        t = float(t)
        if not t >= self._t_prev:
            raise RuntimeError(f"step(t={t!r}) after t={self._t_prev!r}: time must not decrease")
        dt, self._t_prev = t - self._t_prev, t
        qv, dv = as_floats(q, N_Q, "q"), as_floats(dq, N_Q, "dq")
        on_ground = bool(as_floats(contact, N_FEET, "contact")[0])
        vx_des, apex_des = as_floats(command, N_COMMAND, "command")
        k = self.kinematics(qv, dv)
        p = self.params
        g = p.gains
        if g.k_foot_int > 0.0:
            self._integral = laws.saturate(
                self._integral + g.k_foot_int * (k.v_com[0] - vx_des) * dt,
                p.placement.max_integral)

        # --- transitions, at most one per sample ------------------------------------------
        r = (k.com[0] - k.foot[0], k.com[1] - k.foot[1])
        length = math.hypot(*r)
        if self.phase == FLIGHT:
            self._z_max = max(self._z_max, qv[Z])
            if self._apex_com is None and k.v_com[1] <= 0.0:
                self._apex_com = k.com[1]  # the CoM's apex of this flight
            if on_ground and t - self._t_event >= p.guards.min_flight:
                self._touchdown(t, length, apex_des)
        else:
            lost = not on_ground and t - self._t_event >= p.guards.min_stance
            if self.phase == COMPRESSION and r[0] * k.v_com[0] + r[1] * k.v_com[1] >= 0.0:
                self._bottom(k, length, vx_des, apex_des)
            elif lost or (self.phase == THRUST and length >= self._r0):
                self._liftoff(t, qv)

        # --- torques ------------------------------------------------------------------------
        if self.phase == FLIGHT:
            tau = self._swing(k, qv, dv, vx_des)
        else:
            tau = self._stance(k, r, length, qv[PITCH], dv[PITCH])
        tmax = p.limits.torque
        return np.array([laws.saturate(x, tmax) for x in tau])

    @property
    def phase_name(self) -> str:
        """Name of the current phase."""
        return PHASE_NAMES[self.phase]

    @property
    def apex_bias(self) -> float:
        """The integrated apex correction added to the CoM apex target (m)."""
        return self._bias

    # --- internals ------------------------------------------------------------------------

    def kinematics(self, q: Sequence[float], dq: Sequence[float]) -> Kinematics:
        """CoM, its velocity and the foot (world) and the foot Jacobian (body frame) at a state.

        ``q``, ``dq``: shape (5,), layout of :mod:`params.contract_leg2d`. The CoM comes from the
        controller's copy of the masses (:attr:`controller.hopper.params.Robot.com_chain`).
        """
        qv, dv = as_floats(q, N_Q, "q"), as_floats(dq, N_Q, "dq")
        cp, sp = math.cos(qv[PITCH]), math.sin(qv[PITCH])
        b, c, db, dc = qv[HIP], qv[KNEE], dv[HIP], dv[KNEE]
        pf, jf = chain_fk_jacobian(0.0, b, c, *self._foot_chain)
        pc, jc = chain_fk_jacobian(0.0, b, c, *self._com_chain)
        # body frame (u, w) -> world (x, z): rotation about +y by the pitch
        foot = (qv[X] + cp * pf[0] + sp * pf[2], qv[Z] - sp * pf[0] + cp * pf[2])
        ox, oz = cp * pc[0] + sp * pc[2], -sp * pc[0] + cp * pc[2]
        du, dw = jc[1] * db + jc[2] * dc, jc[7] * db + jc[8] * dc
        wp = dv[PITCH]
        v_com = (dv[X] + wp * oz + cp * du + sp * dw, dv[Z] - wp * ox - sp * du + cp * dw)
        return Kinematics((qv[X] + ox, qv[Z] + oz), v_com, foot, (jf[1], jf[2], jf[7], jf[8]),
                          cp, sp)

    def _touchdown(self, t: float, length: float, apex_des: float) -> None:
        """End of a flight: measure its apex, update the bias, store |r0| (3.12)."""
        h = self.params.hop
        if self._apex_com is not None:
            self._offset = self._z_max - self._apex_com
        if self._after_liftoff:
            self.apex = self._z_max
            self._bias = laws.saturate(self._bias + h.apex_gain * (apex_des - self.apex),
                                       h.max_bias)
        self._r0 = length
        self._t_event = t
        self._transition(COMPRESSION, t)

    def _bottom(self, k: Kinematics, length: float, vx_des: float, apex_des: float) -> None:
        """Bottom of the stance: the thrust that supplies the energy missing to the apex."""
        m, g = self._mass, self._gravity
        stroke = self._r0 - length
        z_target = apex_des - self._offset + self._bias  # CoM apex target (m)
        v2 = k.v_com[0] * k.v_com[0] + k.v_com[1] * k.v_com[1]
        missing = (m * g * (z_target - k.com[1]) + 0.5 * m * (vx_des * vx_des - v2)
                   - 0.5 * self.params.virtual_leg.stiffness * stroke * stroke)
        self.thrust = thrust_force(missing, stroke, self.params.hop.max_thrust)
        self._transition(THRUST, self._t_prev)  # the current sample's time

    def _liftoff(self, t: float, qv: list[float]) -> None:
        """End of a stance: measure T_st (§3.2.3), start watching for the apex."""
        s = self.params.stance
        self.stance_time = laws.measure_stance_time(self.stance_time, t - self._t_event,
                                                    s.filter, s.t_min, s.t_max)
        self.thrust = 0.0
        self._t_event = t
        self._z_max = qv[Z]
        self._apex_com = None
        self._after_liftoff = True
        self._transition(FLIGHT, t)

    def _transition(self, phase: int, t: float) -> None:
        if _log.isEnabledFor(logging.DEBUG):
            _log.debug("t=%.4f s: %s -> %s (T_st %.4f s, thrust %.1f N)", t,
                       PHASE_NAMES[self.phase], PHASE_NAMES[phase], self.stance_time,
                       self.thrust)
        self.phase = phase

    def _stance(self, k: Kinematics, r: tuple[float, float], length: float, pitch: float,
                rate: float) -> tuple[float, float]:
        """Virtual leg (3.12-3.13) plus thrust along r, by VMC (3.7); attitude (3.3) at the
        hip."""
        p = self.params
        if length < laws.MIN_SPRING_LENGTH:
            return (0.0, 0.0)
        axial = p.virtual_leg.stiffness * (self._r0 - length)  # eq. 3.12
        if self.phase == THRUST:
            axial += self.thrust
        s = max(0.0, axial) / length  # push only; eq. 3.13 along r
        hip, knee = vmc_torques(k, s * r[0], s * r[1])
        return hip - attitude_torque(pitch, rate, p.gains.k_pitch, p.gains.d_pitch), knee

    def _swing(self, k: Kinematics, qv: list[float], dv: list[float],
               vx_des: float) -> tuple[float, float]:
        """Foot placement (3.1) through IK, swing PD (3.11)."""
        p = self.params
        rising = self._apex_com is None
        x_f = laws.saturate(
            laws.foot_placement(k.v_com[0], vx_des, self.stance_time, p.gains.k_foot,
                                self._integral), p.placement.max_offset)
        h = p.placement.touchdown_height - (p.swing.clearance if rising else 0.0)
        # target relative to the body CoG, world then body frame (inverse pitch rotation)
        wx, wz = k.com[0] + x_f - qv[X], k.com[1] - h - qv[Z]
        u, w = k.cos_p * wx - k.sin_p * wz, k.sin_p * wx + k.cos_p * wz
        _, b, c, _ = chain_ik(u, 0.0, w, *self._foot_chain)
        sw = p.swing
        return tuple(laws.swing_pd(target, qv[j], dv[j], sw.kp[i], sw.kd[i], sw.torque_limit)
                     for i, (target, j) in enumerate(((b, HIP), (c, KNEE))))


__all__ = ["COMPRESSION", "FLIGHT", "N_COMMAND", "PHASE_NAMES", "THRUST", "Hopper", "Kinematics",
           "attitude_torque", "thrust_force", "vmc_torques"]
