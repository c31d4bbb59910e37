/* Leg and body kinematics (see kinematics.h), as the Python reference
 * tests/controller/reference/kinematics.py computes them. */
#include "kinematics.h"

#include <math.h>

#include "qc_util.h"

void qc_chain_fk_jacobian(double a, double b, double c, double l0, double l1, double l2,
                          double p[3], double jac[9])
{
    QcAngles t;
    qc_angles(a, b, c, &t);
    qc_chain_fk_jacobian_at(&t, l0, l1, l2, p, jac);
}

void qc_angles(double a, double b, double c, QcAngles *t)
{
    t->sa = sin(a);
    t->ca = cos(a);
    t->sb = sin(b);
    t->cb = cos(b);
    t->sc = sin(c);
    t->cc = cos(c);
}

void qc_chain_fk_jacobian_at(const QcAngles *t, double l0, double l1, double l2, double p[3],
                             double jac[9])
{
    double sa = t->sa, ca = t->ca, sb = t->sb, cb = t->cb, sc = t->sc, cc = t->cc;
    /* sin, cos of b + c without forming b + c */
    double sbc = sb * cc + cb * sc, cbc = cb * cc - sb * sc;
    /* leg-plane coordinates (u along x, w along the abducted -z) and their derivatives */
    double u = -l1 * sb - l2 * sbc;
    double w = -l0 - l1 * cb - l2 * cbc;
    double u_b = -l1 * cb - l2 * cbc;
    double u_c = -l2 * cbc;
    double w_b = l1 * sb + l2 * sbc;
    double w_c = l2 * sbc;
    p[0] = u;
    p[1] = -sa * w;
    p[2] = ca * w;
    jac[0] = 0.0;
    jac[1] = u_b;
    jac[2] = u_c;
    jac[3] = -ca * w;
    jac[4] = -sa * w_b;
    jac[5] = -sa * w_c;
    jac[6] = -sa * w;
    jac[7] = ca * w_b;
    jac[8] = ca * w_c;
}

int qc_chain_ik(double x, double y, double z, double l0, double l1, double l2, double angles[3])
{
    double r = qc_py_hypot(y, z);
    double a = r > QC_AXIS_EPS ? atan2(y, -z) : 0.0;
    /* target relative to the HFE axis, in the leg plane (u along x, w along the abducted z) */
    double u = x, w = l0 - r;
    double d = qc_py_hypot(u, w);
    double d_hi = l1 + l2, d_lo = fabs(l1 - l2), cos_c, b, c;
    int clamped = 0;
    if (d > d_hi) {
        clamped = d - d_hi > QC_REACH_TOL;
        u = u * d_hi / d;
        w = w * d_hi / d;
        d = d_hi;
    } else if (d < d_lo) {
        clamped = d_lo - d > QC_REACH_TOL;
        if (d > 0.0) {
            u = u * d_lo / d;
            w = w * d_lo / d;
        } else {
            u = 0.0;
            w = -d_lo;
        }
        d = d_lo;
    }
    cos_c = (d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    c = acos(qc_py_min(1.0, qc_py_max(-1.0, cos_c)));
    b = atan2(-u, -w) - atan2(l2 * sin(c), l1 + l2 * cos(c));
    angles[0] = a;
    angles[1] = b;
    angles[2] = c;
    return clamped;
}

void qc_rotation(double roll, double pitch, double yaw, double r[9])
{
    QcAngles t;
    qc_angles(roll, pitch, yaw, &t);
    qc_rotation_at(&t, r);
}

void qc_rotation_at(const QcAngles *t, double r[9])
{
    double sr = t->sa, cr = t->ca, sp = t->sb, cp = t->cb, sy = t->sc, cy = t->cc;
    r[0] = cy * cp;
    r[1] = cy * sp * sr - sy * cr;
    r[2] = cy * sp * cr + sy * sr;
    r[3] = sy * cp;
    r[4] = sy * sp * sr + cy * cr;
    r[5] = sy * sp * cr - cy * sr;
    r[6] = -sp;
    r[7] = cp * sr;
    r[8] = cp * cr;
}

void qc_rotate(const double r[9], double x, double y, double z, double out[3])
{
    out[0] = r[0] * x + r[1] * y + r[2] * z;
    out[1] = r[3] * x + r[4] * y + r[5] * z;
    out[2] = r[6] * x + r[7] * y + r[8] * z;
}

void qc_rotate_back(const double r[9], double x, double y, double z, double out[3])
{
    out[0] = r[0] * x + r[3] * y + r[6] * z;
    out[1] = r[1] * x + r[4] * y + r[7] * z;
    out[2] = r[2] * x + r[5] * y + r[8] * z;
}

void qc_omega_world(double roll, double pitch, double yaw, double droll, double dpitch,
                    double dyaw, double w[3])
{
    QcAngles t;
    qc_angles(roll, pitch, yaw, &t);
    qc_omega_world_at(&t, droll, dpitch, dyaw, w);
}

void qc_omega_world_at(const QcAngles *t, double droll, double dpitch, double dyaw, double w[3])
{
    double sp = t->sb, cp = t->cb, sy = t->sc, cy = t->cc;
    w[0] = cy * cp * droll - sy * dpitch;
    w[1] = sy * cp * droll + cy * dpitch;
    w[2] = dyaw - sp * droll;
}
