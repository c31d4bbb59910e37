/* The quadruped's kernels (quadruped_contact.h), expression for expression in the order of
 * the numba kernels they replace (plant/quadruped/contact.py at the last commit with numba):
 * no term is dropped or regrouped, not even a product with a constant 0 or 1, since each one
 * decides a sign of zero or a rounding. */
#include <math.h>

#include "quadruped_contact.h"
#include "terrain.h"

/* the packed ground starts after the geometry, contact and joint damping */
#define PAR_GROUND PK_Q_PAR_SIZE
#define PAR_CONTACT PK_Q_GEOM_SIZE
#define PAR_DAMPING (PK_Q_GEOM_SIZE + 4)
/* offsets in inp: joint torques, body wrench */
#define INP_WRENCH PK_Q_N_JOINTS
/* Jacobian columns per foot, entries per foot */
#define JAC_COLS (PK_Q_N_BASE + PK_Q_LEG_JOINTS)
#define JAC_FOOT (3 * JAC_COLS)

/* R = Rz(yaw) Ry(pitch) Rx(roll), row-major (body to world). */
static void rot_zyx(double yaw, double pitch, double roll, double R[9])
{
    double cy = cos(yaw), sy = sin(yaw);
    double cp = cos(pitch), sp = sin(pitch);
    double cr = cos(roll), sr = sin(roll);
    R[0] = cy * cp;
    R[1] = cy * sp * sr - sy * cr;
    R[2] = cy * sp * cr + sy * sr;
    R[3] = sy * cp;
    R[4] = sy * sp * sr + cy * cr;
    R[5] = sy * sp * cr - cy * sr;
    R[6] = -sp;
    R[7] = cp * sr;
    R[8] = cp * cr;
}

/* out = R (x, y, z) */
static void mv(const double R[9], double x, double y, double z, double out[3])
{
    out[0] = R[0] * x + R[1] * y + R[2] * z;
    out[1] = R[3] * x + R[4] * y + R[5] * z;
    out[2] = R[6] * x + R[7] * y + R[8] * z;
}

/* column col of one foot's 3 x 9 Jacobian = a x b */
static void set_cross(double jac_foot[27], int col, double a0, double a1, double a2, double b0,
                      double b1, double b2)
{
    jac_foot[0 * JAC_COLS + col] = a1 * b2 - a2 * b1;
    jac_foot[1 * JAC_COLS + col] = a2 * b0 - a0 * b2;
    jac_foot[2 * JAC_COLS + col] = a0 * b1 - a1 * b0;
}

void pkq_foot_jacobians(const double qt[18], const double geom[15], double pos[12],
                        double jac[108])
{
    double yaw = qt[PK_Q_TYAW], pitch = qt[PK_Q_TPITCH], roll = qt[PK_Q_TROLL];
    double R[9];
    double cy, sy, cp, sp, l_hip, l_thigh, l_shank, bx, by, bz;
    int i, a, b;
    rot_zyx(yaw, pitch, roll, R);
    cy = cos(yaw);
    sy = sin(yaw);
    cp = cos(pitch);
    sp = sin(pitch);
    l_hip = geom[PK_Q_GEOM_LENGTHS];
    l_thigh = geom[PK_Q_GEOM_LENGTHS + 1];
    l_shank = geom[PK_Q_GEOM_LENGTHS + 2];
    bx = qt[PK_Q_TX];
    by = qt[PK_Q_TY];
    bz = qt[PK_Q_TZ];
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        const double *joints = qt + PK_Q_N_BASE + PK_Q_LEG_JOINTS * i;  /* HAA, HFE, KFE */
        double haa = joints[0], hfe = joints[1], kfe = joints[2];
        double ca = cos(haa), sa = sin(haa);
        double c1 = cos(hfe), s1 = sin(hfe);
        double c12 = cos(hfe + kfe), s12 = sin(hfe + kfe);
        /* body-frame vectors from the HAA joint: the leg is planar (x, z) in the HAA frame and
         * Rx(haa) maps (vx, 0, vz) to (vx, -sa vz, ca vz) */
        double th_x = -l_thigh * s1, th_z = -l_thigh * c1;
        double sh_x = -l_shank * s12, sh_z = -l_shank * c12;
        double hfe_b[3], knee_b[3], foot_b[3], h[3], f[3], e1[3], k[3], ay[3];
        double r0, r1, r2;
        double *jf = jac + JAC_FOOT * i;
        hfe_b[0] = 0.0;
        hfe_b[1] = l_hip * sa;
        hfe_b[2] = -l_hip * ca;
        knee_b[0] = th_x;
        knee_b[1] = hfe_b[1] - sa * th_z;
        knee_b[2] = hfe_b[2] + ca * th_z;
        foot_b[0] = knee_b[0] + sh_x;
        foot_b[1] = knee_b[1] - sa * sh_z;
        foot_b[2] = knee_b[2] + ca * sh_z;
        /* world frame: hip offset, foot, HFE joint, knee (from the HAA joint) */
        mv(R, geom[3 * i], geom[3 * i + 1], geom[3 * i + 2], h);
        mv(R, foot_b[0], foot_b[1], foot_b[2], f);
        mv(R, hfe_b[0], hfe_b[1], hfe_b[2], e1);
        mv(R, knee_b[0], knee_b[1], knee_b[2], k);
        /* foot relative to the base */
        r0 = h[0] + f[0];
        r1 = h[1] + f[1];
        r2 = h[2] + f[2];
        pos[3 * i] = bx + r0;
        pos[3 * i + 1] = by + r1;
        pos[3 * i + 2] = bz + r2;
        for (a = 0; a < 3; ++a) {
            for (b = 0; b < 3; ++b) {
                jf[a * JAC_COLS + b] = a == b ? 1.0 : 0.0;
            }
        }
        /* Euler joints: yaw about z, pitch about Rz e_y, roll about Rz Ry e_x */
        set_cross(jf, 3, 0.0, 0.0, 1.0, r0, r1, r2);
        set_cross(jf, 4, -sy, cy, 0.0, r0, r1, r2);
        set_cross(jf, 5, cy * cp, sy * cp, -sp, r0, r1, r2);
        /* leg joints: HAA about body x; HFE and KFE about Rx(haa) e_y */
        mv(R, 0.0, ca, sa, ay);
        set_cross(jf, 6, R[0], R[3], R[6], f[0], f[1], f[2]);
        set_cross(jf, 7, ay[0], ay[1], ay[2], f[0] - e1[0], f[1] - e1[1], f[2] - e1[2]);
        set_cross(jf, 8, ay[0], ay[1], ay[2], f[0] - k[0], f[1] - k[1], f[2] - k[2]);
    }
}

pk_status pkq_terrain(const double *gv, size_t n_gv, double x, double y, double out[4])
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    pk_terrain_at(gv, x, y, &out[0], &out[1]);
    return PK_OK;
}

pk_status pkq_gap(const double *gv, size_t n_gv, double x, double y, double z, double *gap)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    *gap = pk_gap_at(gv, x, y, z);
    return PK_OK;
}

/* pkq_foot_force on a checked ground */
static void foot_force(const double *gv, const double contact[4], const double p[3],
                       const double v[3], const double anchor[3], int anchored, double f[3],
                       double v_slip[3], double *gap, int *slipping_out)
{
    double h, n[3], g, k_z, d_z, k_xy, d_xy, delta, vn, fn, dx, dy, dz, mu;
    double vt0, vt1, vt2, ft0, ft1, ft2;
    int slipping;
    pk_terrain_at(gv, p[0], p[1], &h, n);
    g = p[2] - h;
    f[0] = f[1] = f[2] = 0.0;
    v_slip[0] = v_slip[1] = v_slip[2] = 0.0;
    if (!(g <= 0.0)) {  /* eq. 2.6 */
        *gap = g;
        *slipping_out = 0;
        return;
    }
    k_z = contact[0];
    d_z = contact[1];
    k_xy = contact[2];
    d_xy = contact[3];
    delta = -g * n[2];  /* penetration along the normal (m) */
    vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    if (gv[PK_G_LAW] == PK_LINEAR) {
        fn = pk_max(0.0, k_z * delta - d_z * vn);  /* eq. 2.5 */
    } else {
        double dn = pow(delta, gv[PK_G_N]);
        fn = pk_max(0.0, dn * (gv[PK_G_KN] - gv[PK_G_LAMBDA] * vn));  /* eq. 2.1 */
    }
    dx = anchored ? p[0] - anchor[0] : 0.0;
    dy = anchored ? p[1] - anchor[1] : 0.0;
    dz = anchored ? p[2] - anchor[2] : 0.0;
    if (n[2] == 1.0) {  /* level ground: the thesis's expressions, operation for operation */
        vt0 = v[0];
        vt1 = v[1];
        vt2 = 0.0;
        ft0 = -k_xy * dx - d_xy * vt0;  /* eq. 2.3 */
        ft1 = -k_xy * dy - d_xy * vt1;  /* eq. 2.4 */
        ft2 = 0.0;
    } else {  /* the same in the tangent plane */
        double dd = dx * n[0] + dy * n[1] + dz * n[2];
        vt0 = v[0] - vn * n[0];
        vt1 = v[1] - vn * n[1];
        vt2 = v[2] - vn * n[2];
        ft0 = -k_xy * (dx - dd * n[0]) - d_xy * vt0;
        ft1 = -k_xy * (dy - dd * n[1]) - d_xy * vt1;
        ft2 = -k_xy * (dz - dd * n[2]) - d_xy * vt2;
    }
    slipping = 0;
    mu = gv[PK_G_MU];
    if (mu < INFINITY) {
        double mag = sqrt(ft0 * ft0 + ft1 * ft1 + ft2 * ft2);
        double limit = mu * fn;
        if (mag > limit) {  /* mu >= 0 and fn >= 0: mag > 0 */
            double scale = limit / mag;
            ft0 = ft0 * scale;
            ft1 = ft1 * scale;
            ft2 = ft2 * scale;
            slipping = 1;
        }
    }
    if (n[2] == 1.0) {
        f[0] = ft0;
        f[1] = ft1;
        f[2] = fn;
    } else {
        f[0] = ft0 + fn * n[0];
        f[1] = ft1 + fn * n[1];
        f[2] = ft2 + fn * n[2];
    }
    v_slip[0] = vt0;
    v_slip[1] = vt1;
    v_slip[2] = vt2;
    *gap = g;
    *slipping_out = slipping;
}

pk_status pkq_foot_force(const double *gv, size_t n_gv, const double contact[4],
                         const double p[3], const double v[3], const double anchor[3],
                         int anchored, double f[3], double v_slip[3], double *gap,
                         int *slipping)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    foot_force(gv, contact, p, v, anchor, anchored, f, v_slip, gap, slipping);
    return PK_OK;
}

/* pkq_touchdown_point on a checked ground */
static pk_status touchdown_point(const double *gv, const double prev[3], const double pos[3],
                                 double anchor[3], double *s_out)
{
    double g0 = pk_gap_at(gv, prev[0], prev[1], prev[2]);
    double g1 = pk_gap_at(gv, pos[0], pos[1], pos[2]);
    double s = 1.0, h, n[3];
    if (g0 > 0.0) {
        double d = g0 - g1;
        if (d == 0.0) {
            return PK_E_ZERO_DIVISION;
        }
        s = g0 / d;
    }
    anchor[0] = prev[0] + s * (pos[0] - prev[0]);
    anchor[1] = prev[1] + s * (pos[1] - prev[1]);
    pk_terrain_at(gv, anchor[0], anchor[1], &h, n);
    anchor[2] = h;
    *s_out = s;
    return PK_OK;
}

pk_status pkq_touchdown_point(const double *gv, size_t n_gv, const double prev[3],
                              const double pos[3], double anchor[3], double *s)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    return touchdown_point(gv, prev, pos, anchor, s);
}

/* pkq_slide_anchor on a checked ground */
static void slide_anchor(const double *gv, const double contact[4], const double p[3],
                         const double f[3], double anchor[3])
{
    double h, n[3], fn, t0, t1, t2, k_xy, c;
    pk_terrain_at(gv, p[0], p[1], &h, n);
    fn = f[0] * n[0] + f[1] * n[1] + f[2] * n[2];
    t0 = f[0] - fn * n[0];
    t1 = f[1] - fn * n[1];
    t2 = f[2] - fn * n[2];
    k_xy = contact[2];
    c = k_xy > 0.0 ? 1.0 / k_xy : 0.0;
    anchor[0] = p[0] + c * t0;
    anchor[1] = p[1] + c * t1;
    anchor[2] = p[2] + c * t2;
}

pk_status pkq_slide_anchor(const double *gv, size_t n_gv, const double contact[4],
                           const double p[3], const double f[3], double anchor[3])
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    slide_anchor(gv, contact, p, f, anchor);
    return PK_OK;
}

/* pkq_packed_forces on a checked ground (the numba kernel's generalized_forces) */
static void packed_forces(const double qt[18], const double qt_t[18], const double *par,
                          const double inp[18], const double anchors[12],
                          const unsigned char anchored[4], double out[74])
{
    const double *geom = par, *contact = par + PAR_CONTACT, *ground = par + PAR_GROUND;
    const double joint_damping = par[PAR_DAMPING];
    const double *torques = inp, *wrench = inp + INP_WRENCH;
    double *out_q = out, *out_pos = out + PK_Q_O_POS, *out_vel = out + PK_Q_O_VEL;
    double *out_grf = out + PK_Q_O_GRF, *out_gap = out + PK_Q_O_GAP;
    double *out_slip = out + PK_Q_O_SLIP, *out_slipping = out + PK_Q_O_SLIPPING;
    double jac[PK_Q_N_LEGS * JAC_FOOT];
    double yaw, pitch, cy, sy, cp, sp;
    int i, j, k;
    pkq_foot_jacobians(qt, geom, out_pos, jac);
    for (j = 0; j < PK_Q_N_COORDS; ++j) {
        out_q[j] = 0.0;
    }
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        const double *jf = jac + JAC_FOOT * i;
        /* the tree columns of this foot's Jacobian: the base, then its leg's joints */
        const int leg = PK_Q_N_BASE + PK_Q_LEG_JOINTS * i;
        const int cols[JAC_COLS] = {0, 1, 2, 3, 4, 5, leg, leg + 1, leg + 2};
        double g, fx, fy, fz;
        int slipping;
        for (k = 0; k < 3; ++k) {
            double acc = 0.0;
            for (j = 0; j < JAC_COLS; ++j) {
                acc += jf[k * JAC_COLS + j] * qt_t[cols[j]];
            }
            out_vel[3 * i + k] = acc;
        }
        foot_force(ground, contact, out_pos + 3 * i, out_vel + 3 * i, anchors + 3 * i,
                   anchored[i] != 0, out_grf + 3 * i, out_slip + 3 * i, &g, &slipping);
        out_gap[i] = g;
        out_slipping[i] = slipping ? 1.0 : 0.0;
        fx = out_grf[3 * i];
        fy = out_grf[3 * i + 1];
        fz = out_grf[3 * i + 2];
        for (j = 0; j < JAC_COLS; ++j) {
            out_q[cols[j]] += jf[j] * fx + jf[JAC_COLS + j] * fy + jf[2 * JAC_COLS + j] * fz;
        }
    }
    for (j = 0; j < PK_Q_N_JOINTS; ++j) {
        out_q[PK_Q_N_BASE + j] += torques[j] - joint_damping * qt_t[PK_Q_N_BASE + j];
    }
    /* body wrench: force on the translational joints, torque projected on the Euler joint
     * axes */
    yaw = qt[PK_Q_TYAW];
    pitch = qt[PK_Q_TPITCH];
    cy = cos(yaw);
    sy = sin(yaw);
    cp = cos(pitch);
    sp = sin(pitch);
    out_q[PK_Q_TX] += wrench[0];
    out_q[PK_Q_TY] += wrench[1];
    out_q[PK_Q_TZ] += wrench[2];
    out_q[PK_Q_TYAW] += wrench[5];
    out_q[PK_Q_TPITCH] += -sy * wrench[3] + cy * wrench[4];
    out_q[PK_Q_TROLL] += cy * cp * wrench[3] + sy * cp * wrench[4] - sp * wrench[5];
}

static pk_status check_par(const double *par, size_t n_par)
{
    if (n_par < PK_Q_PAR_SIZE) {
        return PK_E_GROUND_SIZE;
    }
    return pk_ground_check(par + PAR_GROUND, n_par - PAR_GROUND);
}

pk_status pkq_packed_forces(const double qt[18], const double qt_t[18], const double *par,
                            size_t n_par, const double inp[18], const double anchors[12],
                            const unsigned char anchored[4], double out[74])
{
    pk_status st = check_par(par, n_par);
    if (st != PK_OK) {
        return st;
    }
    packed_forces(qt, qt_t, par, inp, anchors, anchored, out);
    return PK_OK;
}

/* pkq_latch_anchors on a checked ground */
static pk_status latch_anchors(const double *gv, const double pos[12], const double gaps[4],
                               double prev[12], double anchors[12], unsigned char anchored[4],
                               int *changed_out)
{
    int i, k, changed = 0;
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        if (gaps[i] <= 0.0 && !anchored[i]) {
            double s;
            pk_status st = touchdown_point(gv, prev + 3 * i, pos + 3 * i, anchors + 3 * i, &s);
            if (st != PK_OK) {
                return st;
            }
            anchored[i] = 1;
            changed = 1;
        } else if (gaps[i] > 0.0 && anchored[i]) {
            anchored[i] = 0;
            changed = 1;
        }
        for (k = 0; k < 3; ++k) {
            prev[3 * i + k] = pos[3 * i + k];
        }
    }
    *changed_out = changed;
    return PK_OK;
}

pk_status pkq_latch_anchors(const double *gv, size_t n_gv, const double pos[12],
                            const double gaps[4], double prev[12], double anchors[12],
                            unsigned char anchored[4], int *changed)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    return latch_anchors(gv, pos, gaps, prev, anchors, anchored, changed);
}

/* pkq_slide_anchors on a checked ground */
static int slide_anchors(const double *gv, const double contact[4], const double out[74],
                         double anchors[12], const unsigned char anchored[4])
{
    int i, moved = 0;
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        if (out[PK_Q_O_SLIPPING + i] != 0.0 && anchored[i]) {
            slide_anchor(gv, contact, out + PK_Q_O_POS + 3 * i, out + PK_Q_O_GRF + 3 * i,
                         anchors + 3 * i);
            moved = 1;
        }
    }
    return moved;
}

pk_status pkq_slide_anchors(const double *gv, size_t n_gv, const double contact[4],
                            const double out[74], double anchors[12],
                            const unsigned char anchored[4], int *moved)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    *moved = slide_anchors(gv, contact, out, anchors, anchored);
    return PK_OK;
}

/* pkq_touchdown_fraction on a checked ground */
static double touchdown_fraction(const double *gv, const double prev[12], const double gaps[4],
                                 const unsigned char anchored[4])
{
    double s_min = PK_Q_STEP_DONE;
    int i;
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        double z1 = gaps[i], z0;
        if (z1 > 0.0 || anchored[i]) {
            continue;
        }
        z0 = pk_gap_at(gv, prev[3 * i], prev[3 * i + 1], prev[3 * i + 2]);
        if (z0 > 0.0) {
            double s = z0 / (z0 - z1);  /* z0 > 0 >= z1 (or z1 NaN): never 0 / 0 */
            if (s < s_min) {
                s_min = s;
            }
        }
    }
    return s_min;
}

pk_status pkq_touchdown_fraction(const double *gv, size_t n_gv, const double prev[12],
                                 const double gaps[4], const unsigned char anchored[4],
                                 double *s)
{
    pk_status st = pk_ground_check(gv, n_gv);
    if (st != PK_OK) {
        return st;
    }
    *s = touchdown_fraction(gv, prev, gaps, anchored);
    return PK_OK;
}

pk_status pkq_finish_step(const double qt[18], const double qt_t[18], const double *par,
                          size_t n_par, const double inp[18], double anchors[12],
                          unsigned char anchored[4], double prev[12], double max_position,
                          double max_velocity, double out[74], int split, double *result)
{
    const double *ground = par + PAR_GROUND;
    const double *pos = out + PK_Q_O_POS, *gaps = out + PK_Q_O_GAP;
    int sane, changed;
    pk_status st = check_par(par, n_par);
    if (st != PK_OK) {
        return st;
    }
    st = pk_state_is_sane(qt, qt_t, PK_Q_N_COORDS, max_position, max_velocity, &sane);
    if (st != PK_OK) {
        return st;
    }
    if (!sane) {
        *result = PK_Q_STATE_NOT_SANE;
        return PK_OK;
    }
    packed_forces(qt, qt_t, par, inp, anchors, anchored, out);
    if (split) {
        double s = touchdown_fraction(ground, prev, gaps, anchored);
        if (PK_Q_SPLIT_MARGIN < s && s < 1.0 - PK_Q_SPLIT_MARGIN) {
            *result = s;
            return PK_OK;
        }
    }
    st = latch_anchors(ground, pos, gaps, prev, anchors, anchored, &changed);
    if (st != PK_OK) {
        return st;
    }
    if (changed) {
        packed_forces(qt, qt_t, par, inp, anchors, anchored, out);
    }
    if (slide_anchors(ground, par + PAR_CONTACT, out, anchors, anchored)) {
        packed_forces(qt, qt_t, par, inp, anchors, anchored, out);
    }
    *result = PK_Q_STEP_DONE;
    return PK_OK;
}

void pkq_write_outputs(const double qt[18], const double qt_t[18], const double out[74],
                       double q[18], double dq[18], unsigned char contact[4], double grf[12],
                       double p_foot[12], double v_slip[12], unsigned char slipping[4])
{
    int i, j, k;
    for (j = 0; j < PK_Q_N_COORDS; ++j) {  /* thesis order: roll and yaw swapped back */
        k = j;
        if (j == PK_Q_TROLL) {
            k = PK_Q_TYAW;
        } else if (j == PK_Q_TYAW) {
            k = PK_Q_TROLL;
        }
        q[j] = qt[k];
        dq[j] = qt_t[k];
    }
    for (i = 0; i < PK_Q_N_LEGS; ++i) {
        contact[i] = out[PK_Q_O_GAP + i] <= 0.0;
        slipping[i] = out[PK_Q_O_SLIPPING + i] != 0.0;
        for (k = 0; k < 3; ++k) {
            grf[3 * i + k] = out[PK_Q_O_GRF + 3 * i + k];
            p_foot[3 * i + k] = out[PK_Q_O_POS + 3 * i + k];
            v_slip[3 * i + k] = out[PK_Q_O_SLIP + 3 * i + k];
        }
    }
}
