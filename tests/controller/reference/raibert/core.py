"""The sampled Raibert trot controller of thesis chapter 3, as a plain Python core.

Phases (Fig. 3.7), the value of :attr:`RaibertController.phase`:

====  ==============  ======================  =========================================
 id    name            legs FL, RR             legs FR, RL
====  ==============  ======================  =========================================
 0     stanceFLRR      stance (VMC, 3.7)       retract (swing PD 3.11 to a fixed target)
 1     flightFLRR      retract                 prepare (swing PD to the foot placement)
 2     stanceFRRL      retract                 stance
 3     flightFRRL      prepare                 retract
====  ==============  ======================  =========================================

"flightFLRR" is the flight that follows stanceFLRR. Transitions 0->1 and 2->3 take guard 3.9
on the stance pair, 1->2 and 3->0 guard 3.10 on the preparing pair, as soon as it holds and at
most one transition per sample; the torques of that sample already belong to the new phase.

Per sample, with the whole robot's CoM as the virtual hip (see below):

* stance pair: virtual-leg spring 3.12-3.13 from the CoM to the midpoint of the two feet
  (push only), each leg carrying half its thrust (along its own foot-to-hip line with yaw
  control, in parallel without, see :func:`reference.laws.leg_thrust`), plus half the
  energy-shaping force 3.18-3.19 (vertical, while the leg extends), plus the attitude forces
  3.14-3.15 (vertical, opposite on the two hips); mapped to joint torques by ``T = J^T F``
  (3.7-3.8) with the compensating hip torques 3.16-3.17 added, and the torques with which each
  stance leg carries its own weight (:func:`reference.laws.leg_weight_torques`);
* preparing pair: foot targets 3.1/3.4-3.5 (yaw 3.6) relative to the CoM in the heading frame,
  at the same world height below the CoM for both feet (Fig. 3.8), through IK to joint targets
  for the swing PD 3.11;
* retracting pair: swing PD 3.11 to the fixed hip-frame target ``swing.retract_foot``.

Virtual hip: the thesis takes the main body's CoG. Here the legs are 53 % of the mass and the
whole robot's CoM sits about 1 cm ahead of and 6 cm below the body CoG in the nominal stand;
a leg force along the CoM-foot line makes no moment about the CoM, so the CoM is the point the
spring-mass model of Raibert describes. The CoM and its velocity are computed every sample from
q and dq (:attr:`controller.params.Robot.com_chain`).

Force sign: ``F`` is the force a leg exerts on the body at its hip (equal to the ground reaction
on the foot for a massless leg), so the joint torques are ``T = -J^T R^T F`` with ``J`` of the
foot in the hip frame; the thesis's ``T = J^T F`` (3.7) writes the force the foot exerts on the
ground.

Departures from the laws as printed are switchable in ``[extensions]`` of the parameter file
(evidence there): stance legs carry their own weight (3.7 assumes massless legs); the spring's
rest length of 3.12 is at least the planned touchdown length; the integral term of the foot
placement acts on the forward axis only; guard 3.9's lost-contact condition needs both stance
feet to have lost contact.

Beyond the thesis's flat floor, switchable in ``[terrain]`` (all off by default): the local
terrain is the plane through the feet's last touchdown points (:mod:`reference.terrain`);
``contact_heights`` puts the touchdown targets and the energy's height on it (plus the climb
energy of the next step), ``attitude`` regulates roll and pitch relative to it, and
``friction_cone`` keeps each stance leg's force inside the cone of ``terrain.mu``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from quadcosim.controller.params import RaibertParams
from quadcosim.params import ParameterError
from quadcosim.params.contract import JOINTS, LEG_SIGNS, N_LEGS, joint_index

from reference import laws
from reference import terrain as ter
from reference.base import as_contact, as_floats, as_state
from reference.kinematics import (
    chain_ik,
    rotate_back,
)
from reference.raibert.phases import (
    N_PHASES,
    PHASE_NAMES,
    PREPARE,
    RETRACT,
    ROLES,
    STANCE,
    STANCE_FLRR,
    stance_pair,
)
from reference.raibert.sample import Q_HAA, Kin, sample_kinematics

_log = logging.getLogger(__name__)

#: guess of the time from one touchdown to the next (s) until one is measured (the trot's is
#: ~0.31 s); used for the climb energy of ``terrain.contact_heights``
STEP_PERIOD_INITIAL = 0.3

#: index into q of each leg's knee (KFE)
_Q_KFE: tuple[int, ...] = tuple(joint_index(i, JOINTS.index("KFE")) for i in range(N_LEGS))


class RaibertController:
    """Sampled Raibert trot controller (thesis ch. 3); call :meth:`reset`, then :meth:`step`.

    Parameters
    ----------
    params : RaibertParams
        From :func:`controller.params.load_raibert`; the gain set is ``params.active_gains``.

    Attributes
    ----------
    phase : int
        Discrete state, see the module docstring (0 stanceFLRR, 1 flightFLRR, 2 stanceFRRL,
        3 flightFRRL).
    stance_time : float
        Current estimate of the stance duration T_st (s), §3.2.3.
    energy_error : float
        Bounded energy error ``dE`` of eq. 3.19 for the current stance (J).
    """

    # discrete and sampled state (set by _clear_state and reset)
    _virtual_force: tuple[float, float, float]
    _leg_forces: list[tuple[float, float, float]]
    _joint_targets: list[tuple[float, float, float]]
    _ik_clamped: list[bool]
    _touched: list[bool]
    _com: tuple[float, float, float]
    _v_com: tuple[float, float, float]
    _beta: float
    _r0: float
    _e_touchdown: float
    _t_touchdown: float
    _measure_stance: bool
    _contact_points: list[tuple[float, float, float]]
    _had_contact: list[bool]
    _plane: tuple[float, float, float]
    _climb_energy: float
    _step_period: float

    def __init__(self, params: RaibertParams) -> None:
        self.params = params
        rb = params.robot
        self._foot_chain = rb.foot_chain
        self._com_chain = rb.com_chain
        self._hips = rb.hip_offsets
        self._mass = rb.total_mass
        self._leg_mass = rb.leg_mass
        self._carry_leg_weight = params.extensions.carry_leg_weight
        self._lateral_integral = params.extensions.lateral_integral
        self._rest_length_floor = params.extensions.rest_length_floor
        tp = params.terrain
        self._terrain_on = tp.any
        self._contact_heights, self._terrain_attitude = tp.contact_heights, tp.attitude
        self._friction_cone, self._mu = tp.friction_cone, tp.mu
        self._carried_weight = (rb.leg_mass * rb.gravity
                                if params.extensions.carry_leg_weight else 0.0)
        self._gravity = rb.gravity
        self._width = rb.body_width
        self._length = rb.body_length
        # sum of the hip offsets' share of the CoM (zero for the symmetric robot)
        share = rb.leg_mass / rb.total_mass
        self._hip_com = tuple(share * sum(h[k] for h in self._hips) for k in range(3))

        g = params.active_gains
        self._k_pitch, self._d_pitch = g.k_pitch, g.d_pitch
        self._k_roll, self._d_roll = g.k_roll, g.d_roll
        self._k_foot, self._k_foot_int = g.k_foot, g.k_foot_int

        a, b, c, clamped = chain_ik(*params.swing.retract_foot, *self._foot_chain)
        if clamped:
            raise ParameterError(
                f"swing.retract_foot = {list(params.swing.retract_foot)} m is outside the leg's "
                "workspace"
            )
        self._q_retract = (a, b, c)
        self._ready = False
        self.phase = STANCE_FLRR
        self.stance_time = params.stance.t_initial
        self.energy_error = 0.0
        self._clear_state()

    def __reduce__(self) -> tuple:
        """Copy/pickle support (FMU state snapshots) that also holds when this module is
        compiled with mypyc (:mod:`cosim.export.builder`), whose classes are built by
        ``__init__``."""
        return (RaibertController, (self.params,), self.__getstate__())

    # --- public ---------------------------------------------------------------------------

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray, *, phase: int = STANCE_FLRR) -> None:
        """Start the controller at time ``t0`` (s) in ``phase`` (default stanceFLRR).

        Parameters
        ----------
        t0 : float
            Start time (s).
        q, dq : ndarray, shape (18,)
            Generalized coordinates and velocities (contract layout, :mod:`params.contract`).
        phase : int
            Initial discrete state. Starting in a stance phase takes the current CoM-foot
            distance as the spring's rest length |r0| and the current energy as the touchdown
            energy; that first stance is not used to measure T_st (it did not start with a
            touchdown).
        """
        if phase not in range(N_PHASES):
            raise ValueError(f"phase = {phase!r}: expected one of 0..{N_PHASES - 1}")
        qv, dv = as_state(q, dq)
        self._t_prev = float(t0)
        self.phase = phase
        self.stance_time = self.params.stance.t_initial
        self._integral = [0.0, 0.0]
        self._energy_ref: float | None = None
        self._clear_state()
        k = self._kinematics(qv, dv)
        # before any contact: the thesis's floor under each foot (reference.terrain)
        self._contact_points = [(x, y, 0.0) for x, y, _ in
                                (self._foot_world(k, i) for i in range(N_LEGS))]
        self._plane = ter.FLOOR
        self._had_contact = [False] * N_LEGS
        if phase % 2 == 0:
            self._begin_stance(float(t0), k, [False] * N_LEGS, measured=False)
        self._ready = True

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        contact: Sequence[bool],
        command: Sequence[float],
    ) -> np.ndarray:
        """Joint torques for one sample.

        Parameters
        ----------
        t : float
            Sample time (s), not decreasing.
        q, dq : ndarray, shape (18,)
            Sampled plant state (m, rad, m/s, rad/s; ``dq[3:6]`` are Euler-angle rates).
        contact : sequence of bool, shape (4,)
            Ground contact of FL, FR, RL, RR.
        command : sequence of float, shape (3,)
            ``(vx_des, vy_des, yaw_des)``: desired CoM velocity in the heading frame (world
            rotated by the yaw) (m/s) and desired yaw (rad).

        Returns
        -------
        ndarray, shape (12,)
            Joint torques (N m), joint order of ``q[6:18]``, bounded by ``limits.torque``.
        """
        if not self._ready:
            raise RuntimeError("RaibertController.step() before reset()")
        t = float(t)
        if not t >= self._t_prev:
            raise RuntimeError(f"step(t={t!r}) after t={self._t_prev!r}: time must not decrease")
        dt = t - self._t_prev
        self._t_prev = t
        qv, dv = as_state(q, dq)
        cv = as_contact(contact)
        vx_des, vy_des, yaw_des = as_floats(command, 3, "command")
        k = self._kinematics(qv, dv)
        p = self.params
        if self._terrain_on:
            self._update_terrain(k, cv)

        # heading-frame CoM velocity and the integral term of the foot placement
        cy, sy = k.cos_yaw, k.sin_yaw
        vhx = cy * k.v_com[0] + sy * k.v_com[1]
        vhy = -sy * k.v_com[0] + cy * k.v_com[1]
        if self._k_foot_int > 0.0:
            lim = p.placement.max_integral
            self._integral[0] = laws.saturate(
                self._integral[0] + self._k_foot_int * (vhx - vx_des) * dt, lim)
            if self._lateral_integral:
                self._integral[1] = laws.saturate(
                    self._integral[1] + self._k_foot_int * (vhy - vy_des) * dt, lim)

        e_ref_apex = self._mass * (
            self._gravity * (p.placement.touchdown_height + p.energy.hop_height)
            + 0.5 * (vx_des * vx_des + vy_des * vy_des)
        )

        # --- guards 3.9 / 3.10, at most one transition per sample -------------------------
        phase = self.phase
        pair = stance_pair(phase)
        forces = None
        if phase % 2 == 0:
            for i in pair:
                self._touched[i] = self._touched[i] or cv[i]
            forces = self._stance_forces(k, pair, e_ref_apex)
            if laws.guard_liftoff(
                [qv[_Q_KFE[i]] for i in pair], forces[1],
                [self._touched[i] for i in pair], [cv[i] for i in pair],
                p.guards.knee_liftoff, t - self._t_touchdown, p.guards.min_stance,
                p.extensions.liftoff_all_feet_lost,
            ):
                self._end_stance(t)
                forces = None
        elif laws.guard_touchdown(
            [qv[_Q_KFE[i]] for i in pair], [cv[i] for i in pair], p.guards.knee_touchdown
        ):
            self._transition((phase + 1) % N_PHASES, t)
            self._begin_stance(t, k, cv, measured=True)
            forces = self._stance_forces(k, pair, e_ref_apex)

        # --- torques ------------------------------------------------------------------------
        roles = ROLES[self.phase]
        tau = [0.0] * (3 * N_LEGS)
        leg_forces = [(0.0, 0.0, 0.0)] * N_LEGS
        if forces is None:
            self._virtual_force = (0.0, 0.0, 0.0)
        else:
            self._virtual_force = forces[0]
            self._stance_torques(k, forces[2], tau, leg_forces)
        self._leg_forces = leg_forces

        beta = dx = dy = 0.0
        if PREPARE in roles:
            if p.yaw.enabled:
                beta = laws.yaw_angle(qv[5], yaw_des, dv[5], self.stance_time, p.yaw.k, p.yaw.d,
                                      p.yaw.max_angle)
            dx = laws.foot_placement(vhx, vx_des, self.stance_time, self._k_foot,
                                     self._integral[0])
            dy = laws.foot_placement(vhy, vy_des, self.stance_time, self._k_foot,
                                     self._integral[1])
            self._beta = beta
        kp, kd, limit = p.swing.kp, p.swing.kd, p.swing.torque_limit
        for i in range(N_LEGS):
            role = roles[i]
            if role == STANCE:
                continue
            if role == RETRACT:
                target = self._q_retract
                self._ik_clamped[i] = False
            else:
                target = self._prepare_target(k, i, beta, dx, dy)
            self._joint_targets[i] = target
            j0 = Q_HAA[i]
            for j in range(3):
                tau[3 * i + j] = laws.swing_pd(target[j], qv[j0 + j], dv[j0 + j], kp[j], kd[j],
                                               limit)

        tmax = p.limits.torque
        return np.array([laws.saturate(x, tmax) for x in tau])

    @property
    def phase_name(self) -> str:
        """Name of the current phase (Fig. 3.7)."""
        return PHASE_NAMES[self.phase]

    @property
    def virtual_force(self) -> np.ndarray:
        """Virtual-leg force on the CoM, eqs. 3.13 + 3.19, world frame, shape (3,) (N).

        The sum of the stance legs' shares (push only); zero in flight.
        """
        return np.array(self._virtual_force)

    @property
    def leg_forces(self) -> np.ndarray:
        """Force each leg is commanded to exert on the body, world frame, shape (4, 3) (N).

        Stance legs: their share of :attr:`virtual_force` plus the vertical attitude force
        3.14-3.15; others zero.
        """
        return np.array(self._leg_forces)

    @property
    def joint_targets(self) -> np.ndarray:
        """Swing-PD joint targets of the last sample, shape (4, 3) (rad); NaN for stance legs."""
        out = np.array(self._joint_targets, dtype=float)
        for i, role in enumerate(ROLES[self.phase]):
            if role == STANCE:
                out[i] = np.nan
        return out

    @property
    def ik_clamped(self) -> np.ndarray:
        """Whether the last foot target of each leg was outside the workspace, shape (4,)."""
        return np.array(self._ik_clamped, dtype=bool)

    @property
    def com(self) -> np.ndarray:
        """Whole-robot CoM (the virtual hip) at the last sample, world frame, shape (3,) (m)."""
        return np.array(self._com)

    @property
    def com_velocity(self) -> np.ndarray:
        """Velocity of the whole-robot CoM at the last sample, world frame, shape (3,) (m/s)."""
        return np.array(self._v_com)

    @property
    def yaw_correction(self) -> float:
        """Foot rotation angle beta of eq. 3.6 at the last preparing sample (rad)."""
        return self._beta

    # --- internals ------------------------------------------------------------------------

    def _clear_state(self) -> None:
        self._virtual_force = (0.0, 0.0, 0.0)
        self._leg_forces = [(0.0, 0.0, 0.0)] * N_LEGS
        self._joint_targets = [self._q_retract] * N_LEGS
        self._ik_clamped = [False] * N_LEGS
        self._touched = [False] * N_LEGS
        self._com = self._v_com = (0.0, 0.0, 0.0)
        self._beta = 0.0
        self._r0 = 0.0
        self._e_touchdown = 0.0
        self._t_touchdown = 0.0
        self._climb_energy = 0.0
        self._step_period = STEP_PERIOD_INITIAL
        self._measure_stance = False

    def _kinematics(self, qv: list[float], dv: list[float]) -> Kin:
        """Everything the laws need from one sample of q, dq (:mod:`reference.raibert.sample`)."""
        k = sample_kinematics(qv, dv, self._foot_chain, self._com_chain, self._hip_com)
        self._com, self._v_com = k.com, k.v_com
        return k

    def _update_terrain(self, k: Kin, contact: list[bool]) -> None:
        """Contact point of every foot that has just touched down (not through the stance: a
        loaded foot sinks by up to ~5 mm and would tilt the plane against the older points, at
        1 m/s by 0.004 rad, enough to lose the trot), and the plane through all four."""
        new = ter.new_touchdowns(self._had_contact, contact)
        for i in new:
            self._contact_points[i] = self._foot_world(k, i)
        if new:
            self._plane = ter.fit_plane(self._contact_points)

    def _ground_height(self, x: float, y: float) -> float:
        """Height of the ground the energy and the touchdowns refer to: the local terrain with
        ``terrain.contact_heights``, else the thesis's floor z = 0."""
        return ter.height(self._plane, x, y) if self._contact_heights else 0.0

    def _foot_world(self, k: Kin, i: int) -> tuple[float, float, float]:
        h, f, r, q = self._hips[i], k.feet[i], k.rot, k.q
        x, y, z = h[0] + f[0], h[1] + f[1], h[2] + f[2]
        return (q[0] + r[0] * x + r[1] * y + r[2] * z,
                q[1] + r[3] * x + r[4] * y + r[5] * z,
                q[2] + r[6] * x + r[7] * y + r[8] * z)  # fmt: skip

    def _spring(self, k: Kin, pair: tuple[int, ...]) -> tuple[float, float, float]:
        """``r`` = virtual hip (CoM) - virtual foot (midpoint of the pair's feet), world (m)."""
        n = len(pair)
        fx = fy = fz = 0.0
        for i in pair:
            x, y, z = self._foot_world(k, i)
            fx += x
            fy += y
            fz += z
        return (k.com[0] - fx / n, k.com[1] - fy / n, k.com[2] - fz / n)

    def _begin_stance(self, t: float, k: Kin, contact: list[bool], measured: bool) -> None:
        """Touchdown: store |r0| (3.12), the touchdown energy (3.18) and the start time."""
        pair = stance_pair(self.phase)
        r = self._spring(k, pair)
        self._r0 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) ** 0.5
        if measured and self._rest_length_floor:
            # a touchdown below the planned height must not shorten the spring (see params)
            self._r0 = max(self._r0, self.params.placement.touchdown_height)
        com = k.com
        self._e_touchdown = laws.energy(self._mass, self._gravity,
                                        com[2] - self._ground_height(com[0], com[1]), k.v_com)
        if self._energy_ref is None and self.params.energy.reference == "first_touchdown":
            self._energy_ref = self._e_touchdown  # thesis: the first calculation is the reference
        if measured and self._measure_stance:  # two touchdowns in a row: one step
            self._step_period = min(max(t - self._t_touchdown, 0.5 * STEP_PERIOD_INITIAL),
                                    4.0 * STEP_PERIOD_INITIAL)
        self._climb_energy = (ter.climb_energy(self._plane, com, k.v_com, self._step_period,
                                               self._mass * self._gravity)
                              if self._contact_heights else 0.0)
        self._t_touchdown = t
        self._measure_stance = measured
        self._touched = [contact[i] if i in pair else False for i in range(N_LEGS)]

    def _end_stance(self, t: float) -> None:
        """Lift-off: measure the stance duration (§3.2.3) and enter the flight phase."""
        if self._measure_stance:
            s = self.params.stance
            self.stance_time = laws.measure_stance_time(
                self.stance_time, t - self._t_touchdown, s.filter, s.t_min, s.t_max)
        self._transition(self.phase + 1, t)

    def _transition(self, phase: int, t: float) -> None:
        if _log.isEnabledFor(logging.DEBUG):
            _log.debug("t=%.4f s: %s -> %s (T_st %.4f s)", t, PHASE_NAMES[self.phase],
                       PHASE_NAMES[phase], self.stance_time)
        self.phase = phase

    def _stance_forces(
        self, k: Kin, pair: tuple[int, ...], e_ref_apex: float
    ) -> tuple[tuple[float, float, float], float, list[tuple[float, float, float]]]:
        """Virtual-leg (3.12-3.13) and energy (3.18-3.19) forces of the stance pair.

        Returns
        -------
        total : tuple of float
            Sum of the legs' shares, world frame (N); equals eq. 3.13 plus ``F_E e_z`` when the
            feet are where eqs. 3.4-3.5 put them without yaw correction.
        force_z : float
            Signed vertical virtual-leg force ``(3.13)_z + F_E`` tested by guard 3.9 (N).
        shares : list of tuple of float
            Per stance leg (order of ``pair``), the force on the body, world frame (N).
        """
        p = self.params
        r = self._spring(k, pair)
        f, length = laws.virtual_leg_force(r, self._r0, p.virtual_leg.stiffness)
        e_ref = self._energy_ref if self._energy_ref is not None else e_ref_apex
        # plus the potential energy the next step must gain on rising terrain (0 on level)
        bound = p.energy.max_error + abs(self._climb_energy)
        self.energy_error = laws.saturate(e_ref - self._e_touchdown, p.energy.max_error) + \
            self._climb_energy
        f_e = 0.0
        if p.energy.mode == "stance" or (
            length > laws.MIN_SPRING_LENGTH
            and r[0] * k.v_com[0] + r[1] * k.v_com[1] + r[2] * k.v_com[2] > 0.0
        ):
            f_e = laws.energy_force(self.energy_error, bound, self._r0, length,
                                    p.energy.c)
        force_z = f[2] + f_e
        n = len(pair)
        # each leg: 1/n of the axial thrust (push only); along its own line with yaw control,
        # along r without (see laws.leg_thrust)
        thrust = max(0.0, p.virtual_leg.stiffness * (self._r0 - length)) / n
        cy, sy, com = k.cos_yaw, k.sin_yaw, k.com
        shares = []
        tx = ty = tz = 0.0
        for i in pair:
            if p.yaw.enabled:
                h = self._hips[i]
                foot = self._foot_world(k, i)
                line = (com[0] + cy * h[0] - sy * h[1] - foot[0],
                        com[1] + sy * h[0] + cy * h[1] - foot[1],
                        com[2] - foot[2])  # fmt: skip
            else:
                line = r
            fx, fy, fz = laws.leg_thrust(line, thrust)
            fz += f_e / n
            shares.append((fx, fy, fz))
            tx, ty, tz = tx + fx, ty + fy, tz + fz
        return (tx, ty, tz), force_z, shares

    def _stance_torques(
        self,
        k: Kin,
        shares: list[tuple[float, float, float]],
        tau: list[float],
        leg_forces: list[tuple[float, float, float]],
    ) -> None:
        """VMC (3.7) for the stance pair, with attitude forces (3.14-3.15) and 3.16-3.17."""
        q, dq, r = k.q, k.dq, k.rot
        roll_ref = pitch_ref = 0.0
        if self._terrain_attitude:  # body parallel to the local terrain
            roll_ref, pitch_ref = ter.attitude(self._plane, k.cos_yaw, k.sin_yaw)
        f_pitch = laws.attitude_force(q[4] - pitch_ref, dq[4], self._k_pitch, self._d_pitch)
        f_roll = laws.attitude_force(q[3] - roll_ref, dq[3], self._k_roll, self._d_roll)
        n = ter.normal(self._plane) if self._friction_cone else (0.0, 0.0, 1.0)
        for i, share in zip(stance_pair(self.phase), shares, strict=True):
            sx, sy = LEG_SIGNS[i]
            fw = (share[0], share[1], share[2] + laws.stance_hip_force(sx, sy, f_pitch, f_roll))
            if self._friction_cone:  # the foot also bears its leg's weight if carried
                fw = ter.inside_cone(fw, n, self._mu, self._carried_weight)
            leg_forces[i] = fw
            # body frame force, then tau = -J^T F_body
            bx, by, bz = rotate_back(r, fw[0], fw[1], fw[2])
            jac = k.jacs[i]
            t_haa, t_hfe = laws.compensation_torques(sx, sy, f_pitch, f_roll, self._length,
                                                     self._width)
            j0 = 3 * i
            tau[j0] = -(jac[0] * bx + jac[3] * by + jac[6] * bz) + t_haa
            tau[j0 + 1] = -(jac[1] * bx + jac[4] * by + jac[7] * bz) + t_hfe
            tau[j0 + 2] = -(jac[2] * bx + jac[5] * by + jac[8] * bz)
            if self._carry_leg_weight:
                g = laws.leg_weight_torques(jac, k.com_jacs[i], (r[6], r[7], r[8]), self._mass,
                                            self._leg_mass, self._gravity)
                tau[j0] += g[0]
                tau[j0 + 1] += g[1]
                tau[j0 + 2] += g[2]

    def _prepare_target(self, k: Kin, i: int, beta: float, dx: float,
                        dy: float) -> tuple[float, float, float]:  # fmt: skip
        """Joint targets putting foot ``i`` at its touchdown point (3.4-3.5, Fig. 3.8)."""
        p = self.params
        h = self._hips[i]
        ox, oy = laws.placement_offset(h[0], h[1], beta, dx, dy, p.placement.max_offset)
        cy, sy = k.cos_yaw, k.sin_yaw
        q, r = k.q, k.rot
        # world target minus body CoG: heading offset rotated by the yaw, height below the CoM
        # equal for both feet of the pair (Fig. 3.8)
        com = k.com
        tx, ty = com[0] + cy * ox - sy * oy, com[1] + sy * ox + cy * oy
        wx, wy = tx - q[0], ty - q[1]
        wz = com[2] - p.placement.touchdown_height - q[2]
        if self._contact_heights:  # the terrain's rise from under the CoM to the target
            wz += self._ground_height(tx, ty) - self._ground_height(com[0], com[1])
        # hip frame: R^T (world - CoG) - hip offset
        bx, by, bz = rotate_back(r, wx, wy, wz)
        hx, hy, hz = bx - h[0], by - h[1], bz - h[2]
        a, b, c, clamped = chain_ik(hx, hy, hz, *self._foot_chain)
        self._ik_clamped[i] = clamped
        return (a, b, c)
