/* The planar single leg's kernels: foot kinematics, the thesis's contact (eqs. 2.3, 2.5,
 * 2.6 on flat ground) and the generalized forces on its Exudyn kinematic tree
 * (plant/leg2d/contact.py, plant/leg2d/model.py).
 *
 * Tree coordinates qt (n): world x, z of the body (m), the pitch (rad) at column pitch_col
 * (-1: no pitch joint, pitch 0), then the hip and knee angles (rad) in the last two columns;
 * qt_t their rates. Link angles are measured about +y from the downward vertical. Foot
 * position, velocity and force: world (x, z) plane. Jacobians: 2 x n, row-major.
 */
#ifndef PK_LEG2D_CONTACT_H
#define PK_LEG2D_CONTACT_H

#include <stddef.h>

#include "pk_common.h"

/* geometry: link lengths hip, thigh, shank (m) */
#define PK_L_GEOM_SIZE 3
/* fewest tree coordinates: x, z, hip, knee */
#define PK_L_MIN_COORDS 4

/* Foot position pos (world x, z; m) and its Jacobian jac (2 x n) with respect to qt.
 * Columns other than x, z, the pitch, hip and knee are left as they are.
 * PK_E_COORDS if n < PK_L_MIN_COORDS, PK_E_PITCH_COLUMN unless pitch_col is -1 or in
 * 2 .. n - 3 (nothing written then). */
pk_status pkl_foot_jacobian(const double *qt, size_t n, const double geom[3], long pitch_col,
                            double pos[2], double *jac);

/* Generalized forces out_q (n, tree order) of the foot contact (contact: k_z, d_z, k_x, d_x;
 * the stored touchdown point anchor[0] (world x, m) if anchored[0]), the hip and knee torques
 * (N m) and joint damping (N m s/rad); foot position (m), velocity (m/s) and ground force on
 * the foot (N), world (x, z). jac: scratch, 2 x n, the foot Jacobian. Errors as
 * pkl_foot_jacobian. */
pk_status pkl_generalized_forces(const double *qt, const double *qt_t, size_t n,
                                 const double geom[3], long pitch_col, const double contact[4],
                                 const double anchor[1], const unsigned char anchored[1],
                                 const double torques[2], double joint_damping, double *jac,
                                 double *out_q, double out_pos[2], double out_vel[2],
                                 double out_grf[2]);

/* Store the touchdown point (where the straight path from prev to pos, world (x, z) in m,
 * crossed z = 0) when the foot reached z <= 0 without one; release it when the foot lifted
 * off; set prev to pos. Returns 1 if the anchor changed, else 0. */
int pkl_latch_anchor(const double pos[2], double prev[2], double anchor[1],
                     unsigned char anchored[1]);

#endif
