/* The quadruped's ground: the packed ground vector and the terrain height field on it.
 *
 * The ground's parameters are packed by plant/quadruped/ground.py (ground_vector) into one
 * array of doubles in the layout below (PK_G_*), which this header defines for both sides
 * (the Python side reads it from the extension module). All vectors are in the world frame,
 * z up; lengths in m.
 *
 * Terrain kinds: flat (h = 0), slope (a plane rising at tan(slope) along the heading from
 * slope_start), steps (edges along the heading, each a linear riser step_ramp wide) and
 * heightmap (bilinear in a grid of heights, rows along world y, edge values beyond it).
 */
#ifndef PK_TERRAIN_H
#define PK_TERRAIN_H

#include <stddef.h>

#include "pk_common.h"

/* number of step edges the packed ground holds (params: ground.step_edges) */
#define PK_MAX_STEP_EDGES 8

/* terrain codes (index in plant.quadruped.params.TERRAINS) */
enum { PK_FLAT = 0, PK_SLOPE = 1, PK_STEPS = 2, PK_HEIGHTMAP = 3 };
/* contact law codes: eq. 2.5 (linear spring-damper), eq. 2.1 (Hunt-Crossley) */
enum { PK_LINEAR = 0, PK_NONLINEAR = 1 };

/* packed layout: terrain code, law code, mu (-), k_n (N/m^n), lambda_n (N s/m^(n+1)), n (-),
 * tan(slope), cos(heading), sin(heading), slope_start (m), step count, step_ramp (m), then the
 * step edges (m along the heading) and their heights (m), then the height map: nx, ny (grid
 * columns along x, rows along y), origin x, y (m), spacing (m), then nx * ny heights (m),
 * row-major (row = y index) */
enum {
    PK_G_TERRAIN = 0, PK_G_LAW, PK_G_MU, PK_G_KN, PK_G_LAMBDA, PK_G_N,
    PK_G_TAN, PK_G_COS, PK_G_SIN, PK_G_S0, PK_G_NSTEPS, PK_G_RAMP,
    PK_G_EDGES = 12,
    PK_G_HEIGHTS = PK_G_EDGES + PK_MAX_STEP_EDGES,
    PK_G_HM = PK_G_HEIGHTS + PK_MAX_STEP_EDGES,
    PK_G_GRID = PK_G_HM + 5
};

/* Whether gv (n doubles) is a packed ground the terrain functions may read: its codes known,
 * mu >= 0, its step count and height map sizes integers in range and its grid inside the n
 * doubles. Every kernel that takes a ground calls it first. */
pk_status pk_ground_check(const double *gv, size_t n);

/* Terrain height h (m, world z) and unit normal n (world frame) at world (x, y).
 * gv must have passed pk_ground_check. A NaN x or y on a height map gives NaN height and
 * normal (the grid is never read outside itself). */
void pk_terrain_at(const double *gv, double x, double y, double *h, double normal[3]);

/* Height of the world point (x, y, z) above the terrain (m, world z); contact iff <= 0
 * (eq. 2.6). gv must have passed pk_ground_check. */
double pk_gap_at(const double *gv, double x, double y, double z);

#endif
