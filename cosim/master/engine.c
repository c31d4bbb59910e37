/* The master's exchange engine: one communication step's FMI calls in one call from Python.
 *
 * A program is an array of operations that cosim/master/engine.py builds once from the
 * coupling scheme (which unit steps, which outputs are read, which inputs are set, in which
 * order): fmi2DoStep, fmi2Get* / fmi2Set* on the master's port buffers, a finiteness check of
 * a Real buffer, and the copies of connected outputs into input buffers. qc_run executes
 * operations start..end-1 and stops at the first that does not return fmi2OK (or finds a
 * non-finite value, or a connected value its input's type cannot hold), returning its index
 * and status: Python then handles it exactly as its own per-call path would and resumes after
 * it. Nothing here allocates or keeps state.
 *
 * A copy converts between the buffers' C types: doubles to doubles; integers and booleans
 * (int32: fmi2Integer, fmi2Boolean; int64: fmi3Int64, Enumerations; uint64: fmi3UInt64;
 * bool: fmi3Boolean) to integers and booleans, a boolean taking (value != 0). A value the
 * destination type cannot hold (an int64 beyond int32, a negative into uint64, a uint64
 * above INT64_MAX into int64) is never wrapped: the copy stops with OUT_OF_RANGE.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime in C99 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

/* FMI 2.0 fmi2DoStep / fmi2Get*,fmi2Set*; FMI 3.0 fmi3DoStep / fmi3Get*,fmi3Set* */
enum { OP_STEP = 0, OP_CALL = 1, OP_FINITE = 2, OP_GATHER = 3, OP_STEP3 = 4, OP_CALL3 = 5 };
/* the status reported for an fmi3DoStep that returned fmi3OK with a flag raised */
#define FLAGS_RAISED (-2)
/* the status reported for a copied value the destination type cannot hold */
#define OUT_OF_RANGE (-3)

/* C types of copied buffers (cosim/master/engine.py: TYPE_CODES) */
enum { T_F64 = 0, T_I32 = 1, T_I64 = 2, T_U64 = 3, T_B8 = 4 };

typedef int (*step_fn)(void *, double, double, int);
typedef int (*call_fn)(void *, const unsigned int *, size_t, void *);
typedef int (*step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*call3_fn)(void *, const unsigned int *, size_t, void *, size_t);

/* fmi3DoStep's output arguments (cosim/fmi/unit3.py _StepFlags: the same layout) */
typedef struct {
    bool event, terminate, early;
    double last;
} StepFlags;

typedef struct {
    long kind;
    long clock;             /* slot of times[] that accumulates the call's wall time, or -1 */
    void *fn;               /* fmi2DoStep or fmi2Get* / fmi2Set* */
    void *comp;             /* fmi2Component */
    const unsigned int *vr; /* value references of a call */
    size_t n;               /* values of a call, a check or a copy */
    void *buf;              /* call buffer; FINITE: the doubles; GATHER: the destination */
    const void *src;        /* GATHER: the source buffer */
    const long *src_idx;    /* GATHER: source element of each copied value */
    const long *dst_idx;    /* GATHER: destination element of each, NULL for 0..n-1 */
    long dst_type;          /* GATHER: C type of the destination (T_*) */
    long src_type;          /* GATHER: C type of the source */
    size_t n_values;        /* CALL3: nValues */
} Op;

/* an integer of any of the copied types: s, or u when it is above INT64_MAX (big) */
typedef struct {
    bool big;
    int64_t s;
    uint64_t u;
} IntValue;

static IntValue read_int(const void *p, long type, long i) {
    IntValue v = {false, 0, 0};
    switch (type) {
    case T_B8: v.s = ((const bool *)p)[i] ? 1 : 0; break;
    case T_I32: v.s = ((const int32_t *)p)[i]; break;
    case T_I64: v.s = ((const int64_t *)p)[i]; break;
    default: {
        uint64_t u = ((const uint64_t *)p)[i];
        if (u > (uint64_t)INT64_MAX) {
            v.big = true;
            v.u = u;
        } else {
            v.s = (int64_t)u;
        }
        break;
    }
    }
    return v;
}

/* 0, or OUT_OF_RANGE (nothing written) when the destination type cannot hold v */
static int write_int(void *p, long type, long i, IntValue v) {
    switch (type) {
    case T_B8: ((bool *)p)[i] = v.big || v.s != 0; return 0;
    case T_I32:
        if (v.big || v.s < INT32_MIN || v.s > INT32_MAX) return OUT_OF_RANGE;
        ((int32_t *)p)[i] = (int32_t)v.s;
        return 0;
    case T_I64:
        if (v.big) return OUT_OF_RANGE;
        ((int64_t *)p)[i] = v.s;
        return 0;
    case T_U64:
        if (!v.big && v.s < 0) return OUT_OF_RANGE;
        ((uint64_t *)p)[i] = v.big ? v.u : (uint64_t)v.s;
        return 0;
    default: return OUT_OF_RANGE;
    }
}

static double now(void) {
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) return 0.0; /* no clock: no time counted */
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* th: the step's (t, h) */
__attribute__((visibility("default"))) int qc_run(const Op *ops, int start, int end,
                                                  const double *th, double *times,
                                                  int *status) {
    const double t = th[0], h = th[1];
    for (int k = start; k < end; k++) {
        const Op *op = &ops[k];
        int s = 0;
        switch (op->kind) {
        case OP_STEP:
        case OP_CALL:
        case OP_STEP3:
        case OP_CALL3: {
            double t0 = op->clock >= 0 ? now() : 0.0;
            if (op->kind == OP_STEP) {
                s = ((step_fn)op->fn)(op->comp, t, h, 1);
            } else if (op->kind == OP_CALL) {
                s = ((call_fn)op->fn)(op->comp, op->vr, op->n, op->buf);
            } else if (op->kind == OP_CALL3) {
                s = ((call3_fn)op->fn)(op->comp, op->vr, op->n, op->buf, op->n_values);
            } else {
                StepFlags *f = op->buf;
                s = ((step3_fn)op->fn)(op->comp, t, h, true, &f->event, &f->terminate,
                                       &f->early, &f->last);
                if (s == 0 && (f->event || f->terminate || f->early)) s = FLAGS_RAISED;
            }
            if (op->clock >= 0) times[op->clock] += now() - t0;
            break;
        }
        case OP_FINITE: {
            const double *x = op->buf;
            for (size_t i = 0; i < op->n; i++)
                if (!isfinite(x[i])) {
                    s = -1;
                    break;
                }
            break;
        }
        case OP_GATHER:
            if (op->dst_type == T_F64 && op->src_type == T_F64) {
                const double *src = op->src;
                double *dst = op->buf;
                for (size_t i = 0; i < op->n; i++)
                    dst[op->dst_idx ? op->dst_idx[i] : (long)i] = src[op->src_idx[i]];
            } else if (op->dst_type == T_F64 || op->src_type == T_F64) {
                s = OUT_OF_RANGE; /* never built: numbers and integers do not mix */
            } else {
                for (size_t i = 0; i < op->n && s == 0; i++)
                    s = write_int(op->buf, op->dst_type, op->dst_idx ? op->dst_idx[i] : (long)i,
                                  read_int(op->src, op->src_type, op->src_idx[i]));
            }
            break;
        }
        if (s != 0) {
            *status = s;
            return k;
        }
    }
    return -1;
}
