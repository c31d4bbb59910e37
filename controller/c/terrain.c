/* The local terrain estimate (see terrain.h), as the Python reference
 * tests/controller/reference/terrain.py computes it. */
#include "terrain.h"

#include <math.h>

void qc_fit_plane(const double *points, int n, double plane[3])
{
    double nf = (double)n;
    double sx = 0.0, sy = 0.0, sz = 0.0, sxx = 0.0, syy = 0.0, sxy = 0.0, sxz = 0.0, syz = 0.0;
    double mx, my, mz, cxx, cyy, cxy, cxz, cyz, det, b, c;
    int i;
    for (i = 0; i < n; i++) {
        double x = points[3 * i], y = points[3 * i + 1], z = points[3 * i + 2];
        sx += x;
        sy += y;
        sz += z;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
        sxz += x * z;
        syz += y * z;
    }
    mx = sx / nf;
    my = sy / nf;
    mz = sz / nf;
    /* centred normal equations for (b, c) */
    cxx = sxx - nf * mx * mx;
    cyy = syy - nf * my * my;
    cxy = sxy - nf * mx * my;
    cxz = sxz - nf * mx * mz;
    cyz = syz - nf * my * mz;
    det = cxx * cyy - cxy * cxy;
    if (det < QC_MIN_SPREAD) {
        plane[0] = mz;
        plane[1] = 0.0;
        plane[2] = 0.0;
        return;
    }
    b = (cxz * cyy - cyz * cxy) / det;
    c = (cyz * cxx - cxz * cxy) / det;
    plane[0] = mz - b * mx - c * my;
    plane[1] = b;
    plane[2] = c;
}

int qc_new_touchdowns(int32_t *had, const int32_t *contact, int n, int32_t *is_new)
{
    int i, count = 0;
    for (i = 0; i < n; i++) {
        is_new[i] = contact[i] && !had[i];
        count += is_new[i];
    }
    for (i = 0; i < n; i++) {
        had[i] = contact[i] != 0;
    }
    return count;
}

double qc_plane_height(const double plane[3], double x, double y)
{
    return plane[0] + plane[1] * x + plane[2] * y;
}

double qc_climb_energy(const double plane[3], const double com[3], const double v_com[3],
                       double period, double weight)
{
    double rise = qc_plane_height(plane, com[0] + v_com[0] * period, com[1] + v_com[1] * period)
                  - qc_plane_height(plane, com[0], com[1]);
    return weight * rise;
}

void qc_plane_normal(const double plane[3], double n[3])
{
    double b = plane[1], c = plane[2];
    double s = 1.0 / sqrt(1.0 + b * b + c * c);
    n[0] = -b * s;
    n[1] = -c * s;
    n[2] = s;
}

void qc_plane_attitude(const double plane[3], double cos_yaw, double sin_yaw, double *roll,
                       double *pitch)
{
    double ahead = plane[1] * cos_yaw + plane[2] * sin_yaw;
    double left = -plane[1] * sin_yaw + plane[2] * cos_yaw;
    *roll = atan(left);
    *pitch = -atan(ahead);
}

void qc_inside_cone(double force[3], const double n[3], double mu, double carried)
{
    double fn = force[0] * n[0] + force[1] * n[1] + force[2] * n[2];
    double t0, t1, t2, ft, limit, s;
    if (fn <= 0.0) {
        return; /* the foot pulls: nothing to keep */
    }
    t0 = force[0] - fn * n[0];
    t1 = force[1] - fn * n[1];
    t2 = force[2] - fn * n[2];
    ft = sqrt(t0 * t0 + t1 * t1 + t2 * t2);
    limit = mu * (fn + carried);
    if (ft <= limit) {
        return;
    }
    s = limit / ft;
    force[0] = fn * n[0] + s * t0;
    force[1] = fn * n[1] + s * t1;
    force[2] = fn * n[2] + s * t2;
}
