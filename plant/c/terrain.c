/* The terrain height field and its normal (terrain.h), in the operation order of the numba
 * kernel it replaces (plant/quadruped/contact.py: terrain, _steps_height, _heightmap). */
#include <math.h>

#include "terrain.h"

/* upper bound on a height map side, so that sizes convert to ptrdiff_t without overflow */
#define PK_MAX_GRID_SIDE 1.0e7

/* whether v is one of the integers lo .. hi (exactly; NaN is not) */
static int is_integer_in(double v, double lo, double hi)
{
    return v >= lo && v <= hi && v == floor(v);
}

pk_status pk_ground_check(const double *gv, size_t n)
{
    double kind, law;
    if (n < PK_G_GRID) {
        return PK_E_GROUND_SIZE;
    }
    kind = gv[PK_G_TERRAIN];
    law = gv[PK_G_LAW];
    if (!is_integer_in(kind, PK_FLAT, PK_HEIGHTMAP)) {
        return PK_E_GROUND_TERRAIN;
    }
    if (!is_integer_in(law, PK_LINEAR, PK_NONLINEAR)) {
        return PK_E_GROUND_LAW;
    }
    if (!(gv[PK_G_MU] >= 0.0)) {
        return PK_E_GROUND_MU;
    }
    if (!is_integer_in(gv[PK_G_NSTEPS], 0.0, PK_MAX_STEP_EDGES)) {
        return PK_E_GROUND_STEPS;
    }
    if (kind == PK_HEIGHTMAP) {
        double nx = gv[PK_G_HM], ny = gv[PK_G_HM + 1];
        if (!is_integer_in(nx, 2.0, PK_MAX_GRID_SIDE) || !is_integer_in(ny, 2.0, PK_MAX_GRID_SIDE)
            || !(gv[PK_G_HM + 4] > 0.0) || nx * ny > (double)(n - PK_G_GRID)) {
            return PK_E_GROUND_GRID;
        }
    }
    return PK_OK;
}

/* Height and slope dh/ds (-) of the steps terrain at distance s (m) along the heading. */
static void steps_height(const double *gv, double s, double *h_out, double *rate_out)
{
    double h = 0.0;
    double half = 0.5 * gv[PK_G_RAMP];
    int i, count = (int)gv[PK_G_NSTEPS];
    for (i = 0; i < count; ++i) {
        double e = gv[PK_G_EDGES + i], hi = gv[PK_G_HEIGHTS + i];
        if (s >= e + half) {
            h = hi;
        } else if (s > e - half) {
            /* here e - half < s < e + half, so the ramp is > 0: no division by zero */
            double rate = (hi - h) / gv[PK_G_RAMP];
            *h_out = h + rate * (s - (e - half));
            *rate_out = rate;
            return;
        } else {
            break;
        }
    }
    *h_out = h;
    *rate_out = 0.0;
}

/* Bilinear height (m) and gradient (dh/dx, dh/dy; -) of the height map at world (x, y). */
static void heightmap(const double *gv, double x, double y, double *h, double *gx, double *gy)
{
    ptrdiff_t nx = (ptrdiff_t)gv[PK_G_HM], ny = (ptrdiff_t)gv[PK_G_HM + 1];
    double sp = gv[PK_G_HM + 4];
    double u = (x - gv[PK_G_HM + 2]) / sp;
    double w = (y - gv[PK_G_HM + 3]) / sp;
    int inside_u, inside_w;
    ptrdiff_t i, j, b;
    double fu, fw, h00, h10, h01, h11;
    if (isnan(u) || isnan(w)) {  /* no cell to read: numba's int(nan) was undefined */
        *h = *gx = *gy = NAN;
        return;
    }
    inside_u = 0.0 <= u && u <= (double)(nx - 1);
    inside_w = 0.0 <= w && w <= (double)(ny - 1);
    u = pk_min(pk_max(u, 0.0), (double)nx - 1.0);
    w = pk_min(pk_max(w, 0.0), (double)ny - 1.0);
    i = (ptrdiff_t)u;
    if (nx - 2 < i) {
        i = nx - 2;
    }
    j = (ptrdiff_t)w;
    if (ny - 2 < j) {
        j = ny - 2;
    }
    fu = u - (double)i;
    fw = w - (double)j;
    b = PK_G_GRID + j * nx + i;
    h00 = gv[b];
    h10 = gv[b + 1];
    h01 = gv[b + nx];
    h11 = gv[b + nx + 1];
    *h = (h00 * (1.0 - fu) + h10 * fu) * (1.0 - fw) + (h01 * (1.0 - fu) + h11 * fu) * fw;
    *gx = inside_u ? ((h10 - h00) * (1.0 - fw) + (h11 - h01) * fw) / sp : 0.0;
    *gy = inside_w ? ((h01 - h00) * (1.0 - fu) + (h11 - h10) * fu) / sp : 0.0;
}

void pk_terrain_at(const double *gv, double x, double y, double *h, double normal[3])
{
    double kind = gv[PK_G_TERRAIN];
    double gx, gy, norm;
    if (kind == PK_FLAT) {
        *h = 0.0;
        normal[0] = 0.0;
        normal[1] = 0.0;
        normal[2] = 1.0;
        return;
    }
    if (kind == PK_HEIGHTMAP) {
        heightmap(gv, x, y, h, &gx, &gy);
    } else {
        double c = gv[PK_G_COS], sn = gv[PK_G_SIN];
        double s = x * c + y * sn;  /* m along the heading */
        double rate;
        if (kind == PK_SLOPE) {
            if (s >= gv[PK_G_S0]) {
                *h = gv[PK_G_TAN] * s;
                rate = gv[PK_G_TAN];
            } else {
                *h = gv[PK_G_TAN] * gv[PK_G_S0];
                rate = 0.0;
            }
        } else {
            steps_height(gv, s, h, &rate);
        }
        gx = rate * c;
        gy = rate * sn;
    }
    norm = sqrt(1.0 + gx * gx + gy * gy);
    normal[0] = -gx / norm;
    normal[1] = -gy / norm;
    normal[2] = 1.0 / norm;
}

double pk_gap_at(const double *gv, double x, double y, double z)
{
    double h, normal[3];
    pk_terrain_at(gv, x, y, &h, normal);
    return z - h;
}
