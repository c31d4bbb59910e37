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
#include <stddef.h>
#include <time.h>

enum { OP_STEP = 0, OP_CALL = 1, OP_FINITE = 2, OP_GATHER = 3 };

typedef int (*step_fn)(void *, double, double, int);
typedef int (*call_fn)(void *, const unsigned int *, size_t, void *);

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
    long elem;              /* GATHER: element size in bytes (8 or 4) */
} Op;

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
        case OP_CALL: {
            double t0 = op->clock >= 0 ? now() : 0.0;
            if (op->kind == OP_STEP) s = ((step_fn)op->fn)(op->comp, t, h, 1);
            else s = ((call_fn)op->fn)(op->comp, op->vr, op->n, op->buf);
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
            if (op->elem == 8) {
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
