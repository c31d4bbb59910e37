"""Foot kinematics and the thesis's soft ground contact (eqs. 2.3, 2.5, 2.6) in the plane.

The planar counterpart of :mod:`plant.quadruped.contact`: the generalized forces that the foot
contact, the joint torques and joint damping exert on the Exudyn kinematic tree of
:class:`plant.leg2d.model.Leg2DPlant`, evaluated at every right-hand-side evaluation of the
integrator (``forceUserFunction``). The kernels are C (``plant/c/leg2d_contact.c``, compiled
at build time into :mod:`plant.c`), in the operation order of the numba kernels they replaced
(bit-identical: ``tests/plant/test_numba_reference.py``).

Tree coordinates: ``(x, z[, pitch], hip, knee)``: the pitch column exists only with the pitch
joint (``pitch_col >= 0``); without it the pitch is 0. The contract layout
(:mod:`params.contract_leg2d`) always has all five.

Foot position, world x-z plane, with link angles measured about +y from the downward vertical
(``a0 = pitch``, ``a1 = pitch + hip``, ``a2 = pitch + hip + knee``)::

    x_f = x - l_hip sin a0 - l_thigh sin a1 - l_shank sin a2
    z_f = z - l_hip cos a0 - l_thigh cos a1 - l_shank cos a2

Contact law (eq. 2.6: contact if z_f <= 0)::

    f_z = max(0, -k_z z_f - d_z zdot_f)                      (2.5)
    f_x = -k_x (x_f - x0) - d_x xdot_f                       (2.3)

with x0 the touchdown point stored when the foot first reaches z_f <= 0 (released at lift-off);
until it is stored (at most one inner step) only the damper acts horizontally, as in 3D.

Kernels (positional arguments only; outputs written in place; tree coordinates may be lists):

* ``foot_jacobian(qt, geom, pitch_col, pos, jac)``: foot (x, z) (m, world) into ``pos`` (2,)
  and d (x_f, z_f) / d qt into ``jac`` (2, n); ``geom`` = hip, thigh, shank lengths (m);
* ``generalized_forces(qt, qt_t, geom, pitch_col, contact, anchor, anchored, torques,
  joint_damping, jac, out_q, out_pos, out_vel, out_grf)``: generalized forces (n, tree order)
  of the foot contact (``contact`` = k_z, d_z, k_x, d_x; ``anchor`` (1,) the stored x0 if
  ``anchored`` (1,)), the hip and knee ``torques`` (N m) and joint damping (N m s/rad); the
  foot's position (m), velocity (m/s) and ground force (N), world (x, z); ``jac`` scratch;
* ``latch_anchor(pos, prev, anchor, anchored) -> changed``: store the touchdown point (where the
  straight path from ``prev`` (2,) to ``pos`` (2,) crossed z = 0) when the foot reached
  z <= 0, release it when it lifted off; ``prev`` set to ``pos``.
"""

from __future__ import annotations

from quadcosim.plant.c import kernels as _k

foot_jacobian = _k.leg2d_foot_jacobian
generalized_forces = _k.leg2d_generalized_forces
latch_anchor = _k.leg2d_latch_anchor

#: layout of the geometry vector handed to the kernel: link lengths hip, thigh, shank (m)
GEOM_SIZE = _k.LEG2D_GEOM_SIZE
