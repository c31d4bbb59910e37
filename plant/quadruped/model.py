"""The quadruped plant core: an Exudyn kinematic tree with four soft foot contacts.

:class:`QuadrupedPlant` builds the model from :class:`plant.quadruped.params.MechParams` and
advances it
by exact communication steps. It knows nothing about FMI; :mod:`plant.quadruped.quadruped_plant_fmu`
wraps it.

Model (thesis ch. 2): an Exudyn ``ObjectKinematicTree`` with 18 coordinates. The floating base
is a chain of three prismatic joints (world x, y, z) and three revolute joints (z, y, x), the last
of which carries the main body; each leg hangs off the body with HAA (about body x), HFE and KFE
(about the abducted y axis). Its coordinates are exactly the thesis's q with the Euler angles in
reverse order (see :mod:`plant.quadruped.contact`). Joint torques, joint damping, the contact
forces and an
optional external body wrench enter as generalized forces through the tree's
``forceUserFunction``, evaluated at every integrator stage.

Integration and stepping (:class:`plant.tree_plant.TreePlant`): Exudyn's explicit RK4
(``MainSolverExplicit``, ``RK44``) with a fixed inner step; the solver is initialized once and
each inner step calls ``SolveSteps`` to the next grid time (the time is reset to the grid value
after each step, so no round-off drift accumulates). The touchdown points are stored after
every inner step, at the point where the foot path crossed z = 0; with
``integrator.split_touchdown`` (on by default) an inner step in which a foot touches down is
redone in two parts split there (the contact damper's force jumps at z = 0; RK4 across the jump
is first-order accurate).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from quadcosim.params.contract import N_JOINTS, N_LEGS, N_Q
from quadcosim.plant.quadruped import contact as kc
from quadcosim.plant.quadruped import ground as gr
from quadcosim.plant.quadruped.params import MechParams
from quadcosim.plant.tree_plant import (  # noqa: F401 - the errors are part of this module's API
    MAX_ABS_POSITION,
    MAX_ABS_VELOCITY,
    PlantDivergedError,
    PlantError,
    TreePlant,
)

log = logging.getLogger(__name__)


@dataclass
class PlantState:
    """Everything needed to continue a run bit for bit (for FMU get/set state)."""

    grid: tuple[float, int, float]
    qt: np.ndarray
    qt_t: np.ndarray
    anchors: np.ndarray
    anchored: np.ndarray
    prev_foot: np.ndarray
    torques: np.ndarray
    wrench: np.ndarray


class QuadrupedPlant(TreePlant):
    """Exudyn quadruped with thesis contact, stepped at a fixed communication step.

    Parameters
    ----------
    mech : MechParams
        Plant parameters (``plant.quadruped.params.load_mech()``).
    energy_sensors : bool
        Add Exudyn sensors at every link CoG so that :meth:`energy` can use Exudyn's own
        kinematics for the potential energy (costs about 25 us per step; off by default).

    Notes
    -----
    All vectors are in the world frame unless said otherwise. Call :meth:`reset` before
    :meth:`step`; it is called by the constructor with the initial state of ``mech``.
    """

    def __init__(self, mech: MechParams, energy_sensors: bool = False) -> None:
        self.mech = mech
        self.inner_step = mech.integrator.inner_step
        self._energy_sensors = energy_sensors
        # packed kernel arrays (plant.quadruped.contact PAR/INP/OUT layouts); the names below are
        # views
        c = mech.contact
        self._par = np.concatenate([
            kc.geometry_vector(mech.hip_offsets, mech.hip.length, mech.thigh.length,
                               mech.shank.length),
            [c.k_z, c.d_z, c.k_xy, c.d_xy, mech.joint.damping],
            gr.ground_vector(mech.ground)])
        self._ground = self._par[kc.PAR_SIZE:]
        self._split_touchdown = bool(mech.integrator.split_touchdown)
        self._inp = np.zeros(kc.INP_SIZE)
        self._torques, self._wrench = self._inp[:N_JOINTS], self._inp[N_JOINTS:]
        self._out = np.zeros(kc.OUT_SIZE)
        self._anchors = np.zeros((N_LEGS, 3))
        self._anchored = np.zeros(N_LEGS, dtype=np.bool_)
        self._prev_foot = np.zeros((N_LEGS, 3))
        # outputs of the kernel (views into self._out)
        self._gen = self._out[:N_Q]
        self._pos = self._out[kc.O_POS:kc.O_VEL].reshape(N_LEGS, 3)
        self._vel = self._out[kc.O_VEL:kc.O_GRF].reshape(N_LEGS, 3)
        self._grf = self._out[kc.O_GRF:kc.O_GAP].reshape(N_LEGS, 3)
        self._gap = self._out[kc.O_GAP:kc.O_SLIP]
        self._slip = self._out[kc.O_SLIP:kc.O_SLIPPING].reshape(N_LEGS, 3)
        self._slipping = self._out[kc.O_SLIPPING:kc.OUT_SIZE]
        self._failed: str | None = None
        self.reset()

    # ------------------------------------------------------------------ set-up
    def reset(self, q0=None, dq0=None, t0: float = 0.0) -> None:
        """Build the Exudyn model at state (q0, dq0) and time t0.

        Parameters
        ----------
        q0, dq0 : array_like, shape (18,), optional
            Initial coordinates and velocities in the thesis layout; default: ``mech.initial``.
        t0 : float
            Start time (s).
        """
        q0 = np.asarray(self.mech.initial.q if q0 is None else q0, dtype=float)
        dq0 = np.asarray(self.mech.initial.dq if dq0 is None else dq0, dtype=float)
        if q0.shape != (N_Q,) or dq0.shape != (N_Q,):
            raise PlantError(f"initial state must have shape (18,), got {q0.shape}, {dq0.shape}")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(dq0))):
            raise PlantError("initial state contains non-finite values")
        self._torques[:] = 0.0
        self._wrench[:] = 0.0
        self._anchored[:] = False
        self._anchors[:] = 0.0
        self._build(self._tree_links(), q0[kc.Q_TO_TREE], dq0[kc.Q_TO_TREE],
                    self.mech.environment.gravity, t0, self._add_sensors)
        self._evaluate(q0[kc.Q_TO_TREE], dq0[kc.Q_TO_TREE])
        self._prev_foot[:] = self._pos
        self._latch_anchors()
        self._evaluate(q0[kc.Q_TO_TREE], dq0[kc.Q_TO_TREE])

    def _add_sensors(self, mbs, tree) -> None:
        """Exudyn sensors at every link CoG and at the feet (``energy_sensors=True`` only):
        Exudyn's own forward kinematics, for the energy and the kernel checks."""
        from quadcosim.plant.exudyn_module import (
            exudyn,  # lazy: the module is chosen at the first plant
        )

        exu = exudyn()

        self._link_masses = np.array(mbs.GetObject(tree)["linkMasses"], dtype=float)
        if not self._energy_sensors:
            self._com_sensors, self._foot_sensors = [], []
            return

        def sensor(link: int, local, ovt):
            return mbs.AddSensor(exu.itemInterface.SensorKinematicTree(
                objectNumber=tree, linkNumber=link, localPosition=list(local),
                storeInternal=False, writeToFile=False, outputVariableType=ovt))

        pos, vel = exu.OutputVariableType.Position, exu.OutputVariableType.Velocity
        self._com_sensors = [sensor(i, com, pos) for i, com in enumerate(self._link_coms)]
        foot = (0.0, 0.0, -self.mech.shank.length)
        self._foot_sensors = [[sensor(6 + 3 * leg + 2, foot, ovt) for ovt in (pos, vel)]
                              for leg in range(N_LEGS)]

    def _tree_links(self) -> list:
        from quadcosim.plant.exudyn_module import (
            exudyn,  # lazy: the module is chosen at the first plant
        )

        exu = exudyn()
        from exudyn.rigidBodyUtilities import HTtranslate, RigidBodyInertia, TreeLink

        m = self.mech

        def inertia(mass: float, diag, com_z: float) -> RigidBodyInertia:
            self._link_coms.append((0.0, 0.0, -com_z))
            return RigidBodyInertia(
                mass=mass, inertiaTensor=np.diag(diag), com=[0.0, 0.0, -com_z],
                inertiaTensorAtCOM=True,
            )

        jt = exu.JointType
        self._link_coms: list[tuple[float, float, float]] = []
        links = [
            TreeLink(linkInertia=inertia(0.0, (0.0, 0.0, 0.0), 0.0), jointType=t,
                     parent=i - 1, graphicsDataList=[])
            for i, t in enumerate((jt.PrismaticX, jt.PrismaticY, jt.PrismaticZ,
                                   jt.RevoluteZ, jt.RevoluteY))
        ]
        body = len(links)
        links.append(TreeLink(linkInertia=inertia(m.body.mass, m.body.inertia, 0.0),
                              jointType=jt.RevoluteX, parent=body - 1, graphicsDataList=[]))
        chain = (
            (m.hip, jt.RevoluteX, None),
            (m.thigh, jt.RevoluteY, (0.0, 0.0, -m.hip.length)),
            (m.shank, jt.RevoluteY, (0.0, 0.0, -m.thigh.length)),
        )
        for hip in m.hip_offsets:
            parent = body
            for link, joint_type, offset in chain:
                links.append(TreeLink(
                    linkInertia=inertia(link.mass, link.inertia, link.com),
                    jointType=joint_type,
                    jointHT=HTtranslate(list(hip if offset is None else offset)),
                    parent=parent, graphicsDataList=[],
                ))
                parent = len(links) - 1
        return links

    # ------------------------------------------------------------------ Exudyn hooks
    def _force_user_function(self, mbs, t, itemNumber, q, q_t):
        # q, q_t: Exudyn's lists of floats, read by the kernel as they are
        kc.packed_forces(q, q_t, self._par, self._inp, self._anchors, self._anchored,
                         self._out)
        return self._gen

    def _latch_anchors(self) -> bool:
        """Store touchdown points of feet that reached the ground; True if any changed."""
        return kc.latch_anchors(self._ground, self._pos, self._gap, self._prev_foot,
                                self._anchors, self._anchored)

    def _evaluate(self, qt: np.ndarray, qt_t: np.ndarray) -> None:
        """Recompute the kernel outputs (foot kinematics, contact forces) at a given state."""
        kc.packed_forces(qt, qt_t, self._par, self._inp, self._anchors, self._anchored,
                         self._out)

    # ------------------------------------------------------------------ stepping

    def set_torques(self, torques) -> None:
        """Joint torques T (N m), shape (12,), held constant over the next step."""
        t = torques
        if type(t) is not np.ndarray or t.shape != (N_JOINTS,):
            t = np.asarray(t, dtype=float)
            if t.shape != (N_JOINTS,):
                raise PlantError(f"torques must have shape (12,), got {t.shape}")
        self._torques[:] = t

    def set_wrench(self, force, torque=None) -> None:
        """External force (N) and torque (N m) on the body at its CoG, world frame.

        ``force`` has shape (3,) with ``torque`` shape (3,), or shape (6,) with both.
        """
        if torque is None:
            w = np.asarray(force, dtype=float)
            if w.shape != (6,):
                raise PlantError(f"wrench must have shape (6,), got {w.shape}")
            self._wrench[:] = w
        else:
            self._wrench[:3] = force
            self._wrench[3:] = torque

    def kick(self, dq_pos=None, dq_vel=None) -> None:
        """Change the body state instantaneously (a disturbance, as the thesis's initial ones).

        Parameters
        ----------
        dq_pos : array_like, shape (6,), optional
            Increments of x, y, z (m, world frame) and roll, pitch, yaw (rad).
        dq_vel : array_like, shape (6,), optional
            Increments of the base velocities (m/s world frame; Euler-angle rates rad/s).

        The joint angles are kept, so the legs move with the body; touchdown points are
        updated for feet that end up below or above the ground.
        """
        qt = np.array(self._mbs.systemData.GetODE2Coordinates())
        qt_t = np.array(self._mbs.systemData.GetODE2Coordinates_t())
        base = kc.Q_TO_TREE[:6]
        if dq_pos is not None:
            qt[base] += np.asarray(dq_pos, dtype=float)
        if dq_vel is not None:
            qt_t[base] += np.asarray(dq_vel, dtype=float)
        self._write_state(qt, qt_t)
        self._evaluate(qt, qt_t)
        self._prev_foot[:] = self._pos  # no path to interpolate across a jump
        self._latch_anchors()
        self._evaluate(qt, qt_t)

    #: inner steps are stepped here (:meth:`_advance`), not in Exudyn's loop
    PRE_STEP_HOOK = False

    def _after_step(self, t_next: float, split: bool = False) -> float:
        # kernel outputs at the new state; a touchdown in the last inner step is stored now,
        # or (split) returned as the fraction of the step where it happened
        return kc.finish_step(self._qt, self._qt_t, self._par, self._inp, self._anchors,
                              self._anchored, self._prev_foot, MAX_ABS_POSITION,
                              MAX_ABS_VELOCITY, self._out, split)

    def _advance(self, t_start: float, t_next: float, n_inner: int) -> bool:
        """Inner steps one by one (:meth:`_inner_step`)."""
        dt = (t_next - t_start) / n_inner
        t = t_start
        for j in range(1, n_inner + 1):
            t_end = t_next if j == n_inner else t_start + j * dt
            if not self._inner_step(t, t_end):
                return False
            t = t_end
        return True

    def _inner_step(self, t: float, t_end: float) -> bool:
        """One inner step from ``t`` to ``t_end``; False if the state is not sane.

        With ``integrator.split_touchdown``: the contact damper's force jumps when a foot
        reaches z = 0, and an RK4 step across a jump is only first-order accurate; so a step
        in which a foot touches down (:func:`plant.quadruped.contact.finish_step`) is redone up to
        that
        instant, the touchdown point is stored there, and the rest of the step is taken the
        same way (each foot at most once).
        """
        split = self._split_touchdown
        for _ in range(N_LEGS + 1):
            qt0, qt0_t = self._qt, self._qt_t
            self._solve_to(t_end)
            s = self._after_step(t_end, split=split)
            if s == kc.STEP_DONE or s == kc.STATE_NOT_SANE:
                return s == kc.STEP_DONE
            t_touch = t + s * (t_end - t)
            self._rewind(qt0, qt0_t, t)
            self._solve_to(t_touch)
            if self._after_step(t_touch) == kc.STATE_NOT_SANE:
                return False
            t = t_touch
        self._solve_to(t_end)  # not reached: every foot touches down at most once a step
        return self._after_step(t_end) != kc.STATE_NOT_SANE

    def _describe_state(self) -> str:
        return f"q = {np.asarray(self._qt)[kc.Q_TO_TREE]}"

    # ------------------------------------------------------------------ outputs
    @property
    def q(self) -> np.ndarray:
        """Generalized coordinates, thesis layout, shape (18,) (m, rad)."""
        return self._qt[kc.Q_TO_TREE]

    @property
    def dq(self) -> np.ndarray:
        """Generalized velocities, thesis layout, shape (18,) (m/s, rad/s)."""
        return self._qt_t[kc.Q_TO_TREE]

    def write_outputs(self, q, dq, contact, grf, p_foot, v_slip, slipping) -> None:
        """Fill output arrays in place (the FMU shell's fast path): q, dq shape (18,); contact
        and slipping (4,); grf, p_foot and v_slip (12,) as (x, y, z) per leg, world frame."""
        kc.write_outputs(self._qt, self._qt_t, self._out, q, dq, contact, grf, p_foot, v_slip,
                         slipping)

    @property
    def contact(self) -> np.ndarray:
        """Contact flags (eq. 2.6: foot at or below the terrain), legs FL, FR, RL, RR, (4,)."""
        return self._gap <= 0.0

    @property
    def foot_gap(self) -> np.ndarray:
        """Foot heights above the terrain, world z, shape (4,) (m)."""
        return self._gap.copy()

    @property
    def v_slip(self) -> np.ndarray:
        """Tangential foot velocities in contact (zero in the air), world frame, (4, 3) (m/s)."""
        return self._slip.copy()

    @property
    def slipping(self) -> np.ndarray:
        """Whether each foot's tangential force is at the Coulomb limit, shape (4,)."""
        return self._slipping != 0.0

    def terrain(self, x: float, y: float) -> tuple[float, np.ndarray]:
        """Terrain height (m) and unit normal (world frame) at world (x, y)."""
        h, nx, ny, nz = kc.terrain(self._ground, float(x), float(y))
        return h, np.array([nx, ny, nz])

    @property
    def grf(self) -> np.ndarray:
        """Ground reaction force on each foot, world frame, shape (4, 3) (N)."""
        return self._grf.copy()

    @property
    def p_foot(self) -> np.ndarray:
        """Foot positions, world frame, shape (4, 3) (m)."""
        return self._pos.copy()

    @property
    def v_foot(self) -> np.ndarray:
        """Foot velocities, world frame, shape (4, 3) (m/s)."""
        return self._vel.copy()

    @property
    def anchors(self) -> np.ndarray:
        """Stored touchdown points (x0, y0, z0), world frame, shape (4, 3); NaN where none."""
        a = self._anchors.copy()
        a[~self._anchored] = np.nan
        return a

    # ------------------------------------------------------------------ energy
    def link_com_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions of all link CoGs (Exudyn's own kinematics) and the link masses."""
        if not self._energy_sensors:
            raise PlantError("construct QuadrupedPlant(..., energy_sensors=True) to use energy()")
        pos = np.array([self._mbs.GetSensorValues(s) for s in self._com_sensors])
        return pos, self._link_masses

    def exudyn_feet(self) -> tuple[np.ndarray, np.ndarray]:
        """Foot positions and velocities (world frame, shape (4, 3)) from Exudyn's kinematics.

        An independent check of :mod:`plant.quadruped.contact`'s kernel; needs
        ``energy_sensors=True``.
        """
        if not self._energy_sensors:
            raise PlantError("construct QuadrupedPlant(..., energy_sensors=True) for this")
        pos = np.array([self._mbs.GetSensorValues(s[0]) for s in self._foot_sensors])
        vel = np.array([self._mbs.GetSensorValues(s[1]) for s in self._foot_sensors])
        return pos, vel

    def energy(self) -> dict[str, float]:
        """Kinetic, gravitational, contact-spring and total energy (J).

        The contact spring energy is the elastic energy of the springs of the feet in contact:
        0.5 k_z delta^2 (eq. 2.5) or k_n delta^(n+1) / (n + 1) (eq. 2.1) for the penetration
        delta along the terrain normal, plus 0.5 k_xy |d_t|^2 for the tangential anchor
        displacement d_t (eqs. 2.3-2.4).
        """
        self._solver.ComputeMassMatrix(self._mbs)
        M = np.asarray(self._solver.GetSystemMassMatrix())
        qt_t = np.asarray(self._mbs.systemData.GetODE2Coordinates_t())
        kinetic = 0.5 * float(qt_t @ M @ qt_t)
        pos, masses = self.link_com_positions()
        potential = float(np.sum(masses * pos[:, 2])) * self.mech.environment.gravity
        c, g = self.mech.contact, self.mech.ground
        spring = 0.0
        for i in range(N_LEGS):
            if self._gap[i] <= 0.0:
                _, n = self.terrain(self._pos[i, 0], self._pos[i, 1])
                delta = -self._gap[i] * n[2]
                if g.law == "linear":
                    spring += 0.5 * c.k_z * delta * delta
                else:
                    spring += g.k_n * delta ** (g.n + 1.0) / (g.n + 1.0)
                if self._anchored[i]:
                    d = self._pos[i] - self._anchors[i]
                    d = d - float(d @ n) * n
                    spring += 0.5 * c.k_xy * float(d @ d)
        return {"kinetic": kinetic, "potential": potential, "contact_spring": spring,
                "total": kinetic + potential + spring}

    # ------------------------------------------------------------------ state
    def get_state(self) -> PlantState:
        """A deep copy of the whole plant state."""
        return PlantState(
            grid=self._grid(), qt=np.array(self._qt), qt_t=np.array(self._qt_t),
            anchors=self._anchors.copy(), anchored=self._anchored.copy(),
            prev_foot=self._prev_foot.copy(), torques=self._torques.copy(),
            wrench=self._wrench.copy(),
        )

    def set_state(self, s: PlantState) -> None:
        """Restore a state from :meth:`get_state`; the continuation is bit-identical."""
        self._anchors[:] = s.anchors
        self._anchored[:] = s.anchored
        self._prev_foot[:] = s.prev_foot
        self._torques[:] = s.torques
        self._wrench[:] = s.wrench
        self._restore_grid(s.qt, s.qt_t, s.grid)
        self._evaluate(self._qt, self._qt_t)
