/* The master's exchange engine: one communication step's FMI calls in one call from Python.
 *
 * A program is an array of operations that cosim/master/engine.py builds once from the
 * coupling scheme (which unit steps, which outputs are read, which inputs are set, in which
 * order): fmi2DoStep, fmi2Get* / fmi2Set* on the master's port buffers, a finiteness check of
 * a Real buffer, and the copies of connected outputs into input buffers. qc_run executes
 * operations start..end-1 and stops at the first that does not return fmi2OK (or finds a
 * non-finite value), returning its index and status: Python then handles it exactly as its
 * own per-call path would and resumes after it. Nothing here allocates or keeps state.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

/* FMI 2.0 fmi2DoStep / fmi2Get*,fmi2Set*; FMI 3.0 fmi3DoStep / fmi3Get*,fmi3Set* */
enum { OP_STEP = 0, OP_CALL = 1, OP_FINITE = 2, OP_GATHER = 3, OP_STEP3 = 4, OP_CALL3 = 5 };
/* the status reported for an fmi3DoStep that returned fmi3OK with a flag raised */
#define FLAGS_RAISED (-2)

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
    long elem;              /* GATHER: destination element size in bytes (1, 4 or 8) */
    long src_elem;          /* GATHER: source element size */
    long integer;           /* GATHER: integers (or booleans) converted; else doubles copied */
    size_t n_values;        /* CALL3: nValues */
} Op;

static int64_t read_int(const void *p, long size, long i) {
    switch (size) {
    case 1: return ((const uint8_t *)p)[i];
    case 4: return ((const int32_t *)p)[i];
    default: return ((const int64_t *)p)[i];
    }
}

static void write_int(void *p, long size, long i, int64_t v) {
    switch (size) {
    case 1: ((uint8_t *)p)[i] = (uint8_t)(v != 0); break; /* bool */
    case 4: ((int32_t *)p)[i] = (int32_t)v; break;
    default: ((int64_t *)p)[i] = v; break;
    }
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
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
            if (op->integer) {
                for (size_t i = 0; i < op->n; i++)
                    write_int(op->buf, op->elem, op->dst_idx ? op->dst_idx[i] : (long)i,
                              read_int(op->src, op->src_elem, op->src_idx[i]));
            } else if (op->elem == 8) {
                const double *src = op->src;
                double *dst = op->buf;
                for (size_t i = 0; i < op->n; i++)
                    dst[op->dst_idx ? op->dst_idx[i] : (long)i] = src[op->src_idx[i]];
            } else {
                const int *src = op->src;
                int *dst = op->buf;
                for (size_t i = 0; i < op->n; i++)
                    dst[op->dst_idx ? op->dst_idx[i] : (long)i] = src[op->src_idx[i]];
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
