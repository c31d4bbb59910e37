/* The sampled Raibert trot controller (see raibert.h), every expression in the operation order
 * of the Python reference tests/controller/reference/raibert/core.py and raibert/sample.py. */
#include "raibert.h"

#include <math.h>
#include <string.h>

#include "kinematics.h"
#include "laws.h"
#include "qc_util.h"
#include "terrain.h"

#define N_LEGS QC_RAIBERT_N_LEGS
#define N_PHASES QC_RAIBERT_N_PHASES
#define N_Q 18       /* generalized coordinates (params/contract.py) */
#define N_JOINTS 12  /* legs FL, FR, RL, RR, each (HAA, HFE, KFE) */
#define N_COMMAND 3  /* vx_des, vy_des (heading frame, m/s), yaw_des (rad) */
#define N_DIAG 5     /* phase, stance_time, F_virtual[1..3] */
#define PAIR 2       /* legs of a diagonal pair */
#define Q_ROLL 3     /* indices into q of the body attitude */
#define Q_PITCH 4
#define Q_YAW 5
#define Q_KFE(i) (6 + 3 * (i) + 2) /* index into q of leg i's knee */
#define Q_HAA(i) (6 + 3 * (i))     /* of leg i's first joint */
/* guess of the time between touchdowns (s) until one is measured (core.py) */
#define STEP_PERIOD_INITIAL 0.3

enum { STANCE = 0, RETRACT = 1, PREPARE = 2 };           /* what a leg does (phases.py) */
enum { REFERENCE_APEX = 0, REFERENCE_FIRST_TOUCHDOWN = 1 }; /* energy.reference */
enum { MODE_EXTENSION = 0, MODE_STANCE = 1 };             /* energy.mode */

/* the diagonal pairs (legs FL 0, FR 1, RL 2, RR 3): pair 0 FL+RR, pair 1 FR+RL */
static const int PAIRS[2][PAIR] = {{0, 3}, {1, 2}};
/* ROLES[phase][leg] (phases.py: own pair stance/retract, the other retract/prepare) */
static const int ROLES[N_PHASES][N_LEGS] = {
    {STANCE, RETRACT, RETRACT, STANCE},
    {RETRACT, PREPARE, PREPARE, RETRACT},
    {RETRACT, STANCE, STANCE, RETRACT},
    {PREPARE, RETRACT, RETRACT, PREPARE},
};
/* sign of each hip along body x and y (front +, left +), params/contract.py LEG_SIGNS */
static const double LEG_SIGNS[N_LEGS][2] = {{1.0, 1.0}, {1.0, -1.0}, {-1.0, 1.0}, {-1.0, -1.0}};

static const char *const GAIN_SETS[QC_RAIBERT_N_GAIN_SETS] = {"empirical", "optimized", "tuned"};
static const char *const ENERGY_REFERENCES[] = {"apex", "first_touchdown"};
static const char *const ENERGY_MODES[] = {"extension", "stance"};

typedef QcRaibertParams P;

#define GAINS(X, k, name)                                                               \
    X(REAL, gains[k].k_pitch, "gains." name ".k_pitch", NONNEGATIVE, "N/rad")           \
    X(REAL, gains[k].d_pitch, "gains." name ".d_pitch", NONNEGATIVE, "N s/rad")         \
    X(REAL, gains[k].k_roll, "gains." name ".k_roll", NONNEGATIVE, "N/rad")             \
    X(REAL, gains[k].d_roll, "gains." name ".d_roll", NONNEGATIVE, "N s/rad")           \
    X(REAL, gains[k].k_foot, "gains." name ".k_foot", NONNEGATIVE, "s")                 \
    X(REAL, gains[k].k_foot_int, "gains." name ".k_foot_int", NONNEGATIVE, "-")

/* every parameter once, in the order of params/raibert.toml and its schema
 * (controller/params.py RaibertParams): kind, member, FMI name, check, unit */
#define RAIBERT_PARAMS(X)                                                                     \
    X(REAL, control_sample_period, "control.sample_period", POSITIVE, "s")                    \
    X(CHOICE, control_gain_set, "control.gain_set", GAIN_SETS, "-")                           \
    QC_LEG_CHAIN_PARAMS(X)                                                                    \
    X(REAL, robot_body_length, "robot.body_length", POSITIVE, "m")                            \
    X(REAL, robot_body_width, "robot.body_width", POSITIVE, "m")                              \
    QC_STANCE_PARAMS(X)                                                                       \
    X(REAL, guards_knee_liftoff, "guards.knee_liftoff", POSITIVE, "rad")                      \
    X(REAL, guards_knee_touchdown, "guards.knee_touchdown", POSITIVE, "rad")                  \
    X(REAL, guards_min_stance, "guards.min_stance", NONNEGATIVE, "s")                         \
    X(REAL, virtual_leg_stiffness, "virtual_leg.stiffness", POSITIVE, "N/m")                  \
    X(BOOL, extensions_carry_leg_weight, "extensions.carry_leg_weight", NONE, "-")            \
    X(BOOL, extensions_rest_length_floor, "extensions.rest_length_floor", NONE, "-")          \
    X(BOOL, extensions_lateral_integral, "extensions.lateral_integral", NONE, "-")            \
    X(BOOL, extensions_liftoff_all_feet_lost, "extensions.liftoff_all_feet_lost", NONE, "-")  \
    X(BOOL, terrain_contact_heights, "terrain.contact_heights", NONE, "-")                    \
    X(BOOL, terrain_attitude, "terrain.attitude", NONE, "-")                                  \
    X(BOOL, terrain_friction_cone, "terrain.friction_cone", NONE, "-")                        \
    X(REAL, terrain_mu, "terrain.mu", NONNEGATIVE, "-")                                       \
    X(REAL, placement_touchdown_height, "placement.touchdown_height", POSITIVE, "m")          \
    X(REAL, placement_max_offset, "placement.max_offset", POSITIVE, "m")                      \
    X(REAL, placement_max_integral, "placement.max_integral", NONNEGATIVE, "m")               \
    QC_VEC3(X, swing_kp, "swing.kp", NONNEGATIVE, "N m/rad")                                  \
    QC_VEC3(X, swing_kd, "swing.kd", NONNEGATIVE, "N m s/rad")                                \
    X(REAL, swing_torque_limit, "swing.torque_limit", POSITIVE, "N m")                        \
    QC_VEC3(X, swing_retract_foot, "swing.retract_foot", ANY, "m")                            \
    X(REAL, energy_c, "energy.c", NONNEGATIVE, "1/m^2")                                       \
    X(REAL, energy_max_error, "energy.max_error", NONNEGATIVE, "J")                           \
    X(REAL, energy_hop_height, "energy.hop_height", NONNEGATIVE, "m")                         \
    X(CHOICE, energy_reference, "energy.reference", ENERGY_REFERENCES, "-")                   \
    X(CHOICE, energy_mode, "energy.mode", ENERGY_MODES, "-")                                  \
    X(BOOL, yaw_enabled, "yaw.enabled", NONE, "-")                                            \
    X(REAL, yaw_k, "yaw.k", NONNEGATIVE, "-")                                                 \
    X(REAL, yaw_d, "yaw.d", NONNEGATIVE, "s")                                                 \
    X(REAL, yaw_max_angle, "yaw.max_angle", POSITIVE, "rad")                                  \
    X(REAL, limits_torque, "limits.torque", POSITIVE, "N m")                                  \
    GAINS(X, 0, "empirical") GAINS(X, 1, "optimized") GAINS(X, 2, "tuned")

QC_PARAM_TABLES(RAIBERT_PARAMS);

typedef QcRaibertState S;
#define SREAL(m, name) {name, QC_REAL, offsetof(S, m), NULL, 0},
#define SINT(m, name) {name, QC_INTEGER, offsetof(S, m), NULL, 0},
#define SVEC2(m, name) SREAL(m[0], name "[1]") SREAL(m[1], name "[2]")
#define SVEC3(m, name) SVEC2(m, name) SREAL(m[2], name "[3]")
/* a legs x 3 array, flattened leg by leg: name[1..12] */
#define SLEGS3(m, name)                                                                       \
    SREAL(m[0][0], name "[1]") SREAL(m[0][1], name "[2]") SREAL(m[0][2], name "[3]")          \
    SREAL(m[1][0], name "[4]") SREAL(m[1][1], name "[5]") SREAL(m[1][2], name "[6]")          \
    SREAL(m[2][0], name "[7]") SREAL(m[2][1], name "[8]") SREAL(m[2][2], name "[9]")          \
    SREAL(m[3][0], name "[10]") SREAL(m[3][1], name "[11]") SREAL(m[3][2], name "[12]")
#define SINT4(m, name)                                                                        \
    SINT(m[0], name "[1]") SINT(m[1], name "[2]") SINT(m[2], name "[3]") SINT(m[3], name "[4]")

/* the state's members beyond the parameters' copy, by the Python core's attribute names
 * (derived.* are what init derives from the parameters) */
static const QcParam STATE_FIELDS[] = {
    SVEC3(d.foot_chain, "derived.foot_chain") SVEC3(d.com_chain, "derived.com_chain")
    SLEGS3(d.hips, "derived.hips") SREAL(d.mass, "derived.mass")
    SREAL(d.leg_mass, "derived.leg_mass") SREAL(d.carried_weight, "derived.carried_weight")
    SVEC3(d.hip_com, "derived.hip_com") SVEC3(d.q_retract, "derived.q_retract")
    SREAL(t_prev, "t_prev") SREAL(stance_time, "stance_time")
    SREAL(energy_error, "energy_error") SVEC2(integral, "integral")
    SREAL(energy_ref, "energy_ref") SREAL(r0, "r0") SREAL(e_touchdown, "e_touchdown")
    SREAL(t_touchdown, "t_touchdown") SREAL(climb_energy, "climb_energy")
    SREAL(step_period, "step_period") SREAL(beta, "beta")
    SVEC3(virtual_force, "virtual_force") SLEGS3(leg_forces, "leg_forces")
    SLEGS3(joint_targets, "joint_targets") SVEC3(com, "com") SVEC3(v_com, "v_com")
    SLEGS3(contact_points, "contact_points") SVEC3(plane, "plane")
    SINT(phase, "phase") SINT(ready, "ready") SINT(has_energy_ref, "has_energy_ref")
    SINT(measure_stance, "measure_stance") SINT4(touched, "touched")
    SINT4(had_contact, "had_contact") SINT4(ik_clamped, "ik_clamped")
};

static const QcDiag DIAG[N_DIAG] = {
    {"phase", QC_INTEGER, "",
     "state machine phase: 0 stanceFLRR, 1 flightFLRR, 2 stanceFRRL, 3 flightFRRL (Fig. 3.7)"},
    {"stance_time", QC_REAL, "s", "stance duration estimate T_st"},
    {"F_virtual[1]", QC_REAL, "N", "virtual-leg force (eqs. 3.12-3.13), world frame"},
    {"F_virtual[2]", QC_REAL, "N", "virtual-leg force (eqs. 3.12-3.13), world frame"},
    {"F_virtual[3]", QC_REAL, "N", "virtual-leg force (eqs. 3.12-3.13), world frame"},
};

static const char *const COMMANDS[N_COMMAND] = {"vx_des", "vy_des", "yaw_des"};

/* One sample's kinematics (tests/controller/reference/raibert/sample.py): world frame unless
 * said otherwise */
typedef struct Kin {
    const double *q, *dq;
    double rot[9];             /* body to world */
    double com[3], v_com[3];   /* whole-robot CoM and its velocity */
    double feet[N_LEGS][3];    /* feet relative to their hips, hip frame */
    double jacs[N_LEGS][9];    /* foot Jacobians, hip frame */
    double com_jacs[N_LEGS][9]; /* Jacobians of each leg's share of the CoM (com_chain) */
    double cos_yaw, sin_yaw;   /* heading frame = world rotated by the yaw */
} Kin;

/* the legs in stance in a stance phase, or preparing for stance in a flight phase */
static const int *stance_pair(int32_t phase)
{
    return phase % 2 == 0 ? PAIRS[phase / 2] : PAIRS[1 - phase / 2];
}

static const QcGainSet *gains(const S *s) { return &s->p.gains[s->p.control_gain_set]; }

static void sample_kinematics(const S *s, const double *q, const double *dq, Kin *k)
{
    const QcRaibertDerived *d = &s->d;
    double w[3], wo[3], pc[3], ox = d->hip_com[0], oy = d->hip_com[1], oz = d->hip_com[2];
    double ux = 0.0, uy = 0.0, uz = 0.0; /* the CoM offset's rate due to the joints, body frame */
    const double *r = k->rot;
    QcAngles att, legs;
    int i;
    k->q = q;
    k->dq = dq;
    qc_angles(q[Q_ROLL], q[Q_PITCH], q[Q_YAW], &att); /* each sine once (kinematics.h) */
    qc_rotation_at(&att, k->rot);
    qc_omega_world_at(&att, dq[Q_ROLL], dq[Q_PITCH], dq[Q_YAW], w);
    for (i = 0; i < N_LEGS; i++) {
        int j0 = Q_HAA(i);
        double da = dq[j0], db = dq[j0 + 1], dc = dq[j0 + 2];
        const double *jc = k->com_jacs[i];
        qc_angles(q[j0], q[j0 + 1], q[j0 + 2], &legs);
        qc_chain_fk_jacobian_at(&legs, d->foot_chain[0], d->foot_chain[1], d->foot_chain[2],
                                k->feet[i], k->jacs[i]);
        qc_chain_fk_jacobian_at(&legs, d->com_chain[0], d->com_chain[1], d->com_chain[2], pc,
                                k->com_jacs[i]);
        ox += pc[0];
        oy += pc[1];
        oz += pc[2];
        ux += jc[1] * db + jc[2] * dc;
        uy += jc[3] * da + jc[4] * db + jc[5] * dc;
        uz += jc[6] * da + jc[7] * db + jc[8] * dc;
    }
    /* CoM offset in world axes, and the CoM position and velocity */
    qc_rotate(r, ox, oy, oz, wo);
    k->com[0] = q[0] + wo[0];
    k->com[1] = q[1] + wo[1];
    k->com[2] = q[2] + wo[2];
    k->v_com[0] = dq[0] + w[1] * wo[2] - w[2] * wo[1] + r[0] * ux + r[1] * uy + r[2] * uz;
    k->v_com[1] = dq[1] + w[2] * wo[0] - w[0] * wo[2] + r[3] * ux + r[4] * uy + r[5] * uz;
    k->v_com[2] = dq[2] + w[0] * wo[1] - w[1] * wo[0] + r[6] * ux + r[7] * uy + r[8] * uz;
    k->cos_yaw = att.cc;
    k->sin_yaw = att.sc;
}

/* foot i in the world frame (m) */
static void foot_world(const S *s, const Kin *k, int i, double out[3])
{
    const double *h = s->d.hips[i], *f = k->feet[i], *r = k->rot, *q = k->q;
    double x = h[0] + f[0], y = h[1] + f[1], z = h[2] + f[2];
    out[0] = q[0] + r[0] * x + r[1] * y + r[2] * z;
    out[1] = q[1] + r[3] * x + r[4] * y + r[5] * z;
    out[2] = q[2] + r[6] * x + r[7] * y + r[8] * z;
}

/* the ground the energy and the touchdowns refer to: the local terrain with
 * terrain.contact_heights, else the thesis's floor z = 0 */
static double ground_height(const S *s, double x, double y)
{
    return s->p.terrain_contact_heights ? qc_plane_height(s->plane, x, y) : 0.0;
}

/* r = virtual hip (CoM) - virtual foot (midpoint of the pair's feet), world (m) */
static void spring(const S *s, const Kin *k, const int *pair, double r[3])
{
    double fx = 0.0, fy = 0.0, fz = 0.0, f[3];
    int i;
    for (i = 0; i < PAIR; i++) {
        foot_world(s, k, pair[i], f);
        fx += f[0];
        fy += f[1];
        fz += f[2];
    }
    r[0] = k->com[0] - fx / (double)PAIR;
    r[1] = k->com[1] - fy / (double)PAIR;
    r[2] = k->com[2] - fz / (double)PAIR;
}

/* contact points of the feet that have just touched down, and the plane through all four */
static void update_terrain(S *s, const Kin *k, const int32_t *contact)
{
    int32_t is_new[N_LEGS];
    int i;
    if (qc_new_touchdowns(s->had_contact, contact, N_LEGS, is_new) == 0) {
        return;
    }
    for (i = 0; i < N_LEGS; i++) {
        if (is_new[i]) {
            foot_world(s, k, i, s->contact_points[i]);
        }
    }
    qc_fit_plane(&s->contact_points[0][0], N_LEGS, s->plane);
}

/* touchdown: |r0| (3.12), the touchdown energy (3.18), the start time */
static void begin_stance(S *s, double t, const Kin *k, const int32_t *contact, int measured)
{
    const int *pair = stance_pair(s->phase);
    const double *com = k->com;
    double r[3];
    int i;
    spring(s, k, pair, r);
    s->r0 = pow(r[0] * r[0] + r[1] * r[1] + r[2] * r[2], 0.5); /* Python's ** 0.5 */
    if (measured && s->p.extensions_rest_length_floor) {
        s->r0 = qc_py_max(s->r0, s->p.placement_touchdown_height);
    }
    s->e_touchdown = qc_energy(s->d.mass, s->p.robot_gravity,
                               com[2] - ground_height(s, com[0], com[1]), k->v_com);
    if (!s->has_energy_ref && s->p.energy_reference == REFERENCE_FIRST_TOUCHDOWN) {
        s->energy_ref = s->e_touchdown; /* thesis: the first calculation is the reference */
        s->has_energy_ref = 1;
    }
    if (measured && s->measure_stance) { /* two touchdowns in a row: one step */
        s->step_period = qc_py_min(qc_py_max(t - s->t_touchdown, 0.5 * STEP_PERIOD_INITIAL),
                                   4.0 * STEP_PERIOD_INITIAL);
    }
    s->climb_energy = s->p.terrain_contact_heights
                          ? qc_climb_energy(s->plane, com, k->v_com, s->step_period,
                                            s->d.mass * s->p.robot_gravity)
                          : 0.0;
    s->t_touchdown = t;
    s->measure_stance = measured;
    for (i = 0; i < N_LEGS; i++) {
        s->touched[i] = 0;
    }
    for (i = 0; i < PAIR; i++) {
        s->touched[pair[i]] = contact[pair[i]] != 0;
    }
}

/* lift-off: measure the stance duration (§3.2.3), enter the flight phase */
static void end_stance(S *s, double t)
{
    if (s->measure_stance) {
        s->stance_time = qc_measure_stance_time(s->stance_time, t - s->t_touchdown,
                                                s->p.stance_filter, s->p.stance_t_min,
                                                s->p.stance_t_max);
    }
    s->phase = s->phase + 1;
}

/* virtual leg (3.12-3.13) and energy (3.18-3.19) forces of the stance pair: the sum of the
 * legs' shares (world, N), returned force_z (the signed vertical force guard 3.9 tests, N) and
 * the shares per leg of the pair (world, N); updates energy_error */
static double stance_forces(S *s, const Kin *k, const int *pair, double e_ref_apex,
                            double total[3], double shares[PAIR][3])
{
    const P *p = &s->p;
    const double *com = k->com, *v = k->v_com;
    double r[3], f[3], line[3], foot[3], length, e_ref, bound, f_e = 0.0, force_z, thrust;
    double cy = k->cos_yaw, sy = k->sin_yaw, tx = 0.0, ty = 0.0, tz = 0.0;
    int i;
    spring(s, k, pair, r);
    length = qc_virtual_leg_force(r, s->r0, p->virtual_leg_stiffness, f);
    e_ref = s->has_energy_ref ? s->energy_ref : e_ref_apex;
    /* plus the potential energy the next step must gain on rising terrain (0 on level) */
    bound = p->energy_max_error + fabs(s->climb_energy);
    s->energy_error = qc_saturate(e_ref - s->e_touchdown, p->energy_max_error) + s->climb_energy;
    if (p->energy_mode == MODE_STANCE
        || (length > QC_MIN_SPRING_LENGTH && r[0] * v[0] + r[1] * v[1] + r[2] * v[2] > 0.0)) {
        f_e = qc_energy_force(s->energy_error, bound, s->r0, length, p->energy_c);
    }
    force_z = f[2] + f_e;
    /* each leg: 1/n of the axial thrust (push only); along its own line with yaw control,
     * along r without (laws.leg_thrust) */
    thrust = qc_py_max(0.0, p->virtual_leg_stiffness * (s->r0 - length)) / (double)PAIR;
    for (i = 0; i < PAIR; i++) {
        const double *use = r;
        if (p->yaw_enabled) {
            const double *h = s->d.hips[pair[i]];
            foot_world(s, k, pair[i], foot);
            line[0] = com[0] + cy * h[0] - sy * h[1] - foot[0];
            line[1] = com[1] + sy * h[0] + cy * h[1] - foot[1];
            line[2] = com[2] - foot[2];
            use = line;
        }
        qc_leg_thrust(use, thrust, shares[i]);
        shares[i][2] += f_e / (double)PAIR;
        tx = tx + shares[i][0];
        ty = ty + shares[i][1];
        tz = tz + shares[i][2];
    }
    total[0] = tx;
    total[1] = ty;
    total[2] = tz;
    return force_z;
}

/* VMC (3.7) for the stance pair, with the attitude forces (3.14-3.15) and 3.16-3.17 */
static void stance_torques(S *s, const Kin *k, const double shares[PAIR][3], double *tau)
{
    const P *p = &s->p;
    const QcGainSet *g = gains(s);
    const double *q = k->q, *dq = k->dq, *r = k->rot;
    const int *pair = stance_pair(s->phase);
    double roll_ref = 0.0, pitch_ref = 0.0, f_pitch, f_roll, n[3] = {0.0, 0.0, 1.0};
    double up[3], b[3], t_haa, t_hfe, wt[3];
    int m;
    if (p->terrain_attitude) { /* body parallel to the local terrain */
        qc_plane_attitude(s->plane, k->cos_yaw, k->sin_yaw, &roll_ref, &pitch_ref);
    }
    f_pitch = qc_attitude_force(q[Q_PITCH] - pitch_ref, dq[Q_PITCH], g->k_pitch, g->d_pitch);
    f_roll = qc_attitude_force(q[Q_ROLL] - roll_ref, dq[Q_ROLL], g->k_roll, g->d_roll);
    if (p->terrain_friction_cone) {
        qc_plane_normal(s->plane, n);
    }
    up[0] = r[6];
    up[1] = r[7];
    up[2] = r[8];
    for (m = 0; m < PAIR; m++) {
        int i = pair[m], j0 = 3 * i;
        double sx = LEG_SIGNS[i][0], sgn_y = LEG_SIGNS[i][1];
        const double *jac = k->jacs[i];
        double *fw = s->leg_forces[i];
        fw[0] = shares[m][0];
        fw[1] = shares[m][1];
        fw[2] = shares[m][2] + qc_stance_hip_force(sx, sgn_y, f_pitch, f_roll);
        if (p->terrain_friction_cone) { /* the foot also bears its leg's weight if carried */
            qc_inside_cone(fw, n, p->terrain_mu, s->d.carried_weight);
        }
        /* body frame force, then tau = -J^T F_body */
        qc_rotate_back(r, fw[0], fw[1], fw[2], b);
        qc_compensation_torques(sx, sgn_y, f_pitch, f_roll, p->robot_body_length,
                                p->robot_body_width, &t_haa, &t_hfe);
        tau[j0] = -(jac[0] * b[0] + jac[3] * b[1] + jac[6] * b[2]) + t_haa;
        tau[j0 + 1] = -(jac[1] * b[0] + jac[4] * b[1] + jac[7] * b[2]) + t_hfe;
        tau[j0 + 2] = -(jac[2] * b[0] + jac[5] * b[1] + jac[8] * b[2]);
        if (p->extensions_carry_leg_weight) {
            qc_leg_weight_torques(jac, k->com_jacs[i], up, s->d.mass, s->d.leg_mass,
                                  p->robot_gravity, wt);
            tau[j0] += wt[0];
            tau[j0 + 1] += wt[1];
            tau[j0 + 2] += wt[2];
        }
    }
}

/* joint targets putting foot i at its touchdown point (3.4-3.5, Fig. 3.8) */
static void prepare_target(S *s, const Kin *k, int i, double beta, double dx, double dy,
                           double target[3])
{
    const P *p = &s->p;
    const double *h = s->d.hips[i], *com = k->com, *q = k->q, *r = k->rot;
    double ox, oy, tx, ty, wx, wy, wz, b[3];
    double cy = k->cos_yaw, sy = k->sin_yaw;
    qc_placement_offset(h[0], h[1], beta, dx, dy, p->placement_max_offset, &ox, &oy);
    /* world target minus body CoG: heading offset rotated by the yaw, height below the CoM
     * equal for both feet of the pair (Fig. 3.8) */
    tx = com[0] + cy * ox - sy * oy;
    ty = com[1] + sy * ox + cy * oy;
    wx = tx - q[0];
    wy = ty - q[1];
    wz = com[2] - p->placement_touchdown_height - q[2];
    if (p->terrain_contact_heights) { /* the terrain's rise from under the CoM to the target */
        wz += ground_height(s, tx, ty) - ground_height(s, com[0], com[1]);
    }
    /* hip frame: R^T (world - CoG) - hip offset */
    qc_rotate_back(r, wx, wy, wz, b);
    s->ik_clamped[i] = qc_chain_ik(b[0] - h[0], b[1] - h[1], b[2] - h[2], s->d.foot_chain[0],
                                   s->d.foot_chain[1], s->d.foot_chain[2], target);
}

/* --- the law's functions --------------------------------------------------------------------- */

static double sample_period(const void *params) { return ((const P *)params)->control_sample_period; }

/* the cross-checks of controller/params.py (__post_init__ of LegChain, Stance, Guards,
 * RaibertParams), in the order the Python schema runs them */
static int cross_checks(const P *p, char *err, size_t errlen)
{
    char a[40], b[40];
    double bound, reach;
    if (qc_check_leg_chain(p->robot_hip_com, p->robot_hip_length, p->robot_thigh_com,
                           p->robot_thigh_length, p->robot_shank_com, p->robot_shank_length, err,
                           errlen)
        || qc_check_stance(p->stance_t_initial, p->stance_t_min, p->stance_t_max,
                           p->stance_filter, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (p->guards_knee_liftoff >= p->guards_knee_touchdown) {
        qc_format_double(a, sizeof a, p->guards_knee_liftoff);
        qc_format_double(b, sizeof b, p->guards_knee_touchdown);
        return qc_fail(err, errlen, "guards.knee_liftoff = %s rad: expected < "
                       "guards.knee_touchdown = %s rad (hysteresis between eqs. 3.9 and 3.10)",
                       a, b);
    }
    if (qc_check_swing_torque(p->swing_torque_limit, p->limits_torque, err, errlen)) {
        return QC_LAW_ERROR;
    }
    /* eq. 3.19 must not flip the sign of the leg force that guard 3.9 tests */
    bound = p->energy_c * p->energy_max_error;
    if (bound >= p->virtual_leg_stiffness) {
        qc_format_double(a, sizeof a, bound);
        qc_format_double(b, sizeof b, p->virtual_leg_stiffness);
        return qc_fail(err, errlen, "energy.c * energy.max_error = %s N/m: expected < "
                       "virtual_leg.stiffness = %s N/m, so that the energy force (3.19) cannot "
                       "reverse the virtual-leg force (3.13)", a, b);
    }
    reach = p->robot_thigh_length + p->robot_shank_length + p->robot_hip_length;
    if (p->placement_touchdown_height >= reach) {
        qc_format_double(a, sizeof a, p->placement_touchdown_height);
        qc_format_double(b, sizeof b, reach);
        return qc_fail(err, errlen, "placement.touchdown_height = %s m: expected < the leg's "
                       "reach %s m", a, b);
    }
    if (p->pad_ != 0) {
        return qc_fail(err, errlen, "parameter block padding = %ld, expected 0", (long)p->pad_);
    }
    return QC_LAW_OK;
}

/* what the Python core's __init__ derives (controller/params.py Robot, core.py) */
static int derive(const P *p, QcRaibertDerived *d, char *err, size_t errlen)
{
    double share, sum;
    char x[40], y[40], z[40];
    int i, j;
    d->foot_chain[0] = p->robot_hip_length;
    d->foot_chain[1] = p->robot_thigh_length;
    d->foot_chain[2] = p->robot_shank_length;
    d->leg_mass = p->robot_hip_mass + p->robot_thigh_mass + p->robot_shank_mass;
    d->mass = p->robot_body_mass + 4.0 * d->leg_mass;
    d->com_chain[0] = (p->robot_hip_mass * p->robot_hip_com
                       + (p->robot_thigh_mass + p->robot_shank_mass) * p->robot_hip_length)
                      / d->mass;
    d->com_chain[1] = (p->robot_thigh_mass * p->robot_thigh_com
                       + p->robot_shank_mass * p->robot_thigh_length) / d->mass;
    d->com_chain[2] = p->robot_shank_mass * p->robot_shank_com / d->mass;
    for (i = 0; i < N_LEGS; i++) {
        d->hips[i][0] = LEG_SIGNS[i][0] * p->robot_body_length / 2.0;
        d->hips[i][1] = LEG_SIGNS[i][1] * p->robot_body_width / 2.0;
        d->hips[i][2] = 0.0;
    }
    d->carried_weight = p->extensions_carry_leg_weight ? d->leg_mass * p->robot_gravity : 0.0;
    /* the hip offsets' share of the CoM: share * sum over legs (Python's sum() from 0) */
    share = d->leg_mass / d->mass;
    for (j = 0; j < 3; j++) {
        sum = 0.0;
        for (i = 0; i < N_LEGS; i++) {
            sum += d->hips[i][j];
        }
        d->hip_com[j] = share * sum;
    }
    if (qc_chain_ik(p->swing_retract_foot[0], p->swing_retract_foot[1], p->swing_retract_foot[2],
                    d->foot_chain[0], d->foot_chain[1], d->foot_chain[2], d->q_retract)) {
        qc_format_double(x, sizeof x, p->swing_retract_foot[0]);
        qc_format_double(y, sizeof y, p->swing_retract_foot[1]);
        qc_format_double(z, sizeof z, p->swing_retract_foot[2]);
        return qc_fail(err, errlen, "swing.retract_foot[1..3] = [%s, %s, %s] m is outside the "
                       "leg's workspace (hip frame; expected a distance from the HFE axis in "
                       "[|thigh - shank|, thigh + shank])", x, y, z);
    }
    return QC_LAW_OK;
}

/* the Python core's _clear_state */
static void clear_state(S *s)
{
    int i;
    memset(s->virtual_force, 0, sizeof s->virtual_force);
    memset(s->leg_forces, 0, sizeof s->leg_forces);
    for (i = 0; i < N_LEGS; i++) {
        memcpy(s->joint_targets[i], s->d.q_retract, sizeof s->d.q_retract);
        s->ik_clamped[i] = 0;
        s->touched[i] = 0;
    }
    memset(s->com, 0, sizeof s->com);
    memset(s->v_com, 0, sizeof s->v_com);
    s->beta = 0.0;
    s->r0 = 0.0;
    s->e_touchdown = 0.0;
    s->t_touchdown = 0.0;
    s->climb_energy = 0.0;
    s->step_period = STEP_PERIOD_INITIAL;
    s->measure_stance = 0;
}

static int init(void *state, const void *params, char *err, size_t errlen)
{
    S *s = (S *)state;
    const P *p = (const P *)params;
    QcRaibertDerived d;
    if (qc_check_table(PARAMS, CHECKS, QC_COUNT(PARAMS), p, err, errlen)
        || cross_checks(p, err, errlen) || derive(p, &d, err, errlen)) {
        return QC_LAW_ERROR;
    }
    memset(s, 0, sizeof *s);
    s->p = *p;
    s->d = d;
    s->phase = 0;
    s->stance_time = p->stance_t_initial;
    s->energy_error = 0.0;
    clear_state(s);
    return QC_LAW_OK;
}

int qc_raibert_reset_phase(void *state, double t0, const double *q, const double *dq,
                           int32_t phase, char *err, size_t errlen)
{
    static const int32_t NO_CONTACT[N_LEGS] = {0, 0, 0, 0};
    S *s = (S *)state;
    Kin k;
    double f[3];
    int i;
    if (phase < 0 || phase >= N_PHASES) {
        return qc_fail(err, errlen, "phase = %ld: expected one of 0..%d", (long)phase,
                       N_PHASES - 1);
    }
    s->t_prev = t0;
    s->phase = phase;
    s->stance_time = s->p.stance_t_initial;
    s->integral[0] = s->integral[1] = 0.0;
    s->energy_ref = 0.0;
    s->has_energy_ref = 0;
    clear_state(s);
    sample_kinematics(s, q, dq, &k);
    memcpy(s->com, k.com, sizeof s->com);
    memcpy(s->v_com, k.v_com, sizeof s->v_com);
    /* before any contact: the thesis's floor under each foot (controller.terrain) */
    for (i = 0; i < N_LEGS; i++) {
        foot_world(s, &k, i, f);
        s->contact_points[i][0] = f[0];
        s->contact_points[i][1] = f[1];
        s->contact_points[i][2] = 0.0;
        s->had_contact[i] = 0;
    }
    s->plane[0] = s->plane[1] = s->plane[2] = 0.0;
    if (phase % 2 == 0) {
        begin_stance(s, t0, &k, NO_CONTACT, 0);
    }
    s->ready = 1;
    return QC_LAW_OK;
}

static int reset(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen)
{
    return qc_raibert_reset_phase(state, t0, q, dq, 0, err, errlen);
}

static int step(void *state, double t, const double *q, const double *dq, const int32_t *contact,
                const double *command, double *torque, double *diag, char *err, size_t errlen)
{
    S *s = (S *)state;
    const P *p = &s->p;
    const QcGainSet *g = gains(s);
    const int *pair, *roles;
    Kin k;
    double dt, vhx, vhy, e_ref_apex, total[3], shares[PAIR][3], force_z = 0.0, knees[PAIR];
    double vx_des = command[0], vy_des = command[1], yaw_des = command[2];
    double beta = 0.0, dx = 0.0, dy = 0.0, tau[N_JOINTS], lim;
    int32_t touched[PAIR], cpair[PAIR];
    int have_forces = 0, i, j, m, prepare;
    if (qc_check_step_time("RaibertController", s->ready, t, s->t_prev, err, errlen)) {
        return QC_LAW_ERROR;
    }
    dt = t - s->t_prev;
    s->t_prev = t;
    sample_kinematics(s, q, dq, &k);
    memcpy(s->com, k.com, sizeof s->com);
    memcpy(s->v_com, k.v_com, sizeof s->v_com);
    if (p->terrain_contact_heights || p->terrain_attitude || p->terrain_friction_cone) {
        update_terrain(s, &k, contact);
    }

    /* heading-frame CoM velocity and the integral term of the foot placement */
    vhx = k.cos_yaw * k.v_com[0] + k.sin_yaw * k.v_com[1];
    vhy = -k.sin_yaw * k.v_com[0] + k.cos_yaw * k.v_com[1];
    if (g->k_foot_int > 0.0) {
        lim = p->placement_max_integral;
        s->integral[0] = qc_saturate(s->integral[0] + g->k_foot_int * (vhx - vx_des) * dt, lim);
        if (p->extensions_lateral_integral) {
            s->integral[1] = qc_saturate(s->integral[1] + g->k_foot_int * (vhy - vy_des) * dt,
                                         lim);
        }
    }
    e_ref_apex = s->d.mass * (p->robot_gravity * (p->placement_touchdown_height
                                                  + p->energy_hop_height)
                              + 0.5 * (vx_des * vx_des + vy_des * vy_des));

    /* guards 3.9 / 3.10, at most one transition per sample */
    pair = stance_pair(s->phase);
    for (m = 0; m < PAIR; m++) {
        knees[m] = q[Q_KFE(pair[m])];
        cpair[m] = contact[pair[m]] != 0;
    }
    if (s->phase % 2 == 0) {
        for (m = 0; m < PAIR; m++) {
            s->touched[pair[m]] = s->touched[pair[m]] || cpair[m];
            touched[m] = s->touched[pair[m]];
        }
        force_z = stance_forces(s, &k, pair, e_ref_apex, total, shares);
        have_forces = 1;
        if (qc_guard_liftoff(knees, force_z, touched, cpair, PAIR, p->guards_knee_liftoff,
                             t - s->t_touchdown, p->guards_min_stance,
                             p->extensions_liftoff_all_feet_lost)) {
            end_stance(s, t);
            have_forces = 0;
        }
    } else if (qc_guard_touchdown(knees, cpair, PAIR, p->guards_knee_touchdown)) {
        s->phase = (s->phase + 1) % N_PHASES;
        begin_stance(s, t, &k, contact, 1);
        force_z = stance_forces(s, &k, pair, e_ref_apex, total, shares);
        have_forces = 1;
    }

    /* torques */
    roles = ROLES[s->phase];
    for (j = 0; j < N_JOINTS; j++) {
        tau[j] = 0.0;
    }
    memset(s->leg_forces, 0, sizeof s->leg_forces);
    if (!have_forces) {
        s->virtual_force[0] = s->virtual_force[1] = s->virtual_force[2] = 0.0;
    } else {
        memcpy(s->virtual_force, total, sizeof total);
        stance_torques(s, &k, (const double(*)[3])shares, tau);
    }
    prepare = 0;
    for (i = 0; i < N_LEGS; i++) {
        prepare = prepare || roles[i] == PREPARE;
    }
    if (prepare) {
        if (p->yaw_enabled) {
            beta = qc_yaw_angle(q[Q_YAW], yaw_des, dq[Q_YAW], s->stance_time, p->yaw_k, p->yaw_d,
                                p->yaw_max_angle);
        }
        dx = qc_foot_placement(vhx, vx_des, s->stance_time, g->k_foot, s->integral[0]);
        dy = qc_foot_placement(vhy, vy_des, s->stance_time, g->k_foot, s->integral[1]);
        s->beta = beta;
    }
    for (i = 0; i < N_LEGS; i++) {
        int j0 = Q_HAA(i);
        double *target = s->joint_targets[i];
        if (roles[i] == STANCE) {
            continue;
        }
        if (roles[i] == RETRACT) {
            memcpy(target, s->d.q_retract, sizeof s->d.q_retract);
            s->ik_clamped[i] = 0;
        } else {
            prepare_target(s, &k, i, beta, dx, dy, target);
        }
        for (j = 0; j < 3; j++) {
            tau[3 * i + j] = qc_swing_pd(target[j], q[j0 + j], dq[j0 + j], p->swing_kp[j],
                                         p->swing_kd[j], p->swing_torque_limit);
        }
    }
    for (j = 0; j < N_JOINTS; j++) {
        torque[j] = qc_saturate(tau[j], p->limits_torque);
    }
    diag[0] = (double)s->phase;
    diag[1] = s->stance_time;
    diag[2] = s->virtual_force[0];
    diag[3] = s->virtual_force[1];
    diag[4] = s->virtual_force[2];
    return QC_LAW_OK;
}

static int finite(const char *name, const double *v, int n, char *err, size_t errlen)
{
    char a[40];
    int i;
    for (i = 0; i < n; i++) {
        if (!qc_finite(v[i])) {
            qc_format_double(a, sizeof a, v[i]);
            return qc_fail(err, errlen, "state: %s[%d] = %s, expected a finite number", name,
                           i + 1, a);
        }
    }
    return QC_LAW_OK;
}

static int check_state(const void *state, const void *params, char *err, size_t errlen)
{
    const S *s = (const S *)state;
    S fresh;
    int i;
    if (init(&fresh, params, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (qc_check_state_params(PARAMS, QC_COUNT(PARAMS), &s->p, &fresh.p, s->p.pad_ != 0, err,
                              errlen)
        || qc_check_derived(&s->d, &fresh.d, sizeof s->d, err, errlen)
        || qc_check_phase(s->phase, N_PHASES, err, errlen)
        || qc_check_flag("ready", s->ready, err, errlen)
        || qc_check_flag("has_energy_ref", s->has_energy_ref, err, errlen)
        || qc_check_flag("measure_stance", s->measure_stance, err, errlen)) {
        return QC_LAW_ERROR;
    }
    for (i = 0; i < N_LEGS; i++) {
        if (qc_check_flag("touched[]", s->touched[i], err, errlen)
            || qc_check_flag("had_contact[]", s->had_contact[i], err, errlen)
            || qc_check_flag("ik_clamped[]", s->ik_clamped[i], err, errlen)) {
            return QC_LAW_ERROR;
        }
    }
    /* what a step reads must be finite (outputs of the last step may be anything) */
    if (finite("t_prev", &s->t_prev, 1, err, errlen)
        || finite("integral", s->integral, 2, err, errlen)
        || finite("r0", &s->r0, 1, err, errlen)
        || finite("e_touchdown", &s->e_touchdown, 1, err, errlen)
        || finite("t_touchdown", &s->t_touchdown, 1, err, errlen)
        || finite("climb_energy", &s->climb_energy, 1, err, errlen)
        || finite("step_period", &s->step_period, 1, err, errlen)
        || finite("contact_points", &s->contact_points[0][0], 3 * N_LEGS, err, errlen)
        || finite("plane", s->plane, 3, err, errlen)) {
        return QC_LAW_ERROR;
    }
    if (s->has_energy_ref && !qc_finite(s->energy_ref)) {
        return finite("energy_ref", &s->energy_ref, 1, err, errlen);
    }
    return qc_check_stance_time(s->stance_time, err, errlen);
}

static const QcLaw LAW = {
    QC_LAW_API_VERSION,
    "RaibertController",
    "Sampled Raibert three-part trot controller with virtual model control",
    1, /* state_version */
    sizeof(P),
    sizeof(S),
    QC_COUNT(PARAMS),
    PARAMS,
    N_Q,
    N_LEGS,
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

const QcLaw *qc_raibert_law(void) { return &LAW; }

const QcParam *qc_raibert_state_fields(int32_t *n)
{
    *n = QC_COUNT(STATE_FIELDS);
    return STATE_FIELDS;
}
