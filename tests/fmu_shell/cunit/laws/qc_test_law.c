/* QcTestLaw: a small law of qc_law.h for the tests of the C-law FMU shell (fmu_shell/cunit/).
 *
 * It has every kind of parameter (Real vectors, a choice, a Boolean, an Integer, a Real that
 * may be infinite), contact and command inputs and Real and Integer diagnostics, so the shell's
 * variable table, start values, checks and FMU state are exercised by real FMUs:
 *
 *   gain_i = gains.k[i] * (3 if mode.gain_set == "stiff" else 1)
 *   T_i    = mode.enabled ? clip(gain_i (u_des - q_i) - gains.d dq_i, +-limits.torque) : 0,
 *            halved when contact[1] is set
 *   phase  = number of samples so far modulo mode.period;  effort += |T_1| + |T_2|;
 *   F_i    = 2 T_i
 *
 * A command u_des above 1e6 makes the step fail (to test how a failing law is reported).
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "qc_law.h"

typedef struct {
    double sample_period;
    double k[2];
    double d;
    int32_t gain_set;
    int32_t enabled;
    int32_t period;
    int32_t pad_;
    double torque_limit;
} Params;

typedef struct {
    Params p;
    double t_prev;
    double effort;
    int32_t phase;
    int32_t ready;
} State;

static const char *const GAIN_SETS[] = {"soft", "stiff"};

static const QcParam PARAMS[] = {
    {"control.sample_period", QC_REAL, offsetof(Params, sample_period), NULL, 0},
    {"gains.k[1]", QC_REAL, offsetof(Params, k), NULL, 0},
    {"gains.k[2]", QC_REAL, offsetof(Params, k) + sizeof(double), NULL, 0},
    {"gains.d", QC_REAL, offsetof(Params, d), NULL, 0},
    {"mode.gain_set", QC_CHOICE, offsetof(Params, gain_set), GAIN_SETS, 2},
    {"mode.enabled", QC_BOOLEAN, offsetof(Params, enabled), NULL, 0},
    {"mode.period", QC_INTEGER, offsetof(Params, period), NULL, 0},
    {"limits.torque", QC_REAL, offsetof(Params, torque_limit), NULL, 0},
};

static const QcDiag DIAG[] = {
    {"phase", QC_INTEGER, "", "samples so far modulo mode.period"},
    {"effort", QC_REAL, "N.m", "sum of |T| over every sample"},
    {"F[1]", QC_REAL, "N", "twice the torques, first joint"},
    {"F[2]", QC_REAL, "N", "twice the torques, second joint"},
};

static const char *const COMMANDS[] = {"u_des"};

static int fail(char *err, size_t errlen, const char *what, double value, const char *expected) {
    if (errlen > 0) snprintf(err, errlen, "%s = %.17g: expected %s", what, value, expected);
    return QC_LAW_ERROR;
}

static double sample_period(const void *params) { return ((const Params *)params)->sample_period; }

static int check_params(const Params *p, char *err, size_t errlen) {
    if (!(isfinite(p->sample_period) && p->sample_period > 0))
        return fail(err, errlen, "control.sample_period", p->sample_period, "a finite number > 0");
    for (int i = 0; i < 2; i++)
        if (!(isfinite(p->k[i]) && p->k[i] >= 0))
            return fail(err, errlen, i ? "gains.k[2]" : "gains.k[1]", p->k[i],
                        "a finite number >= 0");
    if (!(isfinite(p->d) && p->d >= 0)) return fail(err, errlen, "gains.d", p->d, "a finite number >= 0");
    if (p->gain_set < 0 || p->gain_set > 1)
        return fail(err, errlen, "mode.gain_set", p->gain_set, "soft or stiff");
    if (p->enabled != 0 && p->enabled != 1)
        return fail(err, errlen, "mode.enabled", p->enabled, "true or false");
    if (p->period < 1) return fail(err, errlen, "mode.period", p->period, "an integer > 0");
    if (!(p->torque_limit >= 0))
        return fail(err, errlen, "limits.torque", p->torque_limit, "a number >= 0 or inf");
    return QC_LAW_OK;
}

static int init(void *state, const void *params, char *err, size_t errlen) {
    const Params *p = params;
    if (check_params(p, err, errlen) != QC_LAW_OK) return QC_LAW_ERROR;
    State *s = state;
    memset(s, 0, sizeof *s);
    s->p = *p;
    return QC_LAW_OK;
}

static int reset(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen) {
    (void)q, (void)dq, (void)err, (void)errlen;
    State *s = state;
    s->t_prev = t0;
    s->ready = 1;
    return QC_LAW_OK;
}

static int step(void *state, double t, const double *q, const double *dq, const int32_t *contact,
                const double *command, double *torque, double *diag, char *err, size_t errlen) {
    State *s = state;
    const Params *p = &s->p;
    if (!s->ready) return fail(err, errlen, "ready", 0, "a reset before the first step");
    if (!(t >= s->t_prev)) return fail(err, errlen, "t", t, "a time that does not decrease");
    if (command[0] > 1e6) return fail(err, errlen, "u_des", command[0], "at most 1e6");
    s->t_prev = t;
    double scale = p->gain_set == 1 ? 3.0 : 1.0;
    for (int i = 0; i < 2; i++) {
        double x = 0.0;
        if (p->enabled) {
            x = p->k[i] * scale * (command[0] - q[i]) - p->d * dq[i];
            if (x > p->torque_limit) x = p->torque_limit;
            if (x < -p->torque_limit) x = -p->torque_limit;
        }
        if (contact[0]) x *= 0.5;
        torque[i] = x;
        s->effort += fabs(x);
        diag[2 + i] = 2.0 * x;
    }
    diag[0] = (double)s->phase;
    s->phase = (s->phase + 1) % p->period;
    diag[1] = s->effort;
    return QC_LAW_OK;
}

static int check_state(const void *state, const void *params, char *err, size_t errlen) {
    const State *s = state;
    if (memcmp(&s->p, params, sizeof s->p) != 0)
        return fail(err, errlen, "state parameters", 0, "the parameters given");
    if (s->ready != 0 && s->ready != 1) return fail(err, errlen, "state ready", s->ready, "0 or 1");
    if (s->phase < 0 || s->phase >= s->p.period)
        return fail(err, errlen, "state phase", s->phase, "0 .. mode.period - 1");
    if (!isfinite(s->t_prev)) return fail(err, errlen, "state t_prev", s->t_prev, "a finite time");
    if (!(isfinite(s->effort) && s->effort >= 0))
        return fail(err, errlen, "state effort", s->effort, "a finite number >= 0");
    return QC_LAW_OK;
}

static const QcLaw LAW = {
    QC_LAW_API_VERSION,
    "QcTestLaw",
    "Test law of the C-law FMU shell (every kind of parameter and diagnostic)",
    3, /* state_version */
    sizeof(Params),
    sizeof(State),
    (int32_t)(sizeof PARAMS / sizeof PARAMS[0]),
    PARAMS,
    2, /* n_q */
    1, /* n_contact */
    1, /* n_command */
    2, /* n_torque */
    (int32_t)(sizeof DIAG / sizeof DIAG[0]),
    DIAG,
    COMMANDS,
    sample_period,
    init,
    reset,
    step,
    check_state,
};

const QcLaw *qc_test_law(void) { return &LAW; }
