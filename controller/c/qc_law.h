/* What every control law written in C offers: the one definition that the FMU shell
 * (fmu_shell/cunit/) and the Python binding (controller/c/binding.py) both use.
 *
 * A law is a pure function of its parameters, its state and its inputs: C99, libm only, no
 * global mutable data, no allocation. All its memory is two blocks the caller owns and sizes
 * from this table: the parameters (`params_size` bytes, a struct of the law's own header) and
 * the state (`state_size` bytes). Both hold plain numbers only (double, int32_t), so a state
 * can be copied, saved and restored as bytes; `check_state` says whether bytes that came from
 * outside are a state this law can continue from (every index and enumeration in range,
 * every number finite where it must be).
 *
 * Inputs and outputs follow the unit contract (docs/contract.md): generalized coordinates and
 * velocities q, dq (n_q each), contact flags (n_contact, 0 or 1), commands (n_command),
 * torques (n_torque) and diagnostic outputs (n_diag, each a double; kind QC_INTEGER ones hold
 * whole numbers).
 *
 * Every function returns QC_LAW_OK or QC_LAW_ERROR; on error it writes one line into
 * `err` (`errlen` bytes, always NUL-terminated when errlen > 0) naming the parameter, input or
 * value and what was expected, and leaves the state as valid as it was (a failed step may be
 * reported and the run ended; it must never leave an index out of range).
 */
#ifndef QC_LAW_H
#define QC_LAW_H

#include <stddef.h>
#include <stdint.h>

#define QC_LAW_API_VERSION 1

#define QC_LAW_OK 0
#define QC_LAW_ERROR 1

/* kinds of a parameter or diagnostic output */
enum {
    QC_REAL = 0,    /* double */
    QC_INTEGER = 1, /* int32_t (a diagnostic: a double holding a whole number) */
    QC_BOOLEAN = 2, /* int32_t, 0 or 1 */
    QC_CHOICE = 3   /* int32_t index into `choices`; an FMU String parameter */
};

/* One scalar parameter of a law. Its FMI name is the parameter file's key path with
 * 1-based indices for vector entries ("swing.kp[2]", "control.gain_set"); start, min and max
 * come from params/<law>.toml and the Python schema at build time, the law re-checks the values
 * in `init`. */
typedef struct QcParam {
    const char *name;
    int32_t kind;
    size_t offset; /* offsetof(<law params struct>, field) */
    const char *const *choices; /* QC_CHOICE: the allowed strings, index = stored value */
    int32_t n_choices;
} QcParam;

/* One diagnostic output of a law: diag[i] of `step`. */
typedef struct QcDiag {
    const char *name;        /* FMI name, e.g. "phase", "F_virtual[2]" */
    int32_t kind;            /* QC_REAL or QC_INTEGER */
    const char *unit;        /* "" when dimensionless */
    const char *description; /* with the frame of a vector */
} QcDiag;

typedef struct QcLaw {
    uint32_t api_version; /* QC_LAW_API_VERSION */
    const char *name;     /* the unit's model name, e.g. "RaibertController" */
    const char *description;
    uint32_t state_version; /* changes whenever the state struct's layout or meaning does */
    size_t params_size;
    size_t state_size;
    int32_t n_params;
    const QcParam *params;
    int32_t n_q, n_contact, n_command, n_torque, n_diag;
    const QcDiag *diag;
    const char *const *command_names; /* n_command FMI names, e.g. "vx_des" */
    /* the sample period Ts (s) of these parameters */
    double (*sample_period)(const void *params);
    /* check the parameters (every constraint of the Python schema) and make a fresh state */
    int (*init)(void *state, const void *params, char *err, size_t errlen);
    /* start at time t0 from q, dq (the law's own start phase) */
    int (*reset)(void *state, double t0, const double *q, const double *dq, char *err,
                 size_t errlen);
    /* one sample at time t: torques (N m) and diagnostics */
    int (*step)(void *state, double t, const double *q, const double *dq,
                const int32_t *contact, const double *command, double *torque, double *diag,
                char *err, size_t errlen);
    /* bytes from outside (a deserialized FMU state): a state `step` may continue from? */
    int (*check_state)(const void *state, const void *params, char *err, size_t errlen);
} QcLaw;

#endif
