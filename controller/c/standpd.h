/* StandPD: joint PD holding a standing pose, the swap-in baseline controller
 * (tests/controller/reference/standpd/core.py), as a law of qc_law.h. */
#ifndef QC_STANDPD_H
#define QC_STANDPD_H

#include <stdint.h>

#include "qc_law.h"

#define QC_STANDPD_N_JOINTS 12 /* legs FL, FR, RL, RR, each (HAA, HFE, KFE) */

/* params/standpd.toml, one member per entry (FMI names in standpd.c) */
typedef struct QcStandPDParams {
    double control_sample_period;                  /* Ts (s) */
    double pose_joints[QC_STANDPD_N_JOINTS];       /* joint angles held (rad) */
    double gains_kp[3];                            /* per joint (HAA, HFE, KFE) (N m/rad) */
    double gains_kd[3];                            /* (N m s/rad) */
    double gains_torque_limit;                     /* bound on every torque (N m) */
} QcStandPDParams;

typedef struct QcStandPDState {
    QcStandPDParams p; /* the parameters this state was made with (init copies them) */
    double t_prev;     /* time of the last sample or of the reset (s) */
    int32_t ready;     /* 1 after reset */
    int32_t pad_;      /* 0: no padding bytes in the state */
} QcStandPDState;

const QcLaw *qc_standpd_law(void);
/* the state's members beyond the parameters' copy, by name (kind QC_REAL or QC_INTEGER) */
const QcParam *qc_standpd_state_fields(int32_t *n);

#endif
