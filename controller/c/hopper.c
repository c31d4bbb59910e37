/* The planar Raibert hopper (see hopper.h), every expression in the operation order of
 * tests/controller/reference/hopper/core.py. */
#include "hopper.h"

#include <math.h>
#include <string.h>

#include "kinematics.h"
#include "laws.h"
#include "qc_util.h"

#define N_Q QC_HOPPER_N_Q
#define N_JOINTS QC_HOPPER_N_JOINTS
#define N_FEET 1
#define N_COMMAND 2 /* vx_des (m/s, world x), apex_des (m, body CoG above the ground) */
#define N_DIAG 4    /* phase, stance_time, apex, thrust */
/* indices into q (params/contract_leg2d.py) */
#define X 0
#define Z 1
#define PITCH 2
#define HIP 3
#define KNEE 4

enum { FLIGHT = 0, COMPRESSION = 1, THRUST = 2, N_PHASES = 3 };

typedef QcHopperParams P;
typedef QcHopperState S;

/* every parameter once, in the order of params/hopper.toml and its schema
 * (controller/hopper/params.py HopperParams): kind, member, FMI name, check, unit */
#define HOPPER_PARAMS(X)                                                                      \
    X(REAL, control_sample_period, "control.sample_period", POSITIVE, "s")                    \
    QC_LEG_CHAIN_PARAMS(X)                                                                    \
    QC_STANCE_PARAMS(X)                                                                       \
    X(REAL, guards_min_stance, "guards.min_stance", NONNEGATIVE, "s")                         \
    X(REAL, guards_min_flight, "guards.min_flight", NONNEGATIVE, "s")                         \
    X(REAL, virtual_leg_stiffness, "virtual_leg.stiffness", POSITIVE, "N/m")                  \
    X(REAL, hop_apex_gain, "hop.apex_gain", UNIT_INTERVAL, "-")                               \
    X(REAL, hop_max_bias, "hop.max_bias", NONNEGATIVE, "m")                                   \
    X(REAL, hop_max_thrust, "hop.max_thrust", NONNEGATIVE, "N")                               \
    X(REAL, placement_touchdown_height, "placement.touchdown_height", POSITIVE, "m")          \
    X(REAL, placement_max_offset, "placement.max_offset", POSITIVE, "m")                      \
    X(REAL, placement_max_integral, "placement.max_integral", NONNEGATIVE, "m")               \
    QC_VEC2(X, swing_kp, "swing.kp", NONNEGATIVE, "N m/rad")                                  \
    QC_VEC2(X, swing_kd, "swing.kd", NONNEGATIVE, "N m s/rad")                                \
    X(REAL, swing_torque_limit, "swing.torque_limit", POSITIVE, "N m")                        \
    X(REAL, swing_clearance, "swing.clearance", NONNEGATIVE, "m")                             \
    X(REAL, gains_k_foot, "gains.k_foot", NONNEGATIVE, "s")                                   \
    X(REAL, gains_k_foot_int, "gains.k_foot_int", NONNEGATIVE, "-")                           \
    X(REAL, gains_k_pitch, "gains.k_pitch", NONNEGATIVE, "N m/rad")                           \
    X(REAL, gains_d_pitch, "gains.d_pitch", NONNEGATIVE, "N m s/rad")                         \
    X(REAL, limits_torque, "limits.torque", POSITIVE, "N m")

QC_PARAM_TABLES(HOPPER_PARAMS);

#define SREAL(m, name) {name, QC_REAL, offsetof(S, m), NULL, 0},
#define SINT(m, name) {name, QC_INTEGER, offsetof(S, m), NULL, 0},
#define SVEC3(m, name) SREAL(m[0], name "[1]") SREAL(m[1], name "[2]") SREAL(m[2], name "[3]")

/* the state's members beyond the parameters' copy, by the Python core's attribute names */
static const QcParam STATE_FIELDS[] = {
    SREAL(d.mass, "derived.mass") SVEC3(d.foot_chain, "derived.foot_chain")
    SVEC3(d.com_chain, "derived.com_chain")
    SREAL(stance_time, "stance_time") SREAL(apex, "apex") SREAL(thrust, "thrust")
    SREAL(t_prev, "t_prev") SREAL(t_event, "t_event") SREAL(bias, "bias")
    SREAL(integral, "integral") SREAL(offset, "offset") SREAL(z_max, "z_max") SREAL(r0, "r0")
    SREAL(apex_com, "apex_com") SINT(phase, "phase") SINT(ready, "ready")
    SINT(has_apex_com, "has_apex_com") SINT(after_liftoff, "after_liftoff")
};

static const QcDiag DIAG[N_DIAG] = {
    {"phase", QC_INTEGER, "", "hopper phase: 0 flight, 1 compression, 2 thrust"},
    {"stance_time", QC_REAL, "s", "stance duration estimate T_st"},
    {"apex", QC_REAL, "m", "body CoG apex height of the last flight (0 before the first)"},
    {"thrust", QC_REAL, "N", "axial thrust of the current stance"},
};

static const char *const COMMANDS[N_COMMAND] = {"vx_des", "apex_des"};

/* one sample's kinematics (the Python core's Kinematics): world (x, z) unless said otherwise */
typedef struct Kin {
    double com[2], v_com[2]; /* whole-leg CoM (m) and its velocity (m/s) */
    double foot[2];          /* foot point (m) */
    double jac[4];           /* d(u, w)/d(hip, knee) of the foot, body frame (u fwd, w up) */
    double cos_p, sin_p;     /* of the pitch */
} Kin;

static void kinematics(const S *s, const double *q, const double *dq, Kin *k)
{
    const double *fc = s->d.foot_chain, *cc = s->d.com_chain;
    double cp = cos(q[PITCH]), sp = sin(q[PITCH]);
    double b = q[HIP], c = q[KNEE], db = dq[HIP], dc = dq[KNEE];
    double pf[3], jf[9], pc[3], jc[9], ox, oz, du, dw, wp;
    QcAngles t;
    qc_angles(0.0, b, c, &t); /* each sine once (kinematics.h) */
    qc_chain_fk_jacobian_at(&t, fc[0], fc[1], fc[2], pf, jf);
    qc_chain_fk_jacobian_at(&t, cc[0], cc[1], cc[2], pc, jc);
    /* body frame (u, w) -> world (x, z): rotation about +y by the pitch */
    k->foot[0] = q[X] + cp * pf[0] + sp * pf[2];
    k->foot[1] = q[Z] - sp * pf[0] + cp * pf[2];
    ox = cp * pc[0] + sp * pc[2];
    oz = -sp * pc[0] + cp * pc[2];
    du = jc[1] * db + jc[2] * dc;
    dw = jc[7] * db + jc[8] * dc;
    wp = dq[PITCH];
    k->v_com[0] = dq[X] + wp * oz + cp * du + sp * dw;
    k->v_com[1] = dq[Z] - wp * ox - sp * du + cp * dw;
    k->com[0] = q[X] + ox;
    k->com[1] = q[Z] + oz;
    k->jac[0] = jf[1];
    k->jac[1] = jf[2];
    k->jac[2] = jf[7];
    k->jac[3] = jf[8];
    k->cos_p = cp;
    k->sin_p = sp;
}

/* eq. 3.3 with the desired pitch 0: the torque on the body about y (N m) */
static double attitude_torque(double pitch, double rate, double k, double d)
{
    return -k * pitch - d * rate;
}

/* constant axial thrust (N) adding energy_missing (J) over stroke (m), bounded */
static double thrust_force(double energy_missing, double stroke, double limit)
{
    if (stroke <= QC_MIN_SPRING_LENGTH) {
        return 0.0;
    }
    return qc_saturate(energy_missing / stroke, limit);
}

/* hip and knee torques (N m) with which a massless leg exerts (fx, fz) (N, world) on the body:
 * T = -J^T R^T F (eq. 3.7) */
static void vmc_torques(const Kin *k, double fx, double fz, double *hip, double *knee)
{
    double bx = k->cos_p * fx - k->sin_p * fz; /* body frame */
    double bz = k->sin_p * fx + k->cos_p * fz;
    const double *j = k->jac;
    *hip = -(j[0] * bx + j[2] * bz);
    *knee = -(j[1] * bx + j[3] * bz);
}

/* end of a flight: its apex, the bias, |r0| (3.12) */
static void touchdown(S *s, double t, double length, double apex_des)
{
    if (s->has_apex_com) {
        s->offset = s->z_max - s->apex_com;
    }
    if (s->after_liftoff) {
        s->apex = s->z_max;
        s->bias = qc_saturate(s->bias + s->p.hop_apex_gain * (apex_des - s->apex),
                              s->p.hop_max_bias);
    }
    s->r0 = length;
    s->t_event = t;
    s->phase = COMPRESSION;
}

/* bottom of the stance: the thrust that supplies the energy missing to the apex */
static void bottom(S *s, const Kin *k, double length, double vx_des, double apex_des)
{
    double m = s->d.mass, g = s->p.robot_gravity;
    double stroke = s->r0 - length;
    double z_target = apex_des - s->offset + s->bias; /* CoM apex target (m) */
    double v2 = k->v_com[0] * k->v_com[0] + k->v_com[1] * k->v_com[1];
    double missing = m * g * (z_target - k->com[1]) + 0.5 * m * (vx_des * vx_des - v2)
                     - 0.5 * s->p.virtual_leg_stiffness * stroke * stroke;
    s->thrust = thrust_force(missing, stroke, s->p.hop_max_thrust);
    s->phase = THRUST;
}

/* end of a stance: T_st (§3.2.3), watch for the apex */
static void liftoff(S *s, double t, const double *q)
{
    s->stance_time = qc_measure_stance_time(s->stance_time, t - s->t_event, s->p.stance_filter,
                                            s->p.stance_t_min, s->p.stance_t_max);
    s->thrust = 0.0;
    s->t_event = t;
    s->z_max = q[Z];
    s->has_apex_com = 0;
    s->apex_com = 0.0;
    s->after_liftoff = 1;
    s->phase = FLIGHT;
}

/* virtual leg (3.12-3.13) plus thrust along r by VMC (3.7); attitude (3.3) at the hip */
static void stance(const S *s, const Kin *k, const double r[2], double length, double pitch,
                   double rate, double tau[2])
{
    double axial, sc, hip, knee;
    if (length < QC_MIN_SPRING_LENGTH) {
        tau[0] = tau[1] = 0.0;
        return;
    }
    axial = s->p.virtual_leg_stiffness * (s->r0 - length); /* eq. 3.12 */
    if (s->phase == THRUST) {
        axial += s->thrust;
    }
    sc = qc_py_max(0.0, axial) / length; /* push only; eq. 3.13 along r */
    vmc_torques(k, sc * r[0], sc * r[1], &hip, &knee);
    tau[0] = hip - attitude_torque(pitch, rate, s->p.gains_k_pitch, s->p.gains_d_pitch);
    tau[1] = knee;
}

/* foot placement (3.1) through IK, swing PD (3.11) */
static void swing(const S *s, const Kin *k, const double *q, const double *dq, double vx_des,
                  double tau[2])
{
    const P *p = &s->p;
    int rising = !s->has_apex_com;
    double x_f = qc_saturate(qc_foot_placement(k->v_com[0], vx_des, s->stance_time,
                                               p->gains_k_foot, s->integral),
                             p->placement_max_offset);
    double h = p->placement_touchdown_height - (rising ? p->swing_clearance : 0.0);
    /* target relative to the body CoG, world then body frame (inverse pitch rotation) */
    double wx = k->com[0] + x_f - q[X], wz = k->com[1] - h - q[Z];
    double u = k->cos_p * wx - k->sin_p * wz, w = k->sin_p * wx + k->cos_p * wz;
    double angles[3];
    (void)qc_chain_ik(u, 0.0, w, s->d.foot_chain[0], s->d.foot_chain[1], s->d.foot_chain[2],
                      angles);
    tau[0] = qc_swing_pd(angles[1], q[HIP], dq[HIP], p->swing_kp[0], p->swing_kd[0],
                         p->swing_torque_limit);
    tau[1] = qc_swing_pd(angles[2], q[KNEE], dq[KNEE], p->swing_kp[1], p->swing_kd[1],
                         p->swing_torque_limit);
}

/* --- the law's functions --------------------------------------------------------------------- */

static double sample_period(const void *params) { return ((const P *)params)->control_sample_period; }

/* the cross-checks of controller/params.py (LegChain, Stance) and controller/hopper/params.py
 * (HopperParams), in the order the Python schema runs them */
static int cross_checks(const P *p, char *err, size_t errlen)
{
    char a[40], b[40];
    double reach;
    if (qc_check_leg_chain(p->robot_hip_com, p->robot_hip_length, p->robot_thigh_com,
                           p->robot_thigh_length, p->robot_shank_com, p->robot_shank_length, err,
                           errlen)
        || qc_check_stance(p->stance_t_initial, p->stance_t_min, p->stance_t_max,
                           p->stance_filter, err, errlen)
        || qc_check_swing_torque(p->swing_torque_limit, p->limits_torque, err, errlen)) {
        return QC_LAW_ERROR;
    }
    reach = p->robot_thigh_length + p->robot_shank_length;
    if (p->placement_touchdown_height >= reach) {
        qc_format_double(a, sizeof a, p->placement_touchdown_height);
        qc_format_double(b, sizeof b, reach);
        return qc_fail(err, errlen, "placement.touchdown_height = %s m: expected < the leg's "
                       "reach %s m (hip to foot, straight knee)", a, b);
    }
    if (p->swing_clearance >= p->placement_touchdown_height) {
        qc_format_double(a, sizeof a, p->swing_clearance);
        qc_format_double(b, sizeof b, p->placement_touchdown_height);
        return qc_fail(err, errlen, "swing.clearance = %s m: expected < "
                       "placement.touchdown_height = %s m", a, b);
    }
    return QC_LAW_OK;
}

static void derive(const P *p, QcHopperDerived *d)
{
    d->mass = p->robot_body_mass + p->robot_hip_mass + p->robot_thigh_mass + p->robot_shank_mass;
    d->foot_chain[0] = p->robot_hip_length;
    d->foot_chain[1] = p->robot_thigh_length;
    d->foot_chain[2] = p->robot_shank_length;
    d->com_chain[0] = (p->robot_hip_mass * p->robot_hip_com
                       + (p->robot_thigh_mass + p->robot_shank_mass) * p->robot_hip_length)
                      / d->mass;
    d->com_chain[1] = (p->robot_thigh_mass * p->robot_thigh_com
                       + p->robot_shank_mass * p->robot_thigh_length) / d->mass;
    d->com_chain[2] = p->robot_shank_mass * p->robot_shank_com / d->mass;
}

static int init(void *state, const void *params, char *err, size_t errlen)
{
    S *s = (S *)state;
    const P *p = (const P *)params;
    if (qc_check_table(PARAMS, CHECKS, QC_COUNT(PARAMS), p, err, errlen)
        || cross_checks(p, err, errlen)) {
        return QC_LAW_ERROR;
    }
    memset(s, 0, sizeof *s);
    s->p = *p;
    derive(p, &s->d);
    s->phase = FLIGHT;
    s->stance_time = p->stance_t_initial;
    return QC_LAW_OK;
}

static int reset(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen)
{
    S *s = (S *)state;
    Kin k;
    (void)err;
    (void)errlen;
    kinematics(s, q, dq, &k);
    s->t_prev = s->t_event = t0;
    s->phase = FLIGHT;
    s->stance_time = s->p.stance_t_initial;
    s->apex = 0.0;
    s->thrust = 0.0;
    s->bias = 0.0;
    s->integral = 0.0;
    s->offset = q[Z] - k.com[1]; /* body CoG above the CoM, until an apex is measured */
    s->z_max = q[Z];
    s->r0 = 0.0;
    s->apex_com = 0.0;
    s->has_apex_com = 0;
    s->after_liftoff = 0;
    s->ready = 1;
    return QC_LAW_OK;
}

static int step(void *state, double t, const double *q, const double *dq, const int32_t *contact,
                const double *command, double *torque, double *diag, char *err, size_t errlen)
{
    S *s = (S *)state;
    const P *p = &s->p;
    Kin k;
    double dt, vx_des = command[0], apex_des = command[1], r[2], length, tau[N_JOINTS];
    int on_ground = contact[0] != 0, lost, j;
    if (qc_check_step_time("Hopper", s->ready, t, s->t_prev, err, errlen)) {
        return QC_LAW_ERROR;
    }
    dt = t - s->t_prev;
    s->t_prev = t;
    kinematics(s, q, dq, &k);
    if (p->gains_k_foot_int > 0.0) {
        s->integral = qc_saturate(s->integral + p->gains_k_foot_int * (k.v_com[0] - vx_des) * dt,
                                  p->placement_max_integral);
    }

    /* transitions, at most one per sample */
    r[0] = k.com[0] - k.foot[0];
    r[1] = k.com[1] - k.foot[1];
    length = qc_py_hypot(r[0], r[1]);
    if (s->phase == FLIGHT) {
        s->z_max = qc_py_max(s->z_max, q[Z]);
        if (!s->has_apex_com && k.v_com[1] <= 0.0) {
            s->apex_com = k.com[1]; /* the CoM's apex of this flight */
            s->has_apex_com = 1;
        }
        if (on_ground && t - s->t_event >= p->guards_min_flight) {
            touchdown(s, t, length, apex_des);
        }
    } else {
        lost = !on_ground && t - s->t_event >= p->guards_min_stance;
        if (s->phase == COMPRESSION && r[0] * k.v_com[0] + r[1] * k.v_com[1] >= 0.0) {
            bottom(s, &k, length, vx_des, apex_des);
        } else if (lost || (s->phase == THRUST && length >= s->r0)) {
            liftoff(s, t, q);
        }
    }

    /* torques */
    if (s->phase == FLIGHT) {
        swing(s, &k, q, dq, vx_des, tau);
    } else {
        stance(s, &k, r, length, q[PITCH], dq[PITCH], tau);
    }
    for (j = 0; j < N_JOINTS; j++) {
        torque[j] = qc_saturate(tau[j], p->limits_torque);
    }
    diag[0] = (double)s->phase;
    diag[1] = s->stance_time;
    diag[2] = s->apex;
    diag[3] = s->thrust;
    return QC_LAW_OK;
}

static int check_state(const void *state, const void *params, char *err, size_t errlen)
{
    const S *s = (const S *)state;
    S fresh;
    const double *reals[] = {&s->t_prev, &s->t_event, &s->bias, &s->integral, &s->offset,
                             &s->z_max, &s->r0};
    static const char *const NAMES[] = {"t_prev", "t_event", "bias", "integral", "offset",
                                        "z_max", "r0"};
    int i;
    char a[40];
    if (init(&fresh, params, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (qc_check_state_params(PARAMS, QC_COUNT(PARAMS), &s->p, &fresh.p, 0, err, errlen)
        || qc_check_derived(&s->d, &fresh.d, sizeof s->d, err, errlen)
        || qc_check_phase(s->phase, N_PHASES, err, errlen)
        || qc_check_flag("ready", s->ready, err, errlen)
        || qc_check_flag("has_apex_com", s->has_apex_com, err, errlen)
        || qc_check_flag("after_liftoff", s->after_liftoff, err, errlen)) {
        return QC_LAW_ERROR;
    }
    /* what a step reads must be finite */
    for (i = 0; i < QC_COUNT(NAMES); i++) {
        if (!qc_finite(*reals[i])) {
            qc_format_double(a, sizeof a, *reals[i]);
            return qc_fail(err, errlen, "state: %s = %s, expected a finite number", NAMES[i], a);
        }
    }
    if (s->has_apex_com && !qc_finite(s->apex_com)) {
        qc_format_double(a, sizeof a, s->apex_com);
        return qc_fail(err, errlen, "state: apex_com = %s, expected a finite number", a);
    }
    if (qc_check_stance_time(s->stance_time, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (!qc_finite(s->apex) || !qc_finite(s->thrust)) {
        return qc_fail(err, errlen, "state: apex and thrust must be finite");
    }
    return QC_LAW_OK;
}

static const QcLaw LAW = {
    QC_LAW_API_VERSION,
    "HopperController",
    "Sampled Raibert hopper (thrust, foot placement 3.1, attitude 3.3) for the 2D leg",
    1, /* state_version */
    sizeof(P),
    sizeof(S),
    QC_COUNT(PARAMS),
    PARAMS,
    N_Q,
    N_FEET,
    N_COMMAND,
    N_JOINTS,
    N_DIAG,
    DIAG,
    COMMANDS,
    sample_period,
    init,
    reset,
    step,
    check_state,
};

const QcLaw *qc_hopper_law(void) { return &LAW; }

void qc_hopper_kinematics(const void *state, const double *q, const double *dq, double out[12])
{
    Kin k;
    kinematics((const S *)state, q, dq, &k);
    out[0] = k.com[0];
    out[1] = k.com[1];
    out[2] = k.v_com[0];
    out[3] = k.v_com[1];
    out[4] = k.foot[0];
    out[5] = k.foot[1];
    memcpy(out + 6, k.jac, sizeof k.jac);
    out[10] = k.cos_p;
    out[11] = k.sin_p;
}

const QcParam *qc_hopper_state_fields(int32_t *n)
{
    *n = QC_COUNT(STATE_FIELDS);
    return STATE_FIELDS;
}
