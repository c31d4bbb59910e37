"""The planar single-leg plant core (thesis §2.5.1): an Exudyn kinematic tree with one soft foot.

:class:`Leg2DPlant` builds the model from :class:`plant.leg2d.params.Leg2DParams` and advances
it by exact communication steps; :mod:`plant.leg2d.leg2d_fmu` wraps it as an FMU. It is built and
stepped exactly like :class:`plant.quadruped.model.QuadrupedPlant`:

* an Exudyn ``ObjectKinematicTree``: prismatic x, prismatic z, (revolute y: the optional pitch
  joint at the body CoG), then the hip (revolute y, ``hip.length`` below the body CoG) and the
  knee (revolute y, ``thigh.length`` further down). The hip link has no joint in 2D and is
  lumped into the body. Joint torques, joint damping and the foot contact (eqs. 2.3, 2.5, 2.6,
  :mod:`plant.leg2d.contact`) enter through ``forceUserFunction`` at every integrator stage;
* explicit RK4 (``MainSolverExplicit``, ``RK44``) with a fixed inner step, ``SolveSteps`` to the
  grid time ``t0 + n h``, the time reset to the grid value after every step;
* the touchdown point is stored in Exudyn's pre-step hook when a communication step has several
  inner steps, else after the step.

Coordinates and velocities are given in the contract layout of :mod:`params.contract_leg2d`
``(x, z, pitch, hip, knee)``; without the pitch joint the pitch is 0.

The model has contact at its foot only: a state with the hip joint below the ground is outside
the model, and :meth:`Leg2DPlant.step` raises :class:`BodyOnGroundError` there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from quadcosim.params.contract_leg2d import N_JOINTS, N_Q, PITCH, Z
from quadcosim.plant.leg2d import contact as k2
from quadcosim.plant.leg2d.params import Leg2DParams
from quadcosim.plant.tree_plant import PlantDivergedError, PlantError, TreePlant


class BodyOnGroundError(PlantDivergedError):
    """The hip joint went below the ground: the model (foot contact only) no longer applies."""


@dataclass
class Leg2DState:
    """Everything needed to continue a run bit for bit (for FMU get/set state)."""

    grid: tuple[float, int, float]
    qt: np.ndarray
    qt_t: np.ndarray
    anchor: np.ndarray
    anchored: np.ndarray
    prev_foot: np.ndarray
    torques: np.ndarray


class Leg2DPlant(TreePlant):
    """Exudyn planar leg with thesis contact, stepped at a fixed communication step.

    Parameters
    ----------
    params : Leg2DParams
        Plant parameters (``plant.leg2d.params.load_leg2d()``).
    sensors : bool
        Add Exudyn sensors at the foot so that :meth:`exudyn_foot` can cross-check the kernel's
        kinematics with Exudyn's own (off by default).
    """

    def __init__(self, params: Leg2DParams, sensors: bool = False) -> None:
        self.params = params
        self.inner_step = params.integrator.inner_step
        if params.integrator.split_touchdown:
            raise PlantError("integrator.split_touchdown = true: not available for the 2D leg "
                             "(the quadruped's plant has it); expected false")
        self._sensors = sensors
        self._pitch_col = 2 if params.body.pitch_joint else -1
        #: contract index of every tree coordinate
        self._tree_to_q = np.array([i for i in range(N_Q) if i != PITCH or self._pitch_col >= 0])
        self._n_tree = len(self._tree_to_q)
        self._geom = np.array([params.hip.length, params.thigh.length, params.shank.length])
        c = params.contact
        self._contact = np.array([c.k_z, c.d_z, c.k_xy, c.d_xy])
        self._torques = np.zeros(N_JOINTS)
        self._anchor = np.zeros(1)
        self._anchored = np.zeros(1, dtype=np.bool_)
        self._prev_foot = np.zeros(2)
        # scratch and outputs of the kernel
        self._jac = np.zeros((2, self._n_tree))
        self._gen = np.zeros(self._n_tree)
        self._pos = np.zeros(2)
        self._vel = np.zeros(2)
        self._grf = np.zeros(2)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def reset(self, q0=None, dq0=None, t0: float = 0.0) -> None:
        """Build the Exudyn model at state (q0, dq0) and time t0 (s).

        Parameters
        ----------
        q0, dq0 : array_like, shape (5,), optional
            Contract layout; default ``params.initial``. Without the pitch joint the pitch
            entries must be 0.
        """
        q0 = np.array(self.params.initial.q if q0 is None else q0, dtype=float)
        dq0 = np.array(self.params.initial.dq if dq0 is None else dq0, dtype=float)
        if q0.shape != (N_Q,) or dq0.shape != (N_Q,):
            raise PlantError(f"q0 and dq0 must have shape ({N_Q},), got {q0.shape}, {dq0.shape}")
        if self._pitch_col < 0 and (q0[PITCH] != 0.0 or dq0[PITCH] != 0.0):
            raise PlantError(f"pitch = {q0[PITCH]} rad, pitch rate = {dq0[PITCH]} rad/s: the "
                             "body has no pitch joint (body.pitch_joint = false); expected 0")
        self._torques[:] = 0.0
        self._anchored[:] = False
        self._anchor[:] = 0.0
        self._build(self._tree_links(), q0[self._tree_to_q], dq0[self._tree_to_q],
                    self.params.environment.gravity, t0, self._add_sensors)
        self._force_user_function(None, 0.0, 0, self._qt, self._qt_t)
        self._prev_foot[:] = self._pos
        self._latch()

    def _add_sensors(self, mbs, tree) -> None:
        """Foot position and velocity sensors (``sensors=True``): Exudyn's own kinematics."""
        from quadcosim.plant.exudyn_module import (
            exudyn,  # lazy: the module is chosen at the first plant
        )

        exu = exudyn()

        self._foot_sensors = [
            mbs.AddSensor(exu.itemInterface.SensorKinematicTree(
                objectNumber=tree, linkNumber=self._n_tree - 1,
                localPosition=[0.0, 0.0, -self.params.shank.length],
                storeInternal=False, writeToFile=False, outputVariableType=ovt))
            for ovt in (exu.OutputVariableType.Position, exu.OutputVariableType.Velocity)
        ] if self._sensors else []

    def _tree_links(self) -> list:
        from quadcosim.plant.exudyn_module import (
            exudyn,  # lazy: the module is chosen at the first plant
        )

        exu = exudyn()
        from exudyn.rigidBodyUtilities import HTtranslate, RigidBodyInertia, TreeLink

        p = self.params
        jt = exu.JointType

        def inertia(mass: float, diag, com_z: float) -> RigidBodyInertia:
            return RigidBodyInertia(mass=mass, inertiaTensor=np.diag(diag),
                                    com=[0.0, 0.0, -com_z], inertiaTensorAtCOM=True)

        none = inertia(0.0, (0.0, 0.0, 0.0), 0.0)
        body = inertia(p.body.mass, p.body.inertia, 0.0) + inertia(p.hip.mass, p.hip.inertia,
                                                                   p.hip.com)
        base = [jt.PrismaticX, jt.PrismaticZ] + ([jt.RevoluteY] if self._pitch_col >= 0 else [])
        links = [TreeLink(linkInertia=body if i == len(base) - 1 else none, jointType=t,
                          parent=i - 1, graphicsDataList=[]) for i, t in enumerate(base)]
        for link, offset in ((p.thigh, p.hip.length), (p.shank, p.thigh.length)):
            links.append(TreeLink(linkInertia=inertia(link.mass, link.inertia, link.com),
                                  jointType=jt.RevoluteY, jointHT=HTtranslate([0.0, 0.0, -offset]),
                                  parent=len(links) - 1, graphicsDataList=[]))
        return links

    # ------------------------------------------------------------------ Exudyn hooks
    def _force_user_function(self, mbs, t, itemNumber, q, q_t):
        # q, q_t: Exudyn's lists of floats (or the plant's arrays), read by the kernel as they are
        k2.generalized_forces(
            q, q_t, self._geom, self._pitch_col, self._contact,
            self._anchor, self._anchored, self._torques, self.params.joint.damping, self._jac,
            self._gen, self._pos, self._vel, self._grf,
        )
        return self._gen

    def _pre_step(self, mbs, t) -> bool:
        """Store/release the touchdown point from the accepted state at the start of a step."""
        pos = np.empty(2)
        k2.foot_jacobian(mbs.systemData.GetODE2Coordinates(), self._geom, self._pitch_col, pos,
                         np.empty((2, self._n_tree)))
        k2.latch_anchor(pos, self._prev_foot, self._anchor, self._anchored)
        return True

    def _latch(self) -> None:
        """Store the touchdown point if the foot is down; recompute the forces if it changed."""
        if k2.latch_anchor(self._pos, self._prev_foot, self._anchor, self._anchored):
            self._force_user_function(None, 0.0, 0, self._qt, self._qt_t)

    # ------------------------------------------------------------------ stepping
    def set_torques(self, torques) -> None:
        """Hip and knee torques T (N m), shape (2,), held constant over the next step."""
        t = np.asarray(torques, dtype=float)
        if t.shape != (N_JOINTS,):
            raise PlantError(f"torques must have shape ({N_JOINTS},), got {t.shape}")
        self._torques[:] = t

    def _after_step(self, t_next: float) -> bool:
        if not self._state_is_sane():
            return False
        self._force_user_function(None, 0.0, 0, self._qt, self._qt_t)
        q = self.q
        z_hip = q[Z] - self.params.hip.length * math.cos(q[PITCH])
        if z_hip < 0.0:
            self.fail(f"the hip joint is below the ground at t = {t_next:.6f} s "
                      f"(z = {z_hip:.4f} m): the model has contact at its foot only",
                      BodyOnGroundError)
        self._latch()
        return True

    def _describe_state(self) -> str:
        return f"q = {self.q}"

    # ------------------------------------------------------------------ outputs
    @property
    def q(self) -> np.ndarray:
        """Coordinates (x, z, pitch, hip, knee), shape (5,) (m, rad)."""
        out = np.zeros(N_Q)
        out[self._tree_to_q] = self._qt
        return out

    @property
    def dq(self) -> np.ndarray:
        """Velocities, layout of :attr:`q`, shape (5,) (m/s, rad/s)."""
        out = np.zeros(N_Q)
        out[self._tree_to_q] = self._qt_t
        return out

    @property
    def contact(self) -> np.ndarray:
        """Contact flag (eq. 2.6: foot height z <= 0), shape (1,)."""
        return self._pos[1:2] <= 0.0

    @property
    def grf(self) -> np.ndarray:
        """Ground reaction force on the foot, world (f_x, f_z), shape (2,) (N)."""
        return self._grf.copy()

    @property
    def p_foot(self) -> np.ndarray:
        """Foot position, world (x, z), shape (2,) (m)."""
        return self._pos.copy()

    @property
    def v_foot(self) -> np.ndarray:
        """Foot velocity, world (x, z), shape (2,) (m/s)."""
        return self._vel.copy()

    @property
    def anchor(self) -> float:
        """Stored touchdown point x0, world frame (m); NaN while the foot is in the air."""
        return float(self._anchor[0]) if self._anchored[0] else math.nan

    def exudyn_foot(self) -> tuple[np.ndarray, np.ndarray]:
        """Foot position and velocity, world (x, z), from Exudyn's own kinematics.

        An independent check of :mod:`plant.leg2d.contact`; needs ``sensors=True``.
        """
        if not self._sensors:
            raise PlantError("construct Leg2DPlant(..., sensors=True) to use exudyn_foot()")
        pos, vel = (np.asarray(self._mbs.GetSensorValues(s)) for s in self._foot_sensors)
        return pos[[0, 2]], vel[[0, 2]]

    # ------------------------------------------------------------------ state
    def get_state(self) -> Leg2DState:
        """A deep copy of the whole plant state."""
        return Leg2DState(grid=self._grid(), qt=np.array(self._qt), qt_t=np.array(self._qt_t),
                          anchor=self._anchor.copy(), anchored=self._anchored.copy(),
                          prev_foot=self._prev_foot.copy(), torques=self._torques.copy())

    def set_state(self, s: Leg2DState) -> None:
        """Restore a state from :meth:`get_state`; the continuation is bit-identical."""
        self._anchor[:] = s.anchor
        self._anchored[:] = s.anchored
        self._prev_foot[:] = s.prev_foot
        self._torques[:] = s.torques
        self._restore_grid(s.qt, s.qt_t, s.grid)
        self._force_user_function(None, 0.0, 0, self._qt, self._qt_t)
