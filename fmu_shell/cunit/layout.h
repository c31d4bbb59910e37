/* The FMI variables of a control law (controller/c/qc_law.h): the one rule that turns a law's
 * tables into value references, used by the shell (unit.c) at instantiation and by the build
 * step (cosim/export/c_unit.py, through describe.c) when it writes modelDescription.xml, so
 * both agree by construction.
 *
 * FMI 2.0 scalars, value reference = position, in this order (the order the Python
 * controller FMUs had, kept):
 *   every parameter of law->params (in table order): causality parameter, variability fixed,
 *     initial exact; QC_REAL Real, QC_INTEGER Integer, QC_BOOLEAN Boolean, QC_CHOICE String;
 *   q[1..n_q], dq[1..n_q]: Real inputs; contact[1..n_contact]: Boolean inputs (discrete);
 *   T[1..n_torque]: Real outputs (continuous, initial calculated);
 *   the commands (law->command_names): Real inputs;
 *   the diagnostics (law->diag): outputs, QC_REAL Real continuous, QC_INTEGER Integer discrete.
 * FMI 3.0 variables: the same scalars, where a run base[1], base[2], .., base[n] of equal type,
 * causality, variability and initial is the array `base` (the rule of
 * fmu_shell.host.array_groups); value reference = position; the independent variable `time`
 * comes last (value reference = number of groups).
 *
 * Values live in two arrays of the instance: doubles (QC_REAL parameters, q, dq, commands,
 * torques, diagnostics, in this order) and int32 (the other parameters, contact), so the law
 * gets q, dq, commands, contact, torque and diag as contiguous arrays.
 */
#ifndef QC_LAYOUT_H
#define QC_LAYOUT_H

#include <stddef.h>
#include <stdint.h>

#include "qc_law.h"

/* longest variable name (with the NUL) */
#define QCL_NAME_MAX 128

/* FMI 2.0 type of a scalar (FMI 3.0: Float64, Int64, Boolean, String) */
enum { QCL_REAL, QCL_INTEGER, QCL_BOOLEAN, QCL_STRING };
/* what a scalar is to the law */
enum { QCL_PARAM, QCL_Q, QCL_DQ, QCL_CONTACT, QCL_TORQUE, QCL_COMMAND, QCL_DIAG };
/* which value array a scalar lives in */
enum { QCL_IN_REALS, QCL_IN_INTS };

typedef struct {
    char name[QCL_NAME_MAX];
    int type;        /* QCL_REAL .. QCL_STRING */
    int causality;   /* QCP_PARAMETER, QCP_INPUT, QCP_OUTPUT (permissions.h codes) */
    int variability; /* QCP_FIXED, QCP_DISCRETE, QCP_CONTINUOUS */
    int initial;     /* QCP_EXACT, QCP_CALCULATED, QCP_INITIAL_NONE */
    int role;        /* QCL_PARAM .. QCL_DIAG */
    size_t index;    /* within the role: parameter index in law->params, or element index */
    int store;       /* QCL_IN_REALS or QCL_IN_INTS */
    size_t slot;     /* index into that array */
    const char *unit;        /* the law's, for diagnostics; else NULL */
    const char *description; /* the law's, for diagnostics; else NULL */
} QclVar;

/* one FMI 3.0 variable: `count` scalars from `first` */
typedef struct {
    char name[QCL_NAME_MAX];
    size_t first, count;
    int is_array;
} QclGroup;

typedef struct {
    size_t n_vars, n_reals, n_ints;
    /* where the law's contiguous arrays start in the value arrays */
    size_t q_at, dq_at, command_at, torque_at, diag_at; /* in the doubles */
    size_t contact_at;                                  /* in the int32 */
} QclCounts;

/* Check the law's tables (API version, names, kinds, offsets inside params_size and aligned,
 * functions present, sizes) and count its variables: 0, or -1 with `err` saying what is
 * wrong. */
int qcl_count(const QcLaw *law, QclCounts *counts, char *err, size_t errlen);

/* Fill vars[counts->n_vars] (counts from qcl_count) and, when groups is not NULL, the FMI 3.0
 * variables into groups (room for counts->n_vars, the most there can be) and their number into
 * *n_groups: 0, or -1 with `err` (a name longer than QCL_NAME_MAX - 1). */
int qcl_layout(const QcLaw *law, const QclCounts *counts, QclVar *vars, QclGroup *groups,
               size_t *n_groups, char *err, size_t errlen);

#endif
