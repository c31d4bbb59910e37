"""Foot kinematics and the thesis's soft ground contact (eqs. 2.3-2.6): the quadruped's kernels.

The Exudyn kinematic tree computes the rigid-body dynamics; these kernels supply the generalized
forces that act on it: the four foot contacts, the joint torques with joint damping, and an
external body wrench. :func:`packed_forces` is called by Exudyn at every right-hand-side
evaluation of the integrator (Exudyn's ``forceUserFunction`` of ``ObjectKinematicTree``), so the
contact law is evaluated inside the integrator, not once per communication step.

The kernels are C (``plant/c/quadruped_contact.c``, ``terrain.c``), compiled at build time
into :mod:`plant.c` (no compiler at run time); this module gives them their Python names and
holds the layouts of their packed arrays, which come from the same C headers. They evaluate
every expression in the order of the numba kernels they replaced (bit-identical:
``tests/plant/test_numba_reference.py``). Arrays are checked by the extension (float64 or bool,
C-contiguous, their lengths, outputs writable); tree coordinates may be lists of floats.

Everything here works on the kinematic tree's coordinate order, which is the thesis layout with
the three Euler angles reversed (the tree's joints are Px, Py, Pz, Rz, Ry, Rx so that
``R = Rz(yaw) Ry(pitch) Rx(roll)``)::

    tree = (x, y, z, yaw, pitch, roll, legs...)     thesis q = (x, y, z, roll, pitch, yaw, legs...)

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

Kernels (positional arguments only; arrays in, outputs written in place; world frame):

* ``terrain(gv, x, y) -> (h, nx, ny, nz)``: terrain height (m) and unit normal at (x, y);
  ``gap(gv, x, y, z)``: height of a point above the terrain (m), contact iff <= 0;
* ``foot_force(gv, contact, p, v, anchor, anchored, f, v_slip) -> (gap, slipping)``: the
  ground force (N) on one foot at p (m) moving at v (m/s) into ``f``, its tangential velocity
  into ``v_slip``; ``contact`` = k_z, d_z, k_xy, d_xy; ``anchored`` a bool;
* ``touchdown_point(gv, prev, pos, anchor) -> s``: where the straight path prev -> pos crossed
  the terrain, into ``anchor`` (z on the terrain), s its fraction of the path;
* ``slide_anchor(gv, contact, p, f, anchor)``: a slipping foot's anchor moved so that its
  spring alone is at the Coulomb limit (``p + f_t / k_xy``, f_t the tangential force);
* ``foot_jacobians(qt, geom, pos, jac)``: foot positions (4, 3) and Jacobians (4, 3, 9) with
  respect to the tree coordinates (columns x, y, z, yaw, pitch, roll, HAA, HFE, KFE of that leg);
* ``packed_forces(qt, qt_t, par, inp, anchors, anchored, out)``: generalized forces (tree order)
  and every other output into ``out`` (layouts :data:`PAR_SIZE`, :data:`INP_SIZE`,
  :data:`OUT_SIZE`);
* ``latch_anchors(ground, pos, gaps, prev, anchors, anchored) -> changed``: store the touchdown
  point of every foot that reached the ground (:func:`touchdown_point` from ``prev``), release
  lifted feet, ``prev`` set to ``pos``; ``slide_anchors(ground, contact, out, anchors,
  anchored) -> moved``: :func:`slide_anchor` for the slipping feet;
* ``touchdown_fraction(ground, prev, gaps, anchored) -> s``: where in the last inner step the
  first foot reached the ground (:data:`STEP_DONE` if none): where the straight path from
  ``prev`` to the foot's new position crossed the terrain. That position is the end of a step in
  which the contact force already acted, so s lies a little after the foot's free-flight crossing
  (0.04 of the step for a 1 cm drop); splitting there was 3-18x more accurate against a 20x
  finer step, standing and trotting, than splitting at the crossing extrapolated from the start
  of the step (measured; why is not understood yet);
* ``finish_step(qt, qt_t, par, inp, anchors, anchored, prev, max_position, max_velocity, out,
  split) -> result``: everything after an inner step: :data:`STATE_NOT_SANE` (nothing changed)
  if the state is not sane (:func:`state_is_sane`); with ``split``, a touchdown inside the step
  more than :data:`SPLIT_MARGIN` from its ends as its fraction s (nothing stored: the caller
  redoes the step in two parts, so that the integrator does not step across the jump of the
  contact damper force at z = 0); else the outputs at the new state with the touchdown points
  stored/released and slipping anchors slid (evaluated again after each change) and
  :data:`STEP_DONE`;
* ``write_outputs(qt, qt_t, out, q, dq, contact, grf, p_foot, v_slip, slipping)``: the plant's
  outputs (thesis order q, dq; contact flags of eq. 2.6; grf, foot positions and slip velocities
  as (x, y, z) per leg; slipping flags);
* ``state_is_sane(qt, qt_t, max_position, max_velocity)``: False if any coordinate is non-finite,
  the base is beyond ``max_position`` or any velocity beyond ``max_velocity``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from quadcosim.plant.c import kernels as _k

finish_step = _k.finish_step
foot_force = _k.foot_force
foot_jacobians = _k.foot_jacobians
gap = _k.gap
latch_anchors = _k.latch_anchors
packed_forces = _k.packed_forces
slide_anchor = _k.slide_anchor
slide_anchors = _k.slide_anchors
state_is_sane = _k.state_is_sane
terrain = _k.terrain
touchdown_fraction = _k.touchdown_fraction
touchdown_point = _k.touchdown_point
write_outputs = _k.write_outputs

#: tree-order indices of the base coordinates
TX, TY, TZ, TYAW, TPITCH, TROLL = 0, 1, 2, 3, 4, 5
#: permutation between thesis q and tree coordinates (its own inverse)
Q_TO_TREE = np.array([0, 1, 2, 5, 4, 3, *range(6, 18)], dtype=np.int64)

#: layout of the geometry vector handed to the kernel: 4 hip offsets (body frame), link lengths
GEOM_SIZE = _k.GEOM_SIZE
#: packed arrays of :class:`plant.quadruped.model.QuadrupedPlant` (few arguments per kernel
#: call): parameters: geometry (15), contact k_z d_z k_xy d_xy (4), joint damping (1), then the
#: packed ground (:func:`plant.quadruped.ground.ground_vector`, its size depends on the terrain)
PAR_SIZE = _k.PAR_SIZE
#: inputs: joint torques (12), body wrench force + torque, world frame (6)
INP_SIZE = _k.INP_SIZE
#: outputs: generalized forces (18, tree order), foot positions, velocities, ground forces
#: (4 x 3 each, world frame), foot heights above the terrain (4), slip velocities (4 x 3, world
#: frame), slipping flags (4, 1.0 = slipping)
OUT_SIZE = _k.OUT_SIZE
#: offsets in the outputs
O_POS, O_VEL, O_GRF, O_GAP, O_SLIP, O_SLIPPING = (_k.O_POS, _k.O_VEL, _k.O_GRF, _k.O_GAP,
                                                  _k.O_SLIP, _k.O_SLIPPING)
#: a touchdown this close to either end of an inner step (as a fraction of it) is not split off
SPLIT_MARGIN = _k.SPLIT_MARGIN
#: :func:`finish_step` results other than a split fraction
STEP_DONE, STATE_NOT_SANE = _k.STEP_DONE, _k.STATE_NOT_SANE


def geometry_vector(hip_offsets: ArrayLike, l_hip: float, l_thigh: float,
                    l_shank: float) -> np.ndarray:
    """Pack the leg geometry for the kernel: 4 hip offsets (body frame, m), then link lengths."""
    g = np.zeros(GEOM_SIZE)
    g[:12] = np.asarray(hip_offsets, dtype=float).reshape(12)
    g[12:15] = (l_hip, l_thigh, l_shank)
    return g
