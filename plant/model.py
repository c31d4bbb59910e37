"""The quadruped plant core: an Exudyn kinematic tree with four soft foot contacts.

:class:`QuadrupedPlant` builds the model from :class:`plant.params.MechParams` and advances it
by exact communication steps. It knows nothing about FMI; :mod:`plant.quadruped_plant_fmu`
wraps it.

Model (thesis ch. 2): an Exudyn ``ObjectKinematicTree`` with 18 coordinates. The floating base
is a chain of three prismatic joints (world x, y, z) and three revolute joints (z, y, x), the last
of which carries the main body; each leg hangs off the body with HAA (about body x), HFE and KFE
(about the abducted y axis). Its coordinates are exactly the thesis's q with the Euler angles in
reverse order (see :mod:`plant.contact`). Joint torques, joint damping, the contact forces and an
optional external body wrench enter as generalized forces through the tree's
``forceUserFunction``, evaluated at every integrator stage.

Integration: Exudyn's explicit RK4 (``MainSolverExplicit``, ``RK44``) with a fixed inner step;
the solver is initialized once and each communication step calls ``SolveSteps`` to the next grid
time ``t0 + n h`` (the time is reset to the grid value after each step, so no round-off drift
accumulates). The touchdown points are stored in Exudyn's pre-step hook, i.e. at every inner
step, at the point where the foot path crossed z = 0.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from params.contract import N_JOINTS, N_LEGS, N_Q
from plant import contact as kc
from plant.params import MechParams

log = logging.getLogger(__name__)

#: the body is considered diverged beyond these bounds (m, m/s): a state no walking robot reaches
MAX_ABS_POSITION = 1.0e3
MAX_ABS_VELOCITY = 1.0e3
#: relative tolerance for "the communication step is an integer multiple of the inner step"
STEP_MULTIPLE_RTOL = 1.0e-9


class PlantError(RuntimeError):
    """The plant cannot do what was asked (bad step, call after failure)."""


class PlantDivergedError(PlantError):
    """The simulated state became non-finite or left any physical bound."""


@dataclass
class PlantState:
    """Everything needed to continue a run bit for bit (for FMU get/set state)."""

    time: float
    step_index: int
    t0: float
    qt: np.ndarray
    qt_t: np.ndarray
    anchors: np.ndarray
    anchored: np.ndarray
    prev_foot: np.ndarray
    torques: np.ndarray
    wrench: np.ndarray


class QuadrupedPlant:
    """Exudyn quadruped with thesis contact, stepped at a fixed communication step.

    Parameters
    ----------
    mech : MechParams
        Plant parameters (``plant.params.load_mech()``).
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
        self._energy_sensors = energy_sensors
        self._geom = kc.geometry_vector(
            mech.hip_offsets, mech.hip.length, mech.thigh.length, mech.shank.length
        )
        c = mech.contact
        self._contact = np.array([c.k_z, c.d_z, c.k_xy, c.d_xy])
        self._torques = np.zeros(N_JOINTS)
        self._wrench = np.zeros(6)
        self._anchors = np.zeros((N_LEGS, 2))
        self._anchored = np.zeros(N_LEGS, dtype=np.bool_)
        self._prev_foot = np.zeros((N_LEGS, 3))
        # scratch outputs of the kernel
        self._gen = np.zeros(N_Q)
        self._pos = np.zeros((N_LEGS, 3))
        self._vel = np.zeros((N_LEGS, 3))
        self._grf = np.zeros((N_LEGS, 3))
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
        import exudyn as exu

        q0 = np.asarray(self.mech.initial.q if q0 is None else q0, dtype=float)
        dq0 = np.asarray(self.mech.initial.dq if dq0 is None else dq0, dtype=float)
        if q0.shape != (N_Q,) or dq0.shape != (N_Q,):
            raise PlantError(f"initial state must have shape (18,), got {q0.shape}, {dq0.shape}")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(dq0))):
            raise PlantError("initial state contains non-finite values")
        self._t0 = float(t0)
        self._n = 0
        self._failed = None
        self._torques[:] = 0.0
        self._wrench[:] = 0.0
        self._anchored[:] = False
        self._anchors[:] = 0.0

        self._SC = exu.SystemContainer()
        self._mbs = mbs = self._SC.AddSystem()
        self._tree = mbs.CreateKinematicTree(
            listOfTreeLinks=self._tree_links(),
            referenceCoordinates=np.zeros(N_Q),
            initialCoordinates=q0[kc.Q_TO_TREE],
            initialCoordinates_t=dq0[kc.Q_TO_TREE],
            gravity=[0.0, 0.0, -self.mech.environment.gravity],
            show=False,
        )
        # CreateKinematicTree (Exudyn 1.13.6) documents forceUserFunction but drops it; set it
        # on the object instead (tests/test_plant_core.py checks that contact forces act).
        mbs.SetObjectParameter(self._tree, "forceUserFunction", self._force_user_function)
        self._hooked = False  # pre-step hook, needed only with several inner steps per step
        self._n_inner: dict[float, int] = {}
        # sensors at every link CoG: Exudyn's own forward kinematics, for the energy check
        obj = mbs.GetObject(self._tree)
        self._link_masses = np.array(obj["linkMasses"], dtype=float)
        self._com_sensors = [
            mbs.AddSensor(exu.itemInterface.SensorKinematicTree(
                objectNumber=self._tree, linkNumber=i, localPosition=list(com),
                storeInternal=False, writeToFile=False,
                outputVariableType=exu.OutputVariableType.Position))
            for i, com in enumerate(self._link_coms)
        ] if self._energy_sensors else []
        shanks = [6 + 3 * leg + 2 for leg in range(N_LEGS)]
        self._foot_sensors = [
            [mbs.AddSensor(exu.itemInterface.SensorKinematicTree(
                objectNumber=self._tree, linkNumber=link,
                localPosition=[0.0, 0.0, -self.mech.shank.length],
                storeInternal=False, writeToFile=False, outputVariableType=ovt))
             for ovt in (exu.OutputVariableType.Position, exu.OutputVariableType.Velocity)]
            for link in shanks
        ] if self._energy_sensors else []
        mbs.Assemble()

        ss = self._settings = exu.SimulationSettings()
        h_in = self.mech.integrator.inner_step
        ss.timeIntegration.numberOfSteps = 1
        ss.timeIntegration.startTime = self._t0
        ss.timeIntegration.endTime = self._t0 + h_in
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.solverType = exu.DynamicSolverType.RK44
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = 1e30
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
        self._solver = exu.MainSolverExplicit()
        mbs.systemData.SetTime(self._t0)
        self._solver.InitializeSolver(mbs, ss)
        self._refresh()
        self._evaluate(q0[kc.Q_TO_TREE], dq0[kc.Q_TO_TREE])
        self._prev_foot[:] = self._pos
        self._latch_anchors(self._pos)
        self._evaluate(q0[kc.Q_TO_TREE], dq0[kc.Q_TO_TREE])

    def _tree_links(self) -> list:
        import exudyn as exu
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
        kc.generalized_forces(
            np.asarray(q), np.asarray(q_t), self._geom, self._contact, self._anchors,
            self._anchored, self._torques, self.mech.joint.damping, self._wrench,
            self._gen, self._pos, self._vel, self._grf,
        )
        return self._gen

    def _pre_step(self, mbs, t) -> bool:
        """Store/release touchdown points from the accepted state at the start of a step."""
        qt = mbs.systemData.GetODE2Coordinates()
        pos = np.empty((N_LEGS, 3))
        jac = np.empty((N_LEGS, 3, 9))
        kc.foot_jacobians(qt, self._geom, pos, jac)
        self._latch_anchors(pos)
        return True

    def _latch_anchors(self, pos: np.ndarray) -> bool:
        """Store touchdown points of feet that reached z <= 0; True if any anchor changed."""
        return kc.latch_anchors(pos, self._prev_foot, self._anchors, self._anchored)

    def _evaluate(self, qt: np.ndarray, qt_t: np.ndarray) -> None:
        """Recompute the kernel outputs (foot kinematics, contact forces) at a given state."""
        kc.generalized_forces(
            qt, qt_t, self._geom, self._contact, self._anchors, self._anchored, self._torques,
            self.mech.joint.damping, self._wrench, self._gen, self._pos, self._vel, self._grf,
        )

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        """Current simulation time on the grid t0 + n h (s)."""
        return self._time

    def set_torques(self, torques) -> None:
        """Joint torques T (N m), shape (12,), held constant over the next step."""
        t = np.asarray(torques, dtype=float)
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
        self._mbs.systemData.SetODE2Coordinates(qt.tolist())
        self._mbs.systemData.SetODE2Coordinates_t(qt_t.tolist())
        self._refresh()
        self._evaluate(qt, qt_t)
        self._prev_foot[:] = self._pos  # no path to interpolate across a jump
        self._latch_anchors(self._pos)
        self._evaluate(qt, qt_t)

    def inner_steps_per(self, h: float) -> int:
        """Number of inner steps in a communication step h; raises PlantError if not integer."""
        h_in = self.mech.integrator.inner_step
        if not (math.isfinite(h) and h > 0.0):
            raise PlantError(f"communication step h = {h!r} s: expected a finite number > 0")
        n = round(h / h_in)
        if n < 1 or abs(n * h_in - h) > STEP_MULTIPLE_RTOL * h:
            raise PlantError(
                f"communication step h = {h!r} s is not an integer multiple of the plant's "
                f"inner step {h_in!r} s (integrator.inner_step)"
            )
        return n

    def step(self, h: float) -> None:
        """Advance by exactly one communication step h (s) to the grid time t0 + (n+1) h.

        Raises
        ------
        PlantError
            If ``h`` is not an integer multiple of the inner step or the plant has failed.
        PlantDivergedError
            If the state becomes non-finite or leaves physical bounds.
        """
        if self._failed is not None:
            raise PlantError(f"plant failed earlier ({self._failed}); reset it before stepping")
        n_inner = self._n_inner.get(h)
        if n_inner is None:
            n_inner = self._n_inner[h] = self.inner_steps_per(h)
        if (n_inner > 1) != self._hooked:
            self._hooked = n_inner > 1
            self._mbs.SetPreStepUserFunction(self._pre_step if self._hooked else 0)
        if self._n == 0:
            self._h = h
        elif h != self._h:
            # the grid t0 + n h needs one h; a changed step restarts the grid at the current time
            self._t0, self._n, self._h = self._time, 0, h
        t_next = self._t0 + (self._n + 1) * h
        self._solver.it.endTime = t_next
        try:
            self._solver.SolveSteps(self._mbs, self._settings)
        except Exception as exc:  # Exudyn raises on solver failures
            self._failed = f"Exudyn solver failed at t = {self._time:.6f} s: {exc}"
            raise PlantDivergedError(self._failed) from exc
        self._n += 1
        self._mbs.systemData.SetTime(t_next)
        self._solver.it.currentTime = t_next
        qt = self._qt = self._mbs.systemData.GetODE2Coordinates()
        qt_t = self._qt_t = self._mbs.systemData.GetODE2Coordinates_t()
        if not kc.state_is_sane(qt, qt_t, MAX_ABS_POSITION, MAX_ABS_VELOCITY):
            self._failed = (
                f"state diverged at t = {t_next:.6f} s (non-finite or beyond "
                f"{MAX_ABS_POSITION} m / {MAX_ABS_VELOCITY} m/s): q = {qt[kc.Q_TO_TREE]}"
            )
            raise PlantDivergedError(self._failed)
        self._evaluate(qt, qt_t)
        if self._latch_anchors(self._pos):  # touchdown in the last inner step: store it now
            self._evaluate(qt, qt_t)

    @property
    def _time(self) -> float:
        return self._t0 + self._n * getattr(self, "_h", 0.0)

    # ------------------------------------------------------------------ outputs
    @property
    def q(self) -> np.ndarray:
        """Generalized coordinates, thesis layout, shape (18,) (m, rad)."""
        return self._qt[kc.Q_TO_TREE]

    @property
    def dq(self) -> np.ndarray:
        """Generalized velocities, thesis layout, shape (18,) (m/s, rad/s)."""
        return self._qt_t[kc.Q_TO_TREE]

    def write_outputs(self, q, dq, contact, grf, p_foot) -> None:
        """Fill output arrays in place (the FMU shell's fast path): q, dq shape (18,); contact
        (4,); grf and p_foot (12,) as (x, y, z) per leg, world frame."""
        np.take(self._qt, kc.Q_TO_TREE, out=q)
        np.take(self._qt_t, kc.Q_TO_TREE, out=dq)
        np.less_equal(self._pos[:, 2], 0.0, out=contact)
        grf[:] = self._grf.reshape(-1)
        p_foot[:] = self._pos.reshape(-1)

    def _refresh(self) -> None:
        """Re-read the state from Exudyn after it was changed outside :meth:`step`."""
        self._qt = np.array(self._mbs.systemData.GetODE2Coordinates())
        self._qt_t = np.array(self._mbs.systemData.GetODE2Coordinates_t())

    @property
    def contact(self) -> np.ndarray:
        """Contact flags (eq. 2.6: foot height z <= 0), legs FL, FR, RL, RR, shape (4,)."""
        return self._pos[:, 2] <= 0.0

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
        """Stored touchdown points (x0, y0), world frame, shape (4, 2); NaN where none."""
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

        An independent check of :mod:`plant.contact`'s kernel; needs ``energy_sensors=True``.
        """
        if not self._energy_sensors:
            raise PlantError("construct QuadrupedPlant(..., energy_sensors=True) for this")
        pos = np.array([self._mbs.GetSensorValues(s[0]) for s in self._foot_sensors])
        vel = np.array([self._mbs.GetSensorValues(s[1]) for s in self._foot_sensors])
        return pos, vel

    def energy(self) -> dict[str, float]:
        """Kinetic, gravitational, contact-spring and total energy (J).

        The contact spring energy is the elastic energy of eqs. 2.3-2.5 springs of the feet in
        contact: 0.5 k_z z^2 + 0.5 k_xy |p_xy - p0|^2.
        """
        self._solver.ComputeMassMatrix(self._mbs)
        M = np.asarray(self._solver.GetSystemMassMatrix())
        qt_t = np.asarray(self._mbs.systemData.GetODE2Coordinates_t())
        kinetic = 0.5 * float(qt_t @ M @ qt_t)
        pos, masses = self.link_com_positions()
        potential = float(np.sum(masses * pos[:, 2])) * self.mech.environment.gravity
        c = self.mech.contact
        spring = 0.0
        for i in range(N_LEGS):
            z = self._pos[i, 2]
            if z <= 0.0:
                spring += 0.5 * c.k_z * z * z
                if self._anchored[i]:
                    d = self._pos[i, :2] - self._anchors[i]
                    spring += 0.5 * c.k_xy * float(d @ d)
        return {"kinetic": kinetic, "potential": potential, "contact_spring": spring,
                "total": kinetic + potential + spring}

    # ------------------------------------------------------------------ state
    def get_state(self) -> PlantState:
        """A deep copy of the whole plant state."""
        return PlantState(
            time=self._time, step_index=self._n, t0=self._t0,
            qt=np.array(self._mbs.systemData.GetODE2Coordinates()),
            qt_t=np.array(self._mbs.systemData.GetODE2Coordinates_t()),
            anchors=self._anchors.copy(), anchored=self._anchored.copy(),
            prev_foot=self._prev_foot.copy(), torques=self._torques.copy(),
            wrench=self._wrench.copy(),
        )

    def set_state(self, s: PlantState) -> None:
        """Restore a state from :meth:`get_state`; the continuation is bit-identical."""
        self._mbs.systemData.SetODE2Coordinates(s.qt.tolist())
        self._mbs.systemData.SetODE2Coordinates_t(s.qt_t.tolist())
        self._t0, self._n = s.t0, s.step_index
        self._anchors[:] = s.anchors
        self._anchored[:] = s.anchored
        self._prev_foot[:] = s.prev_foot
        self._torques[:] = s.torques
        self._wrench[:] = s.wrench
        self._failed = None
        self._mbs.systemData.SetTime(s.time)
        self._solver.it.currentTime = s.time
        self._refresh()
        self._evaluate(s.qt, s.qt_t)
