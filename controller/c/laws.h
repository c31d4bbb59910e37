/* The control laws of thesis chapter 3, one function per equation, in the operation order of the
 * Python reference tests/controller/reference/laws.py (bit-identical results). Frames as named
 * per argument: "world" (z up), "heading" (world rotated by the yaw), "body". Forces are those a
 * leg exerts on the body at its hip unless said otherwise. */
#ifndef QC_LAWS_H
#define QC_LAWS_H

#include <stdint.h>

/* math.pi and 2 pi (exact doubles) */
#define QC_PI 3.141592653589793
#define QC_TWO_PI (2.0 * QC_PI)
/* below this spring length (m) the virtual leg has no direction and exerts no force */
#define QC_MIN_SPRING_LENGTH 1e-9

/* clip x to [-limit, limit]; NaN becomes 0 */
double qc_saturate(double x, double limit);
/* an angle (rad) mapped to [-pi, pi) as Python's (x + pi) % (2 pi) - pi */
double qc_wrap_angle(double x);
/* guard 3.9 for the n legs of the stance pair (knees rad, force_z N world z, touched/contact
 * 0 or 1, elapsed and min_stance s); all_lost: every stance leg must have lost contact */
int qc_guard_liftoff(const double *knees, double force_z, const int32_t *touched,
                     const int32_t *contact, int n, double knee_liftoff, double elapsed,
                     double min_stance, int all_lost);
/* guard 3.10 for the n legs preparing for stance */
int qc_guard_touchdown(const double *knees, const int32_t *contact, int n, double knee_touchdown);
/* T_st update of thesis §3.2.3 (s) */
double qc_measure_stance_time(double estimate, double measured, double weight, double t_min,
                              double t_max);
/* eqs. 3.12-3.13: force on the virtual hip (world, N) for r = hip - foot (world, m); returns |r| */
double qc_virtual_leg_force(const double r[3], double r0_length, double stiffness, double f[3]);
/* one stance leg's share: thrust (N) along line (world), into f (world, N) */
void qc_leg_thrust(const double line[3], double thrust, double f[3]);
/* eq. 3.18: m g z + m |v|^2 / 2 (J), height m, velocity world m/s */
double qc_energy(double mass, double gravity, double height, const double v[3]);
/* eq. 3.19: saturate(dE, max) (|r0| - |r|) c (N, world z) */
double qc_energy_force(double energy_error, double max_error, double r0_length, double length,
                       double c);
/* eqs. 3.14-3.15: k angle + d rate (N) */
double qc_attitude_force(double angle, double rate, double k, double d);
/* vertical force (N, world z) at a stance hip with body-frame signs (sx, sy) */
double qc_stance_hip_force(double sx, double sy, double f_pitch, double f_roll);
/* eqs. 3.16-3.17: HAA and HFE torques (N m) */
void qc_compensation_torques(double sx, double sy, double f_pitch, double f_roll, double length,
                             double width, double *tau_haa, double *tau_hfe);
/* eq. 3.1 along one heading axis (m) */
double qc_foot_placement(double velocity, double velocity_des, double stance_time, double k_foot,
                         double integral);
/* eq. 3.6 finished: the foot rotation beta (rad), bounded to +-max_angle */
double qc_yaw_angle(double yaw, double yaw_des, double yaw_rate, double stance_time, double k,
                    double d, double max_angle);
/* eqs. 3.4-3.5: foot target relative to the virtual hip, heading frame (m) */
void qc_placement_offset(double hip_x, double hip_y, double beta, double dx, double dy,
                         double max_offset, double *ox, double *oy);
/* joint torques (N m) with which a stance leg carries its own weight; jacobians row-major 3x3
 * (hip frame), up_body = R^T e_z */
void qc_leg_weight_torques(const double jac_foot[9], const double jac_com[9],
                           const double up_body[3], double total_mass, double leg_mass,
                           double gravity, double tau[3]);
/* eq. 3.11, torque-limited (N m) */
double qc_swing_pd(double q_des, double q, double dq, double kp, double kd, double limit);

#endif
