/* The quadruped's kernels: foot kinematics and Jacobians, the ground contact of each foot
 * (eqs. 2.1, 2.3-2.6 with terrain and Coulomb friction), the generalized forces on the
 * Exudyn kinematic tree, and the bookkeeping after an inner step (touchdown points, sliding
 * anchors, the touchdown split). Physics and parameters: plant/quadruped/contact.py and
 * plant/quadruped/ground.py.
 *
 * Tree coordinates qt (18): world x, y, z of the body CoG (m), yaw, pitch, roll (rad; body to
 * world R = Rz(yaw) Ry(pitch) Rx(roll)), then HAA, HFE, KFE (rad) of the legs FL, FR, RL, RR;
 * qt_t their rates. Foot positions, velocities, forces, anchors (touchdown points): world
 * frame, (x, y, z) per leg in the leg order. Boolean arrays are bytes, nonzero = true.
 *
 * Packed arrays (PK_Q_* layouts, shared with the Python side through the extension module):
 * par = geometry (4 hip offsets in the body frame, m; hip, thigh, shank lengths, m), contact
 * k_z (N/m), d_z (N s/m), k_xy (N/m), d_xy (N s/m), joint damping (N m s/rad), then the packed
 * ground (terrain.h); inp = joint torques (12, N m, thesis joint order), body force (3, N) and
 * torque (3, N m) at the CoG, world frame; out = generalized forces (18, tree order), foot
 * positions, velocities (m/s), ground forces on the feet (N) (12 each), foot heights above the
 * terrain (4, m), slip velocities (12, m/s), slipping flags (4, 1.0 = slipping).
 */
#ifndef PK_QUADRUPED_CONTACT_H
#define PK_QUADRUPED_CONTACT_H

#include <stddef.h>

#include "pk_common.h"

#define PK_Q_N_COORDS 18
#define PK_Q_N_LEGS 4
/* base coordinates (x, y, z, yaw, pitch, roll), joints per leg, joints */
#define PK_Q_N_BASE 6
#define PK_Q_LEG_JOINTS 3
#define PK_Q_N_JOINTS (PK_Q_LEG_JOINTS * PK_Q_N_LEGS)
/* tree-order indices of the base coordinates */
enum { PK_Q_TX = 0, PK_Q_TY, PK_Q_TZ, PK_Q_TYAW, PK_Q_TPITCH, PK_Q_TROLL };
/* sizes and offsets of the packed arrays */
enum {
    PK_Q_GEOM_LENGTHS = 4 * 3,  /* geom: the hip offsets, then hip, thigh, shank lengths */
    PK_Q_GEOM_SIZE = PK_Q_GEOM_LENGTHS + 3,
    PK_Q_PAR_SIZE = PK_Q_GEOM_SIZE + 4 + 1,  /* then the packed ground */
    PK_Q_INP_SIZE = 12 + 6,
    PK_Q_O_POS = 18, PK_Q_O_VEL = 30, PK_Q_O_GRF = 42, PK_Q_O_GAP = 54, PK_Q_O_SLIP = 58,
    PK_Q_O_SLIPPING = 70,
    PK_Q_OUT_SIZE = 74
};
/* pkq_finish_step results other than a split fraction */
#define PK_Q_STEP_DONE 2.0
#define PK_Q_STATE_NOT_SANE (-1.0)
/* a touchdown this close to either end of an inner step (fraction of it) is not split off */
#define PK_Q_SPLIT_MARGIN 1e-6

/* Foot positions pos (4 x 3, world, m) and their Jacobians jac (4 x 3 x 9, row-major) with
 * respect to the tree coordinates: for each foot the columns x, y, z, yaw, pitch, roll and
 * the HAA, HFE, KFE of its leg. geom: PK_Q_GEOM_SIZE doubles of par. */
void pkq_foot_jacobians(const double qt[18], const double geom[15], double pos[12],
                        double jac[108]);

/* Terrain height and unit normal at world (x, y): out = (h, nx, ny, nz). */
pk_status pkq_terrain(const double *gv, size_t n_gv, double x, double y, double out[4]);

/* Height of the world point (x, y, z) above the terrain (m). */
pk_status pkq_gap(const double *gv, size_t n_gv, double x, double y, double z, double *gap);

/* Ground force f (N) on one foot at p (m) moving at v (m/s), its tangential velocity v_slip
 * (m/s, zero out of contact), its height above the terrain *gap (m) and whether it slips
 * (*slipping: 1 if its tangential force was cut to the Coulomb limit mu f_n). anchor: the
 * touchdown point (m), used if anchored. contact: k_z, d_z, k_xy, d_xy. World frame. */
pk_status pkq_foot_force(const double *gv, size_t n_gv, const double contact[4],
                         const double p[3], const double v[3], const double anchor[3],
                         int anchored, double f[3], double v_slip[3], double *gap,
                         int *slipping);

/* Where the straight path from prev to pos (m, the foot in the last step) crossed the
 * terrain, written into anchor (m, z on the terrain); *s: the fraction of the path.
 * PK_E_ZERO_DIVISION (nothing written) if prev is above the terrain at the height of pos. */
pk_status pkq_touchdown_point(const double *gv, size_t n_gv, const double prev[3],
                              const double pos[3], double anchor[3], double *s);

/* Move a slipping foot's anchor (m) so that its spring alone is at the Coulomb limit: to
 * p + (1 / k_xy) f_t with f_t the tangential part of the foot's force f (N); at p if
 * k_xy <= 0. */
pk_status pkq_slide_anchor(const double *gv, size_t n_gv, const double contact[4],
                           const double p[3], const double f[3], double anchor[3]);

/* Generalized forces (out[0..17], tree order) of contact, joint torques, joint damping and the
 * body wrench, and every other output of out (layout above). par has n_par doubles. */
pk_status pkq_packed_forces(const double qt[18], const double qt_t[18], const double *par,
                            size_t n_par, const double inp[18], const double anchors[12],
                            const unsigned char anchored[4], double out[74]);

/* Store the touchdown point of every foot that reached the ground (gaps <= 0) without one,
 * release the anchors of lifted feet, set prev to pos; *changed: 1 if any anchor changed. */
pk_status pkq_latch_anchors(const double *gv, size_t n_gv, const double pos[12],
                            const double gaps[4], double prev[12], double anchors[12],
                            unsigned char anchored[4], int *changed);

/* pkq_slide_anchor for every anchored foot whose out slipping flag is set; *moved: 1 if any.
 * out: the packed outputs (foot positions and forces are read). */
pk_status pkq_slide_anchors(const double *gv, size_t n_gv, const double contact[4],
                            const double out[74], double anchors[12],
                            const unsigned char anchored[4], int *moved);

/* Where in the last inner step the first foot reached the ground, as a fraction of the step
 * (smallest over the feet above the ground at prev, without an anchor, at or below it now:
 * gaps <= 0); PK_Q_STEP_DONE if none. */
pk_status pkq_touchdown_fraction(const double *gv, size_t n_gv, const double prev[12],
                                 const double gaps[4], const unsigned char anchored[4],
                                 double *s);

/* Everything after an inner step: *result = PK_Q_STATE_NOT_SANE (nothing changed) if the
 * state is not sane (pk_state_is_sane); with split, a touchdown inside the step away from its
 * ends as its fraction of the step (outputs evaluated, nothing stored); else the outputs at the
 * new state with the anchors latched and slid (evaluated again after each change) and
 * PK_Q_STEP_DONE. max_position (m), max_velocity (m/s, rad/s): pk_state_is_sane. */
pk_status pkq_finish_step(const double qt[18], const double qt_t[18], const double *par,
                          size_t n_par, const double inp[18], double anchors[12],
                          unsigned char anchored[4], double prev[12], double max_position,
                          double max_velocity, double out[74], int split, double *result);

/* The plant's outputs from the packed ones: q, dq (thesis order: roll and yaw swapped back),
 * contact flags (gap <= 0, eq. 2.6), ground forces, foot positions, slip velocities (12 each,
 * world frame) and slipping flags. */
void pkq_write_outputs(const double qt[18], const double qt_t[18], const double out[74],
                       double q[18], double dq[18], unsigned char contact[4], double grf[12],
                       double p_foot[12], double v_slip[12], unsigned char slipping[4]);

#endif
