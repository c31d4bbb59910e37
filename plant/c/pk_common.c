/* Status messages and the state check shared by both plants (pk_common.h). */
#include <math.h>

#include "pk_common.h"

const char *pk_status_message(pk_status status)
{
    switch (status) {
    case PK_OK:
        return "ok";
    case PK_E_GROUND_SIZE:
        return "the packed ground is shorter than its layout";
    case PK_E_GROUND_TERRAIN:
        return "unknown terrain code (expected 0 flat, 1 slope, 2 steps, 3 heightmap)";
    case PK_E_GROUND_LAW:
        return "unknown contact law code (expected 0 linear, 1 nonlinear)";
    case PK_E_GROUND_MU:
        return "friction coefficient mu is not >= 0 (inf allowed)";
    case PK_E_GROUND_STEPS:
        return "step count is not an integer from 0 to the number of step edges";
    case PK_E_GROUND_GRID:
        return "height map sizes are not integers >= 2, the spacing is not > 0, or the grid "
               "is longer than the packed ground";
    case PK_E_COORDS:
        return "too few tree coordinates";
    case PK_E_PITCH_COLUMN:
        return "pitch column is neither -1 nor between the z and the hip coordinates";
    case PK_E_ZERO_DIVISION:
        return "float division by zero";
    }
    return "unknown status";
}

pk_status pk_state_is_sane(const double *qt, const double *qt_t, size_t n, double max_position,
                           double max_velocity, int *sane)
{
    size_t j;
    if (n < 3) {
        return PK_E_COORDS;
    }
    *sane = 0;
    for (j = 0; j < n; ++j) {
        if (!(isfinite(qt[j]) && isfinite(qt_t[j]))) {
            return PK_OK;
        }
        if (fabs(qt_t[j]) >= max_velocity) {
            return PK_OK;
        }
    }
    for (j = 0; j < 3; ++j) {
        if (fabs(qt[j]) >= max_position) {
            return PK_OK;
        }
    }
    *sane = 1;
    return PK_OK;
}
