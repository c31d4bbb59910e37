/* The sampled Raibert trot controller of thesis chapter 3 (the Python reference
 * tests/controller/reference/raibert/core.py) as a law of qc_law.h: the four-phase state machine
 * (Fig. 3.7) with guards 3.9-3.10, virtual leg 3.12-3.13 from the whole robot's CoM, VMC
 * 3.7-3.8, foot placement 3.1/3.4-3.6, swing PD 3.11, attitude 3.14-3.17, energy 3.18-3.19, the
 * [extensions] and [terrain] switches of params/raibert.toml. Phases: 0 stanceFLRR, 1
 * flightFLRR, 2 stanceFRRL, 3 flightFRRL. */
#ifndef QC_RAIBERT_H
#define QC_RAIBERT_H

#include <stddef.h>
#include <stdint.h>

#include "qc_law.h"

#define QC_RAIBERT_N_LEGS 4
#define QC_RAIBERT_N_PHASES 4
#define QC_RAIBERT_N_GAIN_SETS 3 /* empirical (thesis table 4.1), optimized (4.2), tuned */

/* attitude (3.14-3.15) and foot-placement (3.1, 3.4-3.5) gains of one [gains.*] table */
typedef struct QcGainSet {
    double k_pitch, d_pitch; /* N/rad, N s/rad */
    double k_roll, d_roll;   /* N/rad, N s/rad */
    double k_foot;           /* s */
    double k_foot_int;       /* - */
} QcGainSet;

/* params/raibert.toml, one member per entry (FMI names in raibert.c); the int32_t members
 * last, so that the struct has no padding */
typedef struct QcRaibertParams {
    double control_sample_period;
    double robot_body_mass, robot_hip_mass, robot_hip_length, robot_hip_com;
    double robot_thigh_mass, robot_thigh_length, robot_thigh_com;
    double robot_shank_mass, robot_shank_length, robot_shank_com;
    double robot_gravity, robot_body_length, robot_body_width;
    double stance_t_initial, stance_filter, stance_t_min, stance_t_max;
    double guards_knee_liftoff, guards_knee_touchdown, guards_min_stance;
    double virtual_leg_stiffness;
    double terrain_mu;
    double placement_touchdown_height, placement_max_offset, placement_max_integral;
    double swing_kp[3], swing_kd[3], swing_torque_limit, swing_retract_foot[3];
    double energy_c, energy_max_error, energy_hop_height;
    double yaw_k, yaw_d, yaw_max_angle;
    double limits_torque;
    QcGainSet gains[QC_RAIBERT_N_GAIN_SETS];
    int32_t control_gain_set; /* index into gains: 0 empirical, 1 optimized, 2 tuned */
    int32_t extensions_carry_leg_weight, extensions_rest_length_floor;
    int32_t extensions_lateral_integral, extensions_liftoff_all_feet_lost;
    int32_t terrain_contact_heights, terrain_attitude, terrain_friction_cone;
    int32_t energy_reference; /* 0 apex, 1 first_touchdown */
    int32_t energy_mode;      /* 0 extension, 1 stance */
    int32_t yaw_enabled;
    int32_t pad_;             /* 0 */
} QcRaibertParams;

/* what init derives from the parameters (the Python core's __init__) */
typedef struct QcRaibertDerived {
    double foot_chain[3];  /* hip, thigh, shank lengths (m) */
    double com_chain[3];   /* mass-weighted chain of one leg's share of the CoM (m) */
    double hips[QC_RAIBERT_N_LEGS][3]; /* HAA positions, body frame (m) */
    double mass, leg_mass; /* whole robot, one leg (kg) */
    double carried_weight; /* a leg's weight when carried, else 0 (N) */
    double hip_com[3];     /* the hips' share of the CoM offset, body frame (m) */
    double q_retract[3];   /* joint targets of swing.retract_foot (rad) */
} QcRaibertDerived;

typedef struct QcRaibertState {
    QcRaibertParams p;  /* the parameters this state was made with */
    QcRaibertDerived d; /* derived from p by init */
    double t_prev;      /* last sample or reset time (s) */
    double stance_time; /* T_st estimate (s), §3.2.3 */
    double energy_error; /* dE of eq. 3.19 of the current stance (J) */
    double integral[2]; /* integral term of the foot placement, heading x, y (m) */
    double energy_ref;  /* E_ref of the first touchdown (J), when has_energy_ref */
    double r0;          /* |r0| of eq. 3.12 (m) */
    double e_touchdown; /* energy at touchdown, eq. 3.18 (J) */
    double t_touchdown; /* start of the stance (s) */
    double climb_energy; /* potential energy the next step gains on rising terrain (J) */
    double step_period; /* measured time between touchdowns (s) */
    double beta;        /* foot rotation of eq. 3.6 at the last preparing sample (rad) */
    double virtual_force[3]; /* eqs. 3.13 + 3.19, world (N) */
    double leg_forces[QC_RAIBERT_N_LEGS][3]; /* force each leg exerts on the body, world (N) */
    double joint_targets[QC_RAIBERT_N_LEGS][3]; /* swing-PD targets of the last sample (rad) */
    double com[3], v_com[3]; /* whole-robot CoM and velocity, world (m, m/s) */
    double contact_points[QC_RAIBERT_N_LEGS][3]; /* feet at their last touchdowns, world (m) */
    double plane[3];   /* local terrain z = a + b x + c y (m, -, -) */
    int32_t phase;     /* 0..3 */
    int32_t ready;     /* 1 after reset */
    int32_t has_energy_ref;
    int32_t measure_stance; /* the stance began with a touchdown (its duration is measured) */
    int32_t touched[QC_RAIBERT_N_LEGS];     /* contact since this stance began */
    int32_t had_contact[QC_RAIBERT_N_LEGS]; /* contact at the last sample */
    int32_t ik_clamped[QC_RAIBERT_N_LEGS];  /* last foot target outside the workspace */
} QcRaibertState;

const QcLaw *qc_raibert_law(void);
/* reset in a chosen phase (0..3; the Python core's reset(..., phase=)) */
int qc_raibert_reset_phase(void *state, double t0, const double *q, const double *dq,
                           int32_t phase, char *err, size_t errlen);
/* the state's members beyond the parameters' copy, by name (QC_REAL or QC_INTEGER) */
const QcParam *qc_raibert_state_fields(int32_t *n);

#endif
