/* The version-independent core of our FMUs for control laws written in C (controller/c/):
 * one instance of a law behind FMI, what fmi2.c and fmi3.c share.
 *
 * A QcUnit holds the law's parameter and state blocks, the values of every variable (two
 * arrays, layout.h), the state machine state (permissions.h), the sampling grid, the logging
 * settings and scratch blocks to check an FMU state before it is accepted; all of it is
 * allocated by qcu_new, nothing afterwards except an FMU state object (qcu_state_get,
 * qcu_deserialize: one block of the FMU's fixed state size).
 *
 * The unit behaves as the Python controller FMUs it replaced did (docs/controllers-in-c.md,
 * "Sampling"): the law's sample period Ts must be an integer multiple m of the communication step h (checked at the
 * first step, relative tolerance 1e-9; h then fixed within 1e-9 h); at every m-th step, at
 * t_k = t0 + k Ts, the law is called with the inputs set for that time and its torques and
 * diagnostics are the outputs until the next sample (zero-order hold; 0 before the first).
 * The parameters go to law->init at the end of initialization, after the shell has checked
 * them against the bounds of the model description.
 *
 * Every function returns an FMI status (the same numbers in both standards); an illegal call
 * returns Error, moves the instance to its error state and writes one line to the logger:
 * "illegal call: FUNCTION in state STATE: why".
 */
#ifndef QC_UNIT_H
#define QC_UNIT_H

#include <stddef.h>
#include <stdint.h>

/* statuses: fmi2Status and fmi3Status alike */
enum { QCU_OK = 0, QCU_WARNING = 1, QCU_DISCARD = 2, QCU_ERROR = 3, QCU_FATAL = 4 };

/* the host's C type of the values of a get or set */
enum {
    QCU_CT_F64,       /* fmi2Real, fmi3Float64 */
    QCU_CT_INT,       /* fmi2Integer (int) */
    QCU_CT_I64,       /* fmi3Int64 */
    QCU_CT_BOOL_INT,  /* fmi2Boolean (int) */
    QCU_CT_BOOL_BYTE, /* fmi3Boolean (bool) */
    QCU_CT_STRING     /* fmi2String, fmi3String */
};

typedef struct QcUnit QcUnit;

/* hands one message (already filtered) to the host's logger; `logger` and `env` are the
 * host's, as given to qcu_new */
typedef void (*QcuSink)(const QcUnit *u, void (*logger)(void), void *env, int status,
                        const char *category, const char *message);

/* A new instance: `fmi3` selects the standard's rules and words; logger (cast back by sink)
 * and env are the host's, logger may be NULL (then nothing is logged). NULL on failure, with
 * the reason logged when there is a logger. */
QcUnit *qcu_new(const char *instance_name, int fmi3, QcuSink sink, void (*logger)(void),
                void *env, int logging_on);
void qcu_free(QcUnit *u);
const char *qcu_instance_name(const QcUnit *u);

/* ---- logging */
void qcu_logf(QcUnit *u, int status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* an illegal call: logged, error state, returns QCU_ERROR */
int qcu_illegal(QcUnit *u, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* 1 if `call` (permissions.h) is allowed in the current state, else 0 after qcu_illegal */
int qcu_allowed(QcUnit *u, const char *fn, int call);
int qcu_set_logging(QcUnit *u, const char *fn, int on, size_t n, const char *const names[]);

/* ---- life cycle */
int qcu_setup(QcUnit *u, const char *fn, double start, int stop_defined, double stop);
int qcu_enter_init(QcUnit *u, const char *fn);
int qcu_exit_init(QcUnit *u, const char *fn);
int qcu_do_step(QcUnit *u, const char *fn, double t, double h);
int qcu_terminate(QcUnit *u, const char *fn);
int qcu_reset(QcUnit *u, const char *fn);
double qcu_last_time(const QcUnit *u);
int qcu_terminated(const QcUnit *u);
int qcu_state(const QcUnit *u);

/* ---- values. FMI 2.0: vr are scalars, n_values == nvr. FMI 3.0: vr are variables (arrays
 * count all their elements, the last value reference is `time`), n_values must be the number
 * of elements. `type` is the FMI 2.0 type of the call (layout.h QCL_REAL ..). A call that is
 * refused changes nothing. */
int qcu_get(QcUnit *u, const char *fn, int type, int ctype, const uint32_t vr[], size_t nvr,
            void *values, size_t n_values);
int qcu_set(QcUnit *u, const char *fn, int type, int ctype, const uint32_t vr[], size_t nvr,
            const void *values, size_t n_values);
/* FMI 3.0 types the unit has no variable of (Float32, Int8, ..): legal only without value
 * references */
int qcu_no_such_type(QcUnit *u, const char *fn, int setting, const char *type, size_t nvr,
                     const uint32_t vr[]);

/* ---- FMU state: an object holding one serialized image (see unit.c for the format) */
int qcu_state_get(QcUnit *u, const char *fn, void **state);
int qcu_state_set(QcUnit *u, const char *fn, void *state);
int qcu_state_free(QcUnit *u, const char *fn, void **state);
int qcu_serialized_size(QcUnit *u, const char *fn, void *state, size_t *size);
int qcu_serialize(QcUnit *u, const char *fn, const char *size_fn, void *state,
                  unsigned char *data, size_t size);
int qcu_deserialize(QcUnit *u, const char *fn, const unsigned char *data, size_t size,
                    void **state);

#endif
