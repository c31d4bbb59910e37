/* Leg and body kinematics of the Python reference tests/controller/reference/kinematics.py, one leg
 * or one body at a time, in the operation order of the Python functions (bit-identical results).
 *
 * Frames: world (z up); body (origin at the main-body CoG, x forward, y left, z up), with
 * p_world = p_cog + R p_body, R = Rz(yaw) Ry(pitch) Rx(roll); hip frame: body-aligned axes at
 * the leg's HAA joint. Leg chain (thesis §3.1.2) for joint angles (a, b, c) = (HAA, HFE, KFE)
 * and link lengths (l0, l1, l2) = (hip, thigh, shank). 3x3 matrices are row-major double[9]. */
#ifndef QC_KINEMATICS_H
#define QC_KINEMATICS_H

/* a foot this close to the HAA axis (m) has no defined HAA angle; IK then returns HAA = 0 */
#define QC_AXIS_EPS 1e-12
/* a target this far beyond the reach shell (m) counts as outside the workspace */
#define QC_REACH_TOL 1e-12

/* sines and cosines of three angles (a, b, c): a leg's (HAA, HFE, KFE) or the body's (roll,
 * pitch, yaw). The functions named *_at take them precomputed, so that one sample computes each
 * sine once; libm's sin and cos give the same bits however often they are called, so the
 * results equal those of the functions that take the angles (which the Python code is). */
typedef struct QcAngles {
    double sa, ca, sb, cb, sc, cc;
} QcAngles;

void qc_angles(double a, double b, double c, QcAngles *t);

/* end point p (hip frame, m) and Jacobian jac = dp/d(a, b, c) (eq. 3.8, m/rad) of the chain */
void qc_chain_fk_jacobian(double a, double b, double c, double l0, double l1, double l2,
                          double p[3], double jac[9]);
void qc_chain_fk_jacobian_at(const QcAngles *t, double l0, double l1, double l2, double p[3],
                             double jac[9]);
/* joint angles (rad) putting the chain's end at (x, y, z) (hip frame, m): knee forwards,
 * a = atan2(y, -z); a target outside the reach shell is moved onto it (returns 1, else 0) */
int qc_chain_ik(double x, double y, double z, double l0, double l1, double l2, double angles[3]);
/* R = Rz(yaw) Ry(pitch) Rx(roll), body to world */
void qc_rotation(double roll, double pitch, double yaw, double r[9]);
void qc_rotation_at(const QcAngles *attitude, double r[9]);
/* R v: a body-frame vector in world axes */
void qc_rotate(const double r[9], double x, double y, double z, double out[3]);
/* R^T v: a world-frame vector in body axes */
void qc_rotate_back(const double r[9], double x, double y, double z, double out[3]);
/* angular velocity of the body in the world frame from the Euler-angle rates (rad/s) */
void qc_omega_world(double roll, double pitch, double yaw, double droll, double dpitch,
                    double dyaw, double w[3]);
void qc_omega_world_at(const QcAngles *attitude, double droll, double dpitch, double dyaw,
                       double w[3]);

#endif
