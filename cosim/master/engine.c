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
 * qc_steps runs whole communication steps (a Block: cosim/master/blocks.py): per step the
 * advance program at t_n = t0 + n h, the exchange program, the row of the results into the
 * recorder's block and the monitors' bounds, from the point and phase it is given to a
 * communication point n_end. It returns to Python at n_end, at an operation that did not
 * return fmi2OK (where Python's own path takes the step over), before a program when an FMU
 * logged a message since Python took its marks, when a bound is crossed (Python runs the
 * monitors), when the recorder's rows are filled to row_end, when the stop flag is set, and
 * before a step once it has stepped for yield_after seconds of wall time (R_YIELD; never before
 * its first step, so that every call advances): Python's signal handlers run only when Python
 * does, and units of plain C run none of it.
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
#define QC_ENGINE_API_VERSION 2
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

/* what qc_steps does next for communication point n: step n -> n + 1, its exchange, its row */
enum { PH_ADVANCE = 0, PH_EXCHANGE = 1, PH_RECORD = 2 };
/* why qc_steps returned */
enum { R_END = 0, R_STATUS = 1, R_LOGGED = 2, R_WATCH = 3, R_ROWS = 4, R_STOP = 5, R_YIELD = 6 };

/* n values of a port buffer (C type T_F64, T_I32 or T_B8) into row[dst .. dst + n) */
typedef struct {
    const void *src;
    long type;
    long dst;
    long n;
} RowSource;

/* a watched value: qc_steps returns R_WATCH when !(buf[i] >= lower) or !(|buf[i]| <= upper) */
typedef struct {
    const double *buf;
    long i;
    double lower;
    double abs_upper;
} Bound;

/* the state of a run of whole steps (cosim/master/blocks.py _Block: the same layout) */
typedef struct {
    double t0, h;            /* communication point n is t0 + n h (n <= n_end: full steps) */
    long n;                  /* in/out: the communication point reached */
    long phase;              /* in/out: PH_* of what comes next */
    long k;                  /* in/out: the next operation of that phase's program */
    long n_end;              /* the communication point to stop at */
    const Op *advance, *exchange;
    long n_advance, n_exchange;
    double *times;           /* the programs' clock slots */
    long status;             /* out, R_STATUS: the operation's status */
    long interval;           /* a row at every communication point n % interval == 0; 0: none */
    double *rows;            /* the recorder's block: rows of width cells, time first */
    long width, row, row_end; /* row: in/out, the next row; R_ROWS when it reaches row_end */
    const RowSource *sources;
    long n_sources;
    const Bound *bounds;
    long n_bounds;
    const long *log_count;   /* messages the FMUs logged so far; log_seen: when marks were taken */
    long log_seen;
    const int *stop;         /* set by a signal handler or another thread: R_STOP */
    double yield_after;      /* s of wall time after which qc_steps returns R_YIELD; 0: never */
} Block;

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
    (long)sizeof(RowSource), (long)offsetof(RowSource, src), (long)offsetof(RowSource, type),
    (long)offsetof(RowSource, dst), (long)offsetof(RowSource, n),
    (long)sizeof(Bound), (long)offsetof(Bound, buf), (long)offsetof(Bound, i),
    (long)offsetof(Bound, lower), (long)offsetof(Bound, abs_upper),
    (long)sizeof(Block), (long)offsetof(Block, t0), (long)offsetof(Block, h),
    (long)offsetof(Block, n), (long)offsetof(Block, phase), (long)offsetof(Block, k),
    (long)offsetof(Block, n_end), (long)offsetof(Block, advance),
    (long)offsetof(Block, exchange), (long)offsetof(Block, n_advance),
    (long)offsetof(Block, n_exchange), (long)offsetof(Block, times),
    (long)offsetof(Block, status), (long)offsetof(Block, interval),
    (long)offsetof(Block, rows), (long)offsetof(Block, width), (long)offsetof(Block, row),
    (long)offsetof(Block, row_end), (long)offsetof(Block, sources),
    (long)offsetof(Block, n_sources), (long)offsetof(Block, bounds),
    (long)offsetof(Block, n_bounds), (long)offsetof(Block, log_count),
    (long)offsetof(Block, log_seen), (long)offsetof(Block, stop),
    (long)offsetof(Block, yield_after),
    PH_ADVANCE, PH_EXCHANGE, PH_RECORD, R_END, R_STATUS, R_LOGGED, R_WATCH, R_ROWS, R_STOP,
    R_YIELD,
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

/* the row of communication point n (time t) into the recorder's block */
static void put_row(Block *b, double t) {
    double *row = b->rows + b->row * b->width;
    row[0] = t;
    for (long s = 0; s < b->n_sources; s++) {
        const RowSource *rs = &b->sources[s];
        double *dst = row + rs->dst;
        switch (rs->type) {
        case T_I32:
            for (long i = 0; i < rs->n; i++) dst[i] = (double)((const int32_t *)rs->src)[i];
            break;
        case T_B8:
            for (long i = 0; i < rs->n; i++) dst[i] = ((const bool *)rs->src)[i] ? 1.0 : 0.0;
            break;
        default: /* T_F64, and 8-byte integers as their bits (blocks.py passes float64 views) */
            for (long i = 0; i < rs->n; i++) dst[i] = ((const double *)rs->src)[i];
            break;
        }
    }
    b->row++;
}

/* whether a bound is crossed (NaN crosses every bound) */
static bool crossed(const Block *b) {
    for (long j = 0; j < b->n_bounds; j++) {
        const Bound *w = &b->bounds[j];
        double x = w->buf[w->i];
        if (!(x >= w->lower) || !(fabs(x) <= w->abs_upper)) return true;
    }
    return false;
}

/* The program ops[0 .. n) of a phase from operation b->k, at th: 0 when every operation
 * returned OK (then b->k is 0 for the next phase), else R_STATUS with b->k the failed
 * operation and b->status its status. */
static int run_phase(Block *b, const Op *ops, long n, const double *th) {
    int status = 0;
    int at = qc_run(ops, (int)b->k, (int)n, th, b->times, &status);
    if (at >= 0) {
        b->k = at;
        b->status = status;
        return R_STATUS;
    }
    b->k = 0;
    return 0;
}

/* Whole communication steps from (n, phase, k) to n_end (see the comment at the top); returns
 * an R_* code with n, phase and k where Python takes over (R_STATUS: k is the operation that
 * failed, status its status). */
QC_EXPORT int qc_steps(Block *b) {
    const double started = b->yield_after > 0 ? now() : 0.0;
    const long first = b->n; /* R_YIELD only after a step of this call: it always advances */
    for (;;) {
        const double t = b->t0 + (double)b->n * b->h;
        if (b->phase == PH_ADVANCE) {
            if (b->k == 0) {
                if (b->n >= b->n_end) return R_END;
                if (*b->stop) return R_STOP;
                if (*b->log_count != b->log_seen) return R_LOGGED;
                if (b->yield_after > 0 && b->n > first && now() - started > b->yield_after)
                    return R_YIELD;
            }
            const double th[2] = {t, b->h};
            if (run_phase(b, b->advance, b->n_advance, th)) return R_STATUS;
            b->n++;
            b->phase = PH_EXCHANGE;
        } else if (b->phase == PH_EXCHANGE) {
            if (b->k == 0 && *b->log_count != b->log_seen) return R_LOGGED;
            const double th[2] = {0.0, 0.0};
            if (run_phase(b, b->exchange, b->n_exchange, th)) return R_STATUS;
            b->phase = PH_RECORD;
        } else { /* PH_RECORD: the row, then the bounds */
            if (b->interval > 0 && b->n % b->interval == 0) put_row(b, t);
            b->phase = PH_ADVANCE;
            b->k = 0;
            if (crossed(b)) return R_WATCH;
            if (b->row >= b->row_end) return R_ROWS;
        }
    }
}
