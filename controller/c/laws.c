/* The control laws of thesis chapter 3 (see laws.h), each in the operation order of its
 * namesake in tests/controller/reference/laws.py. */
#include "laws.h"

#include <math.h>

#include "qc_util.h"

double qc_saturate(double x, double limit)
{
    if (x > limit) {
        return limit;
    }
    if (x < -limit) {
        return -limit;
    }
    return x == x ? x : 0.0;
}

double qc_wrap_angle(double x) { return qc_py_mod(x + QC_PI, QC_TWO_PI) - QC_PI; }

int qc_guard_liftoff(const double *knees, double force_z, const int32_t *touched,
                     const int32_t *contact, int n, double knee_liftoff, double elapsed,
                     double min_stance, int all_lost)
{
    int i, n_lost = 0;
    if (elapsed < min_stance) {
        return 0;
    }
    if (force_z < 0.0) {
        return 1;
    }
    for (i = 0; i < n; i++) {
        if (knees[i] < knee_liftoff) {
            return 1;
        }
    }
    for (i = 0; i < n; i++) {
        n_lost += touched[i] && !contact[i]; /* touched since this stance began, now not */
    }
    return all_lost ? n_lost == n : n_lost > 0;
}

int qc_guard_touchdown(const double *knees, const int32_t *contact, int n, double knee_touchdown)
{
    int i, flexed = 0, any_contact = 0;
    for (i = 0; i < n; i++) {
        flexed = flexed || knees[i] >= knee_touchdown;
        any_contact = any_contact || contact[i];
    }
    return flexed && any_contact;
}

double qc_measure_stance_time(double estimate, double measured, double weight, double t_min,
                              double t_max)
{
    double m = measured == measured ? qc_py_min(t_max, qc_py_max(t_min, measured)) : estimate;
    return (1.0 - weight) * estimate + weight * m;
}

double qc_virtual_leg_force(const double r[3], double r0_length, double stiffness, double f[3])
{
    double length = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), s;
    if (length < QC_MIN_SPRING_LENGTH) {
        f[0] = f[1] = f[2] = 0.0;
        return length;
    }
    s = stiffness * (r0_length - length) / length;
    f[0] = s * r[0];
    f[1] = s * r[1];
    f[2] = s * r[2];
    return length;
}

void qc_leg_thrust(const double line[3], double thrust, double f[3])
{
    double n = sqrt(line[0] * line[0] + line[1] * line[1] + line[2] * line[2]), s;
    if (n < QC_MIN_SPRING_LENGTH) {
        f[0] = f[1] = f[2] = 0.0;
        return;
    }
    s = thrust / n;
    f[0] = s * line[0];
    f[1] = s * line[1];
    f[2] = s * line[2];
}

double qc_energy(double mass, double gravity, double height, const double v[3])
{
    double v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    return mass * gravity * height + 0.5 * mass * v2;
}

double qc_energy_force(double energy_error, double max_error, double r0_length, double length,
                       double c)
{
    return qc_saturate(energy_error, max_error) * (r0_length - length) * c;
}

double qc_attitude_force(double angle, double rate, double k, double d)
{
    return k * angle + d * rate;
}

double qc_stance_hip_force(double sx, double sy, double f_pitch, double f_roll)
{
    return sx * f_pitch - sy * f_roll;
}

void qc_compensation_torques(double sx, double sy, double f_pitch, double f_roll, double length,
                             double width, double *tau_haa, double *tau_hfe)
{
    double s = sx * sy;
    *tau_haa = s * width * f_pitch / 2.0;
    *tau_hfe = s * length * f_roll / 2.0;
}

double qc_foot_placement(double velocity, double velocity_des, double stance_time, double k_foot,
                         double integral)
{
    return 0.5 * velocity * stance_time + k_foot * (velocity - velocity_des) + integral;
}

double qc_yaw_angle(double yaw, double yaw_des, double yaw_rate, double stance_time, double k,
                    double d, double max_angle)
{
    double beta = 0.5 * yaw_rate * stance_time - (k * qc_wrap_angle(yaw_des - yaw) - d * yaw_rate);
    return qc_saturate(beta, max_angle);
}

void qc_placement_offset(double hip_x, double hip_y, double beta, double dx, double dy,
                         double max_offset, double *ox, double *oy)
{
    double n = sqrt(dx * dx + dy * dy), cb, sb;
    if (n > max_offset) {
        dx = dx * max_offset / n;
        dy = dy * max_offset / n;
    }
    cb = cos(beta);
    sb = sin(beta);
    *ox = cb * hip_x - sb * hip_y + dx;
    *oy = sb * hip_x + cb * hip_y + dy;
}

void qc_leg_weight_torques(const double jac_foot[9], const double jac_com[9],
                           const double up_body[3], double total_mass, double leg_mass,
                           double gravity, double tau[3])
{
    int j;
    for (j = 0; j < 3; j++) {
        tau[j] = gravity * ((total_mass * jac_com[j] - leg_mass * jac_foot[j]) * up_body[0]
                            + (total_mass * jac_com[3 + j] - leg_mass * jac_foot[3 + j]) * up_body[1]
                            + (total_mass * jac_com[6 + j] - leg_mass * jac_foot[6 + j]) * up_body[2]);
    }
}

double qc_swing_pd(double q_des, double q, double dq, double kp, double kd, double limit)
{
    return qc_saturate(kp * (q_des - q) - kd * dq, limit);
}
