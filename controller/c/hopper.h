/* The Raibert hopper for the planar single leg (thesis §3.1.1; the Python reference
 * tests/controller/reference/hopper/core.py) as a law of qc_law.h: foot placement 3.1 in flight,
 * virtual leg 3.12-3.13 with a thrust at the bottom of the stance in stance (VMC 3.7), attitude
 * 3.3 at the hip. Phases: 0 flight, 1 compression, 2 thrust. Coordinates q = (x, z, pitch, hip,
 * knee) (params/contract_leg2d.py), world x forward, z up. */
#ifndef QC_HOPPER_H
#define QC_HOPPER_H

#include <stddef.h>
#include <stdint.h>

#include "qc_law.h"

#define QC_HOPPER_N_Q 5
#define QC_HOPPER_N_JOINTS 2 /* hip, knee */

/* params/hopper.toml, one member per entry (FMI names in hopper.c) */
typedef struct QcHopperParams {
    double control_sample_period;
    double robot_body_mass, robot_hip_mass, robot_hip_length, robot_hip_com;
    double robot_thigh_mass, robot_thigh_length, robot_thigh_com;
    double robot_shank_mass, robot_shank_length, robot_shank_com, robot_gravity;
    double stance_t_initial, stance_filter, stance_t_min, stance_t_max;
    double guards_min_stance, guards_min_flight;
    double virtual_leg_stiffness;
    double hop_apex_gain, hop_max_bias, hop_max_thrust;
    double placement_touchdown_height, placement_max_offset, placement_max_integral;
    double swing_kp[QC_HOPPER_N_JOINTS], swing_kd[QC_HOPPER_N_JOINTS];
    double swing_torque_limit, swing_clearance;
    double gains_k_foot, gains_k_foot_int, gains_k_pitch, gains_d_pitch;
    double limits_torque;
} QcHopperParams;

/* what init derives from the parameters (the Python core's __init__) */
typedef struct QcHopperDerived {
    double mass;          /* the whole planar leg (kg) */
    double foot_chain[3]; /* hip, thigh, shank lengths (m) */
    double com_chain[3];  /* mass-weighted chain of the leg's CoM (m) */
} QcHopperDerived;

typedef struct QcHopperState {
    QcHopperParams p;
    QcHopperDerived d;
    double stance_time; /* T_st estimate (s) */
    double apex;        /* body CoG apex of the last flight begun by a lift-off (m) */
    double thrust;      /* axial thrust of the current stance (N) */
    double t_prev;      /* last sample or reset (s) */
    double t_event;     /* last touchdown or lift-off (s) */
    double bias;        /* integrated apex correction (m) */
    double integral;    /* integral term of the foot placement (m) */
    double offset;      /* body CoG above the CoM at the last apex (m) */
    double z_max;       /* highest body CoG of this flight (m) */
    double r0;          /* rest length |r0| (m) */
    double apex_com;    /* CoM height at this flight's apex, when has_apex_com (m) */
    int32_t phase;      /* 0 flight, 1 compression, 2 thrust */
    int32_t ready;      /* 1 after reset */
    int32_t has_apex_com;
    int32_t after_liftoff; /* the flight began with a lift-off (not at reset) */
} QcHopperState;

const QcLaw *qc_hopper_law(void);
/* the Python core's kinematics(q, dq): com[2], v_com[2], foot[2] (world x, z; m, m/s), jac[4]
 * (row-major d(u, w)/d(hip, knee), body frame, m/rad), cos and sin of the pitch: 12 values */
void qc_hopper_kinematics(const void *state, const double *q, const double *dq, double out[12]);
/* the state's members beyond the parameters' copy, by name (QC_REAL or QC_INTEGER) */
const QcParam *qc_hopper_state_fields(int32_t *n);

#endif
