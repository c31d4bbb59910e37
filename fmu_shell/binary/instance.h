/* The version-independent part of an instance of our FMU binary: what fmi2.c and fmi3.c share.
 *
 * An Inst holds the bridge it was made with and the unit's handle and value tables, its state
 * machine state (one set of codes for both standards: FMI 2.0's stepComplete is FMI 3.0's Step
 * Mode, stepFailed is Step Discarded), the logging settings, the time of its last step and the
 * FMU states it made. The helpers check calls against the state machine and the get/set rules
 * by causality, variability and initial (permissions.h, the table both our binaries use), report
 * illegal calls (fmi?Error, error state, one logStatusError line), and copy values between the
 * host's arrays (in the C types of either standard) and the unit's numpy arrays.
 *
 * Every allocation goes through qc_alloc.h and is checked: a failure is Error (or NULL from
 * instantiate) with one log line naming the function, and frees what the call took. A step
 * allocates nothing here: conversion and index buffers are kept and grown when a call needs
 * more than any before.
 */
#ifndef QC_INSTANCE_H
#define QC_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "bridge.h"
#include "permissions.h"
#include "qc_alloc.h"

/* statuses: the same numbers in fmi2Status and fmi3Status (qc_interface.h) */
enum {
    ST_OK = QCI_STATUS_OK,
    ST_WARNING = QCI_STATUS_WARNING,
    ST_DISCARD = QCI_STATUS_DISCARD,
    ST_ERROR_STATUS = QCI_STATUS_ERROR,
    ST_FATAL_STATUS = QCI_STATUS_FATAL
};

/* the state machine state: a QCP_* state code of permissions.h (one set of codes for both
 * standards); which call is allowed in which state is that file's table, QCP_ALLOWED */
typedef int State;

/* the C type of the host's values in a get or set */
typedef enum { CT_F64, CT_I32, CT_I64, CT_BOOL_INT, CT_BOOL_BYTE, CT_STRING } CType;

typedef struct Inst Inst;
/* hands one (already filtered) message to the host's logger */
typedef void (*Sink)(Inst *in, int status, const char *category, const char *message);

/* an FMU state: the unit's (a Python object) and the instance's part; every one an instance
 * made is on its list until freed (and freed with the instance) */
typedef struct Snapshot {
    void *py;
    State state;
    int terminated;
    double last_time;
    unsigned char *image; /* its serialized bytes, once a size or serialize asked for them */
    size_t image_size;
    struct Snapshot *next;
} Snapshot;

struct Inst {
    char *name;
    const char *standard;           /* QCP_RULES_FMI2 / QCP_RULES_FMI3 */
    const char *const *state_names; /* QCP_STATE_NAMES_FMI2 / _FMI3 */
    int inputs_when_instantiated;   /* FMI 3.0: inputs may be set in Instantiated */
    Sink sink;
    void *env;    /* the host's environment pointer */
    int has_logger; /* the host gave a logger function */
    int logging_on;
    unsigned char *category_on; /* per category of the tables, when categories were named */
    int categories_named;
    State state;
    const QcbApi *api; /* the bridge this instance was made with */
    void *handle;      /* the unit's, in the bridge */
    QcbTables t;
    double last_time; /* where the next step must start */
    double stop_time; /* the experiment's, or INFINITY */
    int set_up;       /* the experiment was set up (fmi2SetupExperiment / fmi3EnterInit...) */
    int terminated;   /* the unit ended the simulation in its last step */
    char **strings;   /* results of the last string get, kept until the next */
    size_t nstrings;
    Snapshot *snapshots;
    void *scratch; /* values converted between the host's and the bridge's C types */
    size_t scratch_size;
    uint32_t *index; /* FMI 3.0: the scalars of a call's value references */
    size_t index_size;
};

/* ---- logging */
const char *status_category(int status);
void inst_emit(Inst *in, int status, const char *category, const char *message);
void inst_logf(Inst *in, int status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
int inst_illegal(Inst *in, const char *fn, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* memory was short: Error (error state) with one line naming fn and what for */
int inst_no_memory(Inst *in, const char *fn, const char *what, size_t bytes);
/* 1 if `call` (a QCP_* call code) is allowed in the instance's state, else 0 after an illegal
 * call naming the states it is allowed in */
int inst_allowed(Inst *in, const char *fn, int call);
void bridge_log(void *ctx, int status, const char *category, const char *message);
/* fmi?SetDebugLogging: 0, or an illegal call's status */
int inst_set_logging(Inst *in, const char *fn, int on, size_t n, const char *const names[]);
/* NULL if s is UTF-8, else why not (its first bad byte) in buf */
const char *utf8_problem(const char *s, char *buf, size_t n);

/* ---- life cycle */
/* Python found or started (resources/python.cfg) and the unit made: 0, or -1 with err */
int inst_create(Inst *in, const char *resources, const char *model_identifier, int visible,
                char *err, size_t errlen);
void inst_free(Inst *in);
/* a status from the unit: Error and Fatal move the instance to its error or fatal state */
int inst_status(Inst *in, int status);
/* the unit's operation op (QCI_OP_*), allowed where `call` is, that moves to `next` when it
 * returns OK or Warning */
int inst_simple_call(Inst *in, const char *fn, int call, int op, State next);
/* the unit's operation op with arguments: its status (Discard is Error) */
int inst_op(Inst *in, const char *fn, int op, int nargs, const double *args);
int inst_reset(Inst *in, const char *fn);
/* the unit's step from t by h, after the state and time checks */
int inst_do_step(Inst *in, const char *fn, double t, double h);

/* ---- values: scalar indices of the tables (FMI 2.0 value references) */
int inst_get(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             void *values);
int inst_set(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             const void *values);
/* a buffer of at least size bytes kept in the instance (NULL: out of memory, logged) */
void *inst_buffer(Inst *in, const char *fn, void **buf, size_t *have, size_t size);

/* ---- FMU state */
int inst_state_get(Inst *in, const char *fn, void **state);
int inst_state_set(Inst *in, const char *fn, void *state);
int inst_state_free(Inst *in, const char *fn, void **state);
/* the size of a state's serialized image, and the image written into data (size bytes;
 * size_fn names the standard's size function for the message when size is too small) */
int inst_serialized_size(Inst *in, const char *fn, void *state, size_t *size);
int inst_serialize_into(Inst *in, const char *fn, const char *size_fn, void *state,
                        unsigned char *data, size_t size);
int inst_deserialize(Inst *in, const char *fn, const unsigned char *data, size_t size,
                     void **state);

#endif
