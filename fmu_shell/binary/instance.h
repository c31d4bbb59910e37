/* The version-independent part of an instance of our FMU binary: what fmi2.c and fmi3.c share.
 *
 * An Inst holds the unit's bridge handle and value tables, its state machine state (one set of
 * codes for both standards: FMI 2.0's stepComplete is FMI 3.0's Step Mode, stepFailed is Step
 * Discarded), the logging settings and the time of its last step. The helpers check calls
 * against the state machine and the get/set rules by causality, variability and initial
 * (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2), report illegal calls (fmi?Error, error state,
 * one logStatusError line), and copy values between the host's arrays (in the C types of either
 * standard) and the unit's numpy arrays.
 */
#ifndef QC_INSTANCE_H
#define QC_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "bridge.h"

/* statuses: the same numbers in fmi2Status and fmi3Status */
enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR_STATUS = 3, ST_FATAL_STATUS = 4 };

typedef enum {
    ST_INSTANTIATED,
    ST_CONFIGURATION, /* FMI 3.0 Configuration Mode: never entered (no structural parameters) */
    ST_INIT,          /* initializationMode */
    ST_STEP,          /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    ST_STEP_FAILED,   /* FMI 2.0 stepFailed, FMI 3.0 Step Discarded (a step returned Discard) */
    ST_STEP_CANCELED, /* FMI 2.0 only; never reached: no step ever returns fmi2Pending */
    ST_TERMINATED,
    ST_ERROR,
    ST_FATAL,
    ST_COUNT
} State;

#define BIT(s) (1u << (s))
#define MASK_ALL_BUT_FATAL (BIT(ST_INSTANTIATED) | BIT(ST_CONFIGURATION) | BIT(ST_INIT) \
                            | BIT(ST_STEP) | BIT(ST_STEP_FAILED) | BIT(ST_STEP_CANCELED) \
                            | BIT(ST_TERMINATED) | BIT(ST_ERROR))
#define MASK_GET (BIT(ST_INIT) | BIT(ST_STEP) | BIT(ST_STEP_FAILED) | BIT(ST_STEP_CANCELED) \
                  | BIT(ST_TERMINATED) | BIT(ST_ERROR))
#define MASK_SET (BIT(ST_INSTANTIATED) | BIT(ST_INIT) | BIT(ST_STEP))

/* the C type of the host's values in a get or set */
typedef enum { CT_F64, CT_I32, CT_I64, CT_BOOL_INT, CT_BOOL_BYTE, CT_STRING } CType;

typedef struct Inst Inst;
/* hands one (already filtered) message to the host's logger */
typedef void (*Sink)(Inst *in, int status, const char *category, const char *message);

struct Inst {
    char *name;
    const char *standard;           /* "FMI 2.0 section 4.2.4" / "FMI 3.0 section 4.2" */
    const char *const *state_names; /* per State, in the standard's words */
    int inputs_when_instantiated;   /* FMI 3.0: inputs may be set in Instantiated */
    Sink sink;
    void *env;    /* the host's environment pointer */
    void *logger; /* the host's logger function */
    int logging_on;
    unsigned char *category_on; /* per category of the tables, when categories were named */
    int categories_named;
    State state;
    void *handle; /* bridge handle */
    QcbTables t;
    double last_time; /* where the next step must start */
    double stop_time; /* the experiment's, or INFINITY */
    int set_up;       /* the experiment was set up (fmi2SetupExperiment / fmi3EnterInit...) */
    int terminated;   /* the unit ended the simulation in its last step */
    char **strings;   /* results of the last string get, kept until the next */
    size_t nstrings;
};

/* FMU state: the unit's (a Python object) and the instance's part */
typedef struct {
    unsigned magic;
    void *py;
    State state;
    int terminated;
    double last_time;
} Snapshot;

/* ---- logging */
const char *status_category(int status);
void inst_emit(Inst *in, int status, const char *category, const char *message);
void inst_logf(Inst *in, int status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
int inst_illegal(Inst *in, const char *fn, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
int inst_state_ok(Inst *in, const char *fn, unsigned mask);
void bridge_log(void *ctx, int status, const char *category, const char *message);
/* fmi?SetDebugLogging: 0, or an illegal call's status */
int inst_set_logging(Inst *in, const char *fn, int on, size_t n, const char *const names[]);

/* ---- life cycle */
/* Python found or started (resources/python.cfg) and the unit made: 0, or -1 with err */
int inst_create(Inst *in, const char *resources, const char *model_identifier, int visible,
                char *err, size_t errlen);
void inst_free(Inst *in);
/* a status from the unit: Error and Fatal move the instance to its error or fatal state */
int inst_status(Inst *in, int status);
/* a call of the unit without arguments that moves to `next` when it returns OK or Warning */
int inst_simple_call(Inst *in, const char *fn, unsigned mask, const char *method, State next);
int inst_reset(Inst *in, const char *fn);
/* the unit's step from t by h, after the state and time checks */
int inst_do_step(Inst *in, const char *fn, double t, double h);

/* ---- values: scalar indices of the tables (FMI 2.0 value references) */
int inst_get(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             void *values);
int inst_set(Inst *in, const char *fn, int type, CType ct, const uint32_t idx[], size_t n,
             const void *values);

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
