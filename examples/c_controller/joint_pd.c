/* A minimal controller in C that meets the controller contract (docs/contract.md): a joint PD
 * holding the nominal stand, T = kp (q_ref - q) - kd dq (N m) for every joint, the law of the
 * project's StandPD in one file on controller/c/qc_law.h. Its parameters, with their units and
 * meanings, are in joint_pd.toml beside it. One command builds it into an FMU without Python
 * (binaries for every platform this machine has a compiler for), then check and run it:
 *
 *     quadcosim build-unit examples/c_controller/joint_pd.c
 *     quadcosim validate build/units/CJointPD.fmu --role controller
 *     quadcosim run --system stand --controller build/units/CJointPD.fmu --out results/c-pd
 *
 * Contract (docs/contract.md): inputs q[1..18], dq[1..18] (body in the world frame, joints in
 * rad), contact[1..4] (FL FR RL RR) and the commands vx_des, vy_des, yaw_des (accepted, not
 * used); output T[1..12] (N m, the joint order of q[7..18]). The FMU shell samples the law
 * every control.sample_period and holds the torques in between (docs/controllers-in-c.md).
 *
 * What qc_law.h asks of a law: C99 and libm only, no global mutable data, no allocation; the
 * parameters and the state are plain structs of doubles and int32_t the caller owns; every
 * function returns QC_LAW_OK or QC_LAW_ERROR with one line in `err`.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "qc_law.h"

#define N_Q 18      /* generalized coordinates (docs/contract.md) */
#define N_LEGS 4    /* contact flags */
#define N_JOINTS 12 /* torques: legs FL, FR, RL, RR, each (HAA, HFE, KFE) */
#define Q_JOINT0 6  /* index into q of the first joint angle */
#define N_COMMAND 3

/* the parameters, one member per entry of joint_pd.toml */
typedef struct Params {
    double sample_period; /* control.sample_period: Ts (s) */
    double kp;            /* gains.kp: joint stiffness (N m/rad) */
    double kd;            /* gains.kd: joint damping (N m s/rad) */
    double pose[N_JOINTS]; /* pose.joints[1..12]: the joint angles held (rad) */
} Params;

/* the state: a copy of the parameters it was made with, and what the law keeps */
typedef struct State {
    Params p;
    double t_prev; /* time of the last sample or of the reset (s) */
    int32_t ready; /* 1 after reset */
    int32_t pad_;  /* 0: no padding bytes in the state */
} State;

/* the parameter table: FMI names (the file's key paths, vectors 1-based), kinds, members */
#define POSE(i)                                                                              \
    {"pose.joints[" #i "]", QC_REAL, offsetof(Params, pose) + (size_t)(i - 1) * sizeof(double), \
     NULL, 0}
static const QcParam PARAMS[] = {
    {"control.sample_period", QC_REAL, offsetof(Params, sample_period), NULL, 0},
    {"gains.kp", QC_REAL, offsetof(Params, kp), NULL, 0},
    {"gains.kd", QC_REAL, offsetof(Params, kd), NULL, 0},
    POSE(1), POSE(2), POSE(3), POSE(4), POSE(5), POSE(6),
    POSE(7), POSE(8), POSE(9), POSE(10), POSE(11), POSE(12),
};

static const char *const COMMANDS[N_COMMAND] = {"vx_des", "vy_des", "yaw_des"};

static int fail(char *err, size_t errlen, const char *what, double value, const char *expected)
{
    if (errlen > 0) snprintf(err, errlen, "%s = %.17g: expected %s", what, value, expected);
    return QC_LAW_ERROR;
}

static double sample_period(const void *params) { return ((const Params *)params)->sample_period; }

/* every constraint on the parameters, then a fresh state */
static int init(void *state, const void *params, char *err, size_t errlen)
{
    const Params *p = (const Params *)params;
    State *s = (State *)state;
    int j;
    if (!(isfinite(p->sample_period) && p->sample_period > 0.0))
        return fail(err, errlen, "control.sample_period", p->sample_period,
                    "a finite number > 0 (s)");
    if (!(isfinite(p->kp) && p->kp >= 0.0))
        return fail(err, errlen, "gains.kp", p->kp, "a finite number >= 0 (N m/rad)");
    if (!(isfinite(p->kd) && p->kd >= 0.0))
        return fail(err, errlen, "gains.kd", p->kd, "a finite number >= 0 (N m s/rad)");
    for (j = 0; j < N_JOINTS; j++) {
        if (!isfinite(p->pose[j])) {
            char name[32];
            snprintf(name, sizeof name, "pose.joints[%d]", j + 1);
            return fail(err, errlen, name, p->pose[j], "a finite angle (rad)");
        }
    }
    memset(s, 0, sizeof *s);
    s->p = *p;
    return QC_LAW_OK;
}

static int reset(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen)
{
    State *s = (State *)state;
    (void)q;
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
    State *s = (State *)state;
    int j;
    (void)contact; /* accepted and ignored */
    (void)command;
    (void)diag;    /* no diagnostic outputs */
    if (!s->ready) {
        if (errlen > 0) snprintf(err, errlen, "CJointPD step() before reset()");
        return QC_LAW_ERROR;
    }
    if (!(t >= s->t_prev)) return fail(err, errlen, "t", t, "no earlier than the last sample");
    s->t_prev = t;
    for (j = 0; j < N_JOINTS; j++)
        torque[j] = s->p.kp * (s->p.pose[j] - q[Q_JOINT0 + j]) - s->p.kd * dq[Q_JOINT0 + j];
    return QC_LAW_OK;
}

/* bytes from outside (a deserialized FMU state): one this law can continue from? */
static int check_state(const void *state, const void *params, char *err, size_t errlen)
{
    const State *s = (const State *)state;
    if (memcmp(&s->p, params, sizeof s->p) != 0) {
        if (errlen > 0) snprintf(err, errlen, "state: made with other parameters");
        return QC_LAW_ERROR;
    }
    if (s->ready != 0 && s->ready != 1) return fail(err, errlen, "state: ready", s->ready, "0 or 1");
    if (s->ready && !isfinite(s->t_prev))
        return fail(err, errlen, "state: t_prev", s->t_prev, "a finite time");
    if (s->pad_ != 0) return fail(err, errlen, "state: padding", s->pad_, "0");
    return QC_LAW_OK;
}

static const QcLaw LAW = {
    QC_LAW_API_VERSION,
    "CJointPD", /* the FMU's model name and file name: build/units/CJointPD.fmu */
    "Joint PD that holds the nominal stand (example of a controller in C)",
    1, /* state_version: change it when State changes */
    sizeof(Params),
    sizeof(State),
    (int32_t)(sizeof PARAMS / sizeof PARAMS[0]),
    PARAMS,
    N_Q,
    N_LEGS,
    N_COMMAND,
    N_JOINTS,
    0,    /* n_diag */
    NULL, /* diag */
    COMMANDS,
    sample_period,
    init,
    reset,
    step,
    check_state,
};

/* the law's getter: the one function `quadcosim build-unit` looks for */
const QcLaw *c_joint_pd_law(void) { return &LAW; }
