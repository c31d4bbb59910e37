/* StandPD (the Python reference tests/controller/reference/standpd/core.py): T = kp (q_pose - q)
 * - kd dq per joint, bounded. */
#include "standpd.h"

#include <stddef.h>
#include <string.h>

#include "laws.h"
#include "qc_util.h"

#define N_Q 18     /* generalized coordinates (params/contract.py) */
#define N_LEGS 4
#define Q_JOINT0 6 /* index into q of the first joint (FL HAA) */
#define N_COMMAND 3

typedef QcStandPDParams P;

/* every parameter once: kind, member, FMI name, check, unit (params/standpd.toml) */
#define STANDPD_PARAMS(X)                                                                 \
    X(REAL, control_sample_period, "control.sample_period", POSITIVE, "s")                \
    QC_VEC12(X, pose_joints, "pose.joints", ANY, "rad")                                   \
    QC_VEC3(X, gains_kp, "gains.kp", NONNEGATIVE, "N m/rad")                              \
    QC_VEC3(X, gains_kd, "gains.kd", NONNEGATIVE, "N m s/rad")                            \
    X(REAL, gains_torque_limit, "gains.torque_limit", POSITIVE, "N m")

QC_PARAM_TABLES(STANDPD_PARAMS);

/* the state's own members (beyond the parameters' copy), by name: for the binding */
static const QcParam STATE_FIELDS[] = {
    {"t_prev", QC_REAL, offsetof(QcStandPDState, t_prev), NULL, 0},
    {"ready", QC_INTEGER, offsetof(QcStandPDState, ready), NULL, 0},
    {"pad_", QC_INTEGER, offsetof(QcStandPDState, pad_), NULL, 0},
};

static const char *const COMMANDS[N_COMMAND] = {"vx_des", "vy_des", "yaw_des"};

static double sample_period(const void *params) { return ((const P *)params)->control_sample_period; }

static int init(void *state, const void *params, char *err, size_t errlen)
{
    QcStandPDState *s = (QcStandPDState *)state;
    if (qc_check_table(PARAMS, CHECKS, QC_COUNT(PARAMS), params, err, errlen)) {
        return QC_LAW_ERROR;
    }
    memset(s, 0, sizeof *s);
    memcpy(&s->p, params, sizeof s->p);
    return QC_LAW_OK;
}

static int reset(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen)
{
    QcStandPDState *s = (QcStandPDState *)state;
    (void)q; /* only checked by the Python core (lengths), nothing else */
    (void)dq;
    (void)err;
    (void)errlen;
    s->t_prev = t0;
    s->ready = 1;
    return QC_LAW_OK;
}

static int step(void *state, double t, const double *q, const double *dq, const int32_t *contact,
                const double *command, double *torque, double *diag, char *err, size_t errlen)
{
    QcStandPDState *s = (QcStandPDState *)state;
    const P *p = &s->p;
    int j;
    (void)contact; /* accepted and ignored */
    (void)command;
    (void)diag;
    if (qc_check_step_time("StandPD", s->ready, t, s->t_prev, err, errlen)) {
        return QC_LAW_ERROR;
    }
    s->t_prev = t;
    for (j = 0; j < QC_STANDPD_N_JOINTS; j++) {
        torque[j] = qc_swing_pd(p->pose_joints[j], q[Q_JOINT0 + j], dq[Q_JOINT0 + j],
                                p->gains_kp[j % 3], p->gains_kd[j % 3], p->gains_torque_limit);
    }
    return QC_LAW_OK;
}

static int check_state(const void *state, const void *params, char *err, size_t errlen)
{
    const QcStandPDState *s = (const QcStandPDState *)state;
    QcStandPDState fresh;
    char a[40];
    if (init(&fresh, params, err, errlen)
        || qc_check_state_params(PARAMS, QC_COUNT(PARAMS), &s->p, &fresh.p, 0, err, errlen)
        || qc_check_flag("ready", s->ready, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (s->ready && !qc_finite(s->t_prev)) {
        qc_format_double(a, sizeof a, s->t_prev);
        return qc_fail(err, errlen, "state: t_prev = %s s, expected a finite time", a);
    }
    if (s->pad_ != 0) {
        return qc_fail(err, errlen, "state: padding = %ld, expected 0", (long)s->pad_);
    }
    return QC_LAW_OK;
}

static const QcLaw LAW = {
    QC_LAW_API_VERSION,
    "StandPD",
    "Joint PD that holds a standing pose (baseline controller)",
    1, /* state_version */
    sizeof(P),
    sizeof(QcStandPDState),
    QC_COUNT(PARAMS),
    PARAMS,
    N_Q,
    N_LEGS,
    N_COMMAND,
    QC_STANDPD_N_JOINTS,
    0,
    NULL,
    COMMANDS,
    sample_period,
    init,
    reset,
    step,
    check_state,
};

const QcLaw *qc_standpd_law(void) { return &LAW; }

const QcParam *qc_standpd_state_fields(int32_t *n)
{
    *n = QC_COUNT(STATE_FIELDS);
    return STATE_FIELDS;
}
