/* What the plants' kernels share: status codes, Python's float semantics, the state check.
 *
 * The kernels (terrain.c, quadruped_contact.c, leg2d_contact.c) are C99 with libm only: no
 * allocation, no mutable globals. Every expression is evaluated in the order of the numba
 * kernels they replace (plant/quadruped/contact.py and plant/leg2d/contact.py at the last
 * commit with numba), compiled without contraction (-ffp-contract=off) and without
 * -ffast-math, so that they give the same bits: numba (fastmath=False) is IEEE double with
 * math.sin, cos, sqrt, ** as libm's sin, cos, sqrt, pow.
 *
 * Units are SI; each function says the frame of its vectors.
 */
#ifndef PK_COMMON_H
#define PK_COMMON_H

#include <stddef.h>

/* What a kernel reports (PK_OK or why it did nothing or stopped; see pk_status_message). */
typedef enum {
    PK_OK = 0,
    PK_E_GROUND_SIZE,     /* the packed ground is shorter than its layout */
    PK_E_GROUND_TERRAIN,  /* terrain code not one of PK_FLAT .. PK_HEIGHTMAP */
    PK_E_GROUND_LAW,      /* contact law code not PK_LINEAR or PK_NONLINEAR */
    PK_E_GROUND_MU,       /* friction coefficient not >= 0 (inf allowed) */
    PK_E_GROUND_STEPS,    /* step count not an integer in 0 .. PK_MAX_STEP_EDGES */
    PK_E_GROUND_GRID,     /* height map: sizes not integers >= 2, spacing not > 0, or the grid
                             longer than the packed ground */
    PK_E_COORDS,          /* too few tree coordinates for the kernel */
    PK_E_PITCH_COLUMN,    /* 2D leg: pitch column neither -1 nor between z and the hip */
    PK_E_ZERO_DIVISION    /* a division by zero (where numba's Python error model raised) */
} pk_status;

/* A one-line English description of a status (a static string). */
const char *pk_status_message(pk_status status);

/* Python's max(a, b) and min(a, b) of two floats, as numba lowers them: b if it compares
 * greater (less) than a, else a (so max(0.0, nan) is 0.0 and max(0.0, -0.0) is 0.0). */
static inline double pk_max(double a, double b) { return b > a ? b : a; }
static inline double pk_min(double a, double b) { return b < a ? b : a; }

/* Whether a state may go on: every coordinate and velocity finite, no |velocity| at or beyond
 * max_velocity (m/s, rad/s), no |base coordinate| (the first three: world x, y, z) at or beyond
 * max_position (m). qt, qt_t: n tree coordinates and velocities. *sane is 1 or 0.
 * PK_E_COORDS (nothing written) if n < 3. */
pk_status pk_state_is_sane(const double *qt, const double *qt_t, size_t n, double max_position,
                           double max_velocity, int *sane);

#endif
