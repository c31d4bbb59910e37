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
 *
 * setup.py compiles this file into the package as the plain library _qcengine<EXT_SUFFIX>
 * (cosim/native.py: its flags, QC_SOURCE_DIGEST); engine.py refuses a library whose
 * qc_engine_interface() differs from its own ctypes view (layout of Op and StepFlags, the
 * operation, status and type codes) or whose qc_engine_source_digest() is not this file's.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime in C99 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

/* the version of the interface below; engine.py's API_VERSION */
#define QC_ENGINE_API_VERSION 1
#ifndef QC_SOURCE_DIGEST
#define QC_SOURCE_DIGEST "" /* not built by setup.py or cosim/native.py: refused */
#endif
#if defined(_MSC_VER)
#define QC_EXPORT __declspec(dllexport)
#else
#define QC_EXPORT __attribute__((visibility("default")))
#endif

/* FMI 2.0 fmi2DoStep / fmi2Get*,fmi2Set*; FMI 3.0 fmi3DoStep / fmi3Get*,fmi3Set* */
enum { OP_STEP = 0, OP_CALL = 1, OP_FINITE = 2, OP_GATHER = 3, OP_STEP3 = 4, OP_CALL3 = 5 };
/* the status reported for an fmi3DoStep that returned fmi3OK with a flag raised */
#define FLAGS_RAISED (-2)
/* the status reported for a copied value the destination type cannot hold */
#define OUT_OF_RANGE (-3)

/* C types of copied buffers (cosim/master/engine.py: TYPE_CODES) */
enum { T_F64 = 0, T_I32 = 1, T_I64 = 2, T_U64 = 3, T_B8 = 4 };

typedef void (*any_fn)(void); /* a function of the FMU; called through its real type */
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
    any_fn fn;              /* fmi2DoStep or fmi2Get* / fmi2Set* */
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

/* What engine.py checks before it runs a program (cosim/master/engine.py: INTERFACE). */
static const long interface_table[] = {
    QC_ENGINE_API_VERSION,
    (long)sizeof(Op), (long)offsetof(Op, kind), (long)offsetof(Op, clock), (long)offsetof(Op, fn),
    (long)offsetof(Op, comp), (long)offsetof(Op, vr), (long)offsetof(Op, n),
    (long)offsetof(Op, buf), (long)offsetof(Op, src), (long)offsetof(Op, src_idx),
    (long)offsetof(Op, dst_idx), (long)offsetof(Op, dst_type), (long)offsetof(Op, src_type),
    (long)offsetof(Op, n_values),
    (long)sizeof(StepFlags), (long)offsetof(StepFlags, event),
    (long)offsetof(StepFlags, terminate), (long)offsetof(StepFlags, early),
    (long)offsetof(StepFlags, last),
    OP_STEP, OP_CALL, OP_FINITE, OP_GATHER, OP_STEP3, OP_CALL3, FLAGS_RAISED, OUT_OF_RANGE,
    T_F64, T_I32, T_I64, T_U64, T_B8,
};

/* the interface table and its length (*n) */
QC_EXPORT const long *qc_engine_interface(size_t *n) {
    *n = sizeof interface_table / sizeof interface_table[0];
    return interface_table;
}

/* SHA-256 of the sources this library was built from (cosim/native.py: source_digest) */
QC_EXPORT const char *qc_engine_source_digest(void) { return QC_SOURCE_DIGEST; }

/* th: the step's (t, h) */
QC_EXPORT int qc_run(const Op *ops, int start, int end, const double *th, double *times,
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
