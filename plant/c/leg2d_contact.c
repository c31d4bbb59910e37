/* The planar leg's kernels (leg2d_contact.h), expression for expression in the order of the
 * numba kernels they replace (plant/leg2d/contact.py at the last commit with numba). */
#include <math.h>

#include "leg2d_contact.h"

static pk_status check_columns(size_t n, long pitch_col)
{
    if (n < PK_L_MIN_COORDS) {
        return PK_E_COORDS;
    }
    if (pitch_col != -1 && !(pitch_col >= 2 && (size_t)pitch_col + 3 <= n)) {
        return PK_E_PITCH_COLUMN;
    }
    return PK_OK;
}

/* ground reaction (fx, fz) (N) on the foot at height z (m) moving at (vx, vz) (m/s), dx (m)
 * from its touchdown point (0 while none is stored): eqs. 2.3, 2.5, 2.6 */
static void contact_force(double z, double vx, double vz, double dx, double k_z, double d_z,
                          double k_x, double d_x, double *fx, double *fz)
{
    if (z > 0.0) {  /* eq. 2.6 */
        *fx = 0.0;
        *fz = 0.0;
        return;
    }
    *fz = pk_max(0.0, -k_z * z - d_z * vz);  /* eq. 2.5 */
    *fx = -k_x * dx - d_x * vx;  /* eq. 2.3 */
}

/* pkl_foot_jacobian with checked columns */
static void foot_jacobian(const double *qt, size_t n, const double geom[3], long pitch_col,
                          double pos[2], double *jac)
{
    double *jx = jac, *jz = jac + n;  /* the rows d x_f / d qt and d z_f / d qt */
    double l0 = geom[0], l1 = geom[1], l2 = geom[2];
    double a0 = pitch_col >= 0 ? qt[pitch_col] : 0.0;
    double a1 = a0 + qt[n - 2];
    double a2 = a1 + qt[n - 1];
    double s0 = sin(a0), c0 = cos(a0);
    double s1 = sin(a1), c1 = cos(a1);
    double s2 = sin(a2), c2 = cos(a2);
    pos[0] = qt[0] - l0 * s0 - l1 * s1 - l2 * s2;
    pos[1] = qt[1] - l0 * c0 - l1 * c1 - l2 * c2;
    jx[0] = 1.0;
    jz[0] = 0.0;
    jx[1] = 0.0;
    jz[1] = 1.0;
    jx[n - 1] = -l2 * c2;
    jz[n - 1] = l2 * s2;
    jx[n - 2] = -l1 * c1 - l2 * c2;
    jz[n - 2] = l1 * s1 + l2 * s2;
    if (pitch_col >= 0) {
        jx[pitch_col] = jx[n - 2] - l0 * c0;
        jz[pitch_col] = jz[n - 2] + l0 * s0;
    }
}

pk_status pkl_foot_jacobian(const double *qt, size_t n, const double geom[3], long pitch_col,
                            double pos[2], double *jac)
{
    pk_status st = check_columns(n, pitch_col);
    if (st != PK_OK) {
        return st;
    }
    foot_jacobian(qt, n, geom, pitch_col, pos, jac);
    return PK_OK;
}

pk_status pkl_generalized_forces(const double *qt, const double *qt_t, size_t n,
                                 const double geom[3], long pitch_col, const double contact[4],
                                 const double anchor[1], const unsigned char anchored[1],
                                 const double torques[2], double joint_damping, double *jac,
                                 double *out_q, double out_pos[2], double out_vel[2],
                                 double out_grf[2])
{
    const double *jx = jac, *jz = jac + n;
    double vx = 0.0, vz = 0.0, dx, fx, fz;
    size_t j, k;
    pk_status st = check_columns(n, pitch_col);
    if (st != PK_OK) {
        return st;
    }
    foot_jacobian(qt, n, geom, pitch_col, out_pos, jac);
    for (j = 0; j < n; ++j) {
        vx += jx[j] * qt_t[j];
        vz += jz[j] * qt_t[j];
    }
    out_vel[0] = vx;
    out_vel[1] = vz;
    dx = anchored[0] ? out_pos[0] - anchor[0] : 0.0;
    contact_force(out_pos[1], vx, vz, dx, contact[0], contact[1], contact[2], contact[3], &fx,
                  &fz);
    out_grf[0] = fx;
    out_grf[1] = fz;
    for (j = 0; j < n; ++j) {
        out_q[j] = jx[j] * fx + jz[j] * fz;
    }
    for (k = 0; k < 2; ++k) {  /* hip, knee */
        j = n - 2 + k;
        out_q[j] += torques[k] - joint_damping * qt_t[j];
    }
    return PK_OK;
}

int pkl_latch_anchor(const double pos[2], double prev[2], double anchor[1],
                     unsigned char anchored[1])
{
    int changed = 0;
    double z = pos[1], x_new, z_new;
    if (z <= 0.0 && !anchored[0]) {
        double z_prev = prev[1];
        double s = z_prev > 0.0 ? z_prev / (z_prev - z) : 1.0;  /* z_prev > 0 >= z: no 0 / 0 */
        anchor[0] = prev[0] + s * (pos[0] - prev[0]);
        anchored[0] = 1;
        changed = 1;
    } else if (z > 0.0 && anchored[0]) {
        anchored[0] = 0;
        changed = 1;
    }
    x_new = pos[0];
    z_new = pos[1];
    prev[0] = x_new;
    prev[1] = z_new;
    return changed;
}
