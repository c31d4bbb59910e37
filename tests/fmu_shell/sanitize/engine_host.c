/* A C host of the master's exchange engine (cosim/master/engine.c, included below: its Op,
 * StepFlags and codes are the ones this host builds programs from) for the sanitizer tests
 * (test_engine_sanitized.py). It dlopens a C-law FMU's MODEL.so (FMI 2.0 or 3.0) and runs,
 * per instance, a program of every kind of operation per step: the coordinates, velocities
 * and contacts set (fmi2Set* / fmi3Set*), the step (fmi2DoStep / fmi3DoStep with its flags),
 * the torques read, checked finite, and gathered into a second buffer in reverse order, and
 * the contacts gathered from int32 into int64 (FMI 2.0) or from bool into int32 (FMI 3.0).
 * The inputs change every BLOCK steps. A job runs the program either step by step (qc_run)
 * or in blocks of BLOCK steps (qc_steps: the program as the advance, none as the exchange,
 * a row per step of the torques, their reversal and the contacts, a bound never crossed,
 * handing back after every step and called again),
 * and digests the same values either way.
 *
 *   engine_host LIB 2|3 GUID VR_Q VR_DQ VR_CONTACT VR_T STEPS
 *
 * One instance step by step, one in blocks, then two instances made and stepped from two
 * threads at once (one step by step, one in blocks; each its own program, buffers and clock
 * slots): each must give the digest of the first run. Prints "engine: STEPS steps, in blocks
 * as by step, two threads at once each as alone, digest HEX".
 */
#include "engine.c" /* first: it sets the feature macros */

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

enum { NQ = 18, NT = 12, NC = 4, NOPS = 9, BLOCK = 10, WIDTH = 1 + NT + NT + NC };

typedef struct {
    void *lib;
    int v3;
    const char *guid;
    unsigned vr_q, vr_dq, vr_c, vr_t;
    int steps;
} Setup;

static const long no_messages = 0; /* the FMU log counter a Block watches: nothing logged */
static const int no_stop = 0;

typedef struct {
    const Setup *s;
    void *inst;
    unsigned vq[NQ], vdq[NQ], vc[NC], vt[NT];
    double q[NQ], dq[NQ], t[NT], reversed[NT];
    int c2[NC];              /* fmi2Boolean contacts */
    bool c3[NC];             /* fmi3Boolean contacts */
    long long c_wide[NC];    /* FMI 2.0: the contacts gathered into int64 */
    int c_narrow[NC];        /* FMI 3.0: the contacts gathered into int32 */
    long rev_idx[NT], id_idx[NC];
    StepFlags flags;
    double times[3];
    Op ops[NOPS];
    double rows[BLOCK * WIDTH]; /* qc_steps' rows: time, torques, reversed, contacts */
    RowSource sources[3];
    Bound bound;
    int blocks;                 /* 1: qc_steps in blocks of BLOCK steps; 0: qc_run per step */
    unsigned long long digest;
    int rc;
    char failure[256];
} Job;

static void die(const char *what) {
    fprintf(stderr, "engine_host: %s\n", what);
    exit(2);
}

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) die(name);
    return p;
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    if (status >= fmi2Error) fprintf(stderr, "FMU: %s\n", message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env, (void)category;
    if (status >= fmi3Error) fprintf(stderr, "FMU: %s\n", message);
}

static void fnv(unsigned long long *h, const void *p, size_t n) {
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++) *h = (*h ^ b[i]) * 1099511628211ULL;
}

static Op call(long clock, any_fn fn, void *comp, const unsigned *vr, size_t n, void *buf,
               size_t n_values) {
    Op op;
    memset(&op, 0, sizeof op);
    op.kind = n_values ? OP_CALL3 : OP_CALL;
    op.clock = clock;
    op.fn = fn;
    op.comp = comp;
    op.vr = vr;
    op.n = n;
    op.buf = buf;
    op.n_values = n_values;
    return op;
}

static Op gather(void *dst, long dst_type, const void *src, long src_type, const long *src_idx,
                 size_t n) {
    Op op;
    memset(&op, 0, sizeof op);
    op.kind = OP_GATHER;
    op.clock = -1;
    op.buf = dst;
    op.src = src;
    op.src_idx = src_idx;
    op.n = n;
    op.dst_type = dst_type;
    op.src_type = src_type;
    return op;
}

/* the program of one instance; every array of the FMI 3.0 calls is one value reference */
static void program(Job *j) {
    const Setup *s = j->s;
    void *L = s->lib;
    for (int i = 0; i < NQ; i++) {
        j->vq[i] = s->vr_q + (unsigned)(s->v3 ? 0 : i);
        j->vdq[i] = s->vr_dq + (unsigned)(s->v3 ? 0 : i);
    }
    for (int i = 0; i < NC; i++) {
        j->vc[i] = s->vr_c + (unsigned)(s->v3 ? 0 : i);
        j->id_idx[i] = i;
    }
    for (int i = 0; i < NT; i++) {
        j->vt[i] = s->vr_t + (unsigned)(s->v3 ? 0 : i);
        j->rev_idx[i] = NT - 1 - i;
    }
    Op *o = j->ops;
    if (!s->v3) {
        o[0] = call(2, (any_fn)sym(L, "fmi2SetReal"), j->inst, j->vq, NQ, j->q, 0);
        o[1] = call(2, (any_fn)sym(L, "fmi2SetReal"), j->inst, j->vdq, NQ, j->dq, 0);
        o[2] = call(2, (any_fn)sym(L, "fmi2SetBoolean"), j->inst, j->vc, NC, j->c2, 0);
        o[3] = call(0, (any_fn)sym(L, "fmi2DoStep"), j->inst, NULL, 0, NULL, 0);
        o[3].kind = OP_STEP;
        o[4] = call(1, (any_fn)sym(L, "fmi2GetReal"), j->inst, j->vt, NT, j->t, 0);
        o[7] = call(1, (any_fn)sym(L, "fmi2GetBoolean"), j->inst, j->vc, NC, j->c2, 0);
        o[8] = gather(j->c_wide, T_I64, j->c2, T_I32, j->id_idx, NC);
    } else {
        o[0] = call(2, (any_fn)sym(L, "fmi3SetFloat64"), j->inst, j->vq, 1, j->q, NQ);
        o[1] = call(2, (any_fn)sym(L, "fmi3SetFloat64"), j->inst, j->vdq, 1, j->dq, NQ);
        o[2] = call(2, (any_fn)sym(L, "fmi3SetBoolean"), j->inst, j->vc, 1, j->c3, NC);
        o[3] = call(0, (any_fn)sym(L, "fmi3DoStep"), j->inst, NULL, 0, &j->flags, 0);
        o[3].kind = OP_STEP3;
        o[4] = call(1, (any_fn)sym(L, "fmi3GetFloat64"), j->inst, j->vt, 1, j->t, NT);
        o[7] = call(1, (any_fn)sym(L, "fmi3GetBoolean"), j->inst, j->vc, 1, j->c3, NC);
        o[8] = gather(j->c_narrow, T_I32, j->c3, T_B8, j->id_idx, NC);
    }
    memset(&o[5], 0, sizeof o[5]);
    o[5].kind = OP_FINITE;
    o[5].clock = -1;
    o[5].buf = j->t;
    o[5].n = NT;
    o[6] = gather(j->reversed, T_F64, j->t, T_F64, j->rev_idx, NT);
}

static int start(Job *j) {
    const Setup *s = j->s;
    if (!s->v3) {
        static const fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
        fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)sym(s->lib, "fmi2Instantiate");
        j->inst = inst("engine", fmi2CoSimulation, s->guid, "", &cb, fmi2False, fmi2False);
        if (!j->inst) return -1;
        if (((fmi2SetupExperimentTYPE *)sym(s->lib, "fmi2SetupExperiment"))(
                j->inst, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
            ((fmi2EnterInitializationModeTYPE *)sym(s->lib, "fmi2EnterInitializationMode"))(
                j->inst) != fmi2OK ||
            ((fmi2ExitInitializationModeTYPE *)sym(s->lib, "fmi2ExitInitializationMode"))(
                j->inst) != fmi2OK)
            return -1;
    } else {
        fmi3InstantiateCoSimulationTYPE *inst =
            (fmi3InstantiateCoSimulationTYPE *)sym(s->lib, "fmi3InstantiateCoSimulation");
        j->inst = inst("engine", s->guid, "", fmi3False, fmi3False, fmi3False, fmi3False, NULL,
                       0, NULL, logger3, NULL);
        if (!j->inst) return -1;
        if (((fmi3EnterInitializationModeTYPE *)sym(s->lib, "fmi3EnterInitializationMode"))(
                j->inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK ||
            ((fmi3ExitInitializationModeTYPE *)sym(s->lib, "fmi3ExitInitializationMode"))(
                j->inst) != fmi3OK)
            return -1;
    }
    return 0;
}

static void finish(Job *j) {
    if (!j->inst) return;
    if (!j->s->v3) ((fmi2FreeInstanceTYPE *)sym(j->s->lib, "fmi2FreeInstance"))(j->inst);
    else ((fmi3FreeInstanceTYPE *)sym(j->s->lib, "fmi3FreeInstance"))(j->inst);
    j->inst = NULL;
}

/* the inputs of steps k .. k + BLOCK - 1 */
static void inputs(Job *j, int k) {
    for (int i = 0; i < NQ; i++) {
        j->q[i] = 0.01 * (i + 1) + 1e-4 * k;
        j->dq[i] = 0.02 - 1e-4 * ((k / BLOCK) % 7);
    }
    for (int i = 0; i < NC; i++) {
        j->c2[i] = (k / 50 + i) % 2;
        j->c3[i] = j->c2[i] != 0;
    }
}

/* the digest of one step's torques, their reversal and contacts */
static void digest(Job *j, const double *t, const double *reversed, const long long *c) {
    fnv(&j->digest, t, NT * sizeof(double));
    fnv(&j->digest, reversed, NT * sizeof(double));
    fnv(&j->digest, c, NC * sizeof(long long));
}

static int by_step(Job *j, int k) {
    const double h = 1e-3;
    const double th[2] = {k * h, h};
    int status = 0;
    int at = qc_run(j->ops, 0, NOPS, th, j->times, &status);
    if (at >= 0) {
        snprintf(j->failure, sizeof j->failure, "step %d: operation %d gave %d", k, at, status);
        return 1;
    }
    for (int i = 0; i < NT; i++)
        if (memcmp(&j->reversed[i], &j->t[NT - 1 - i], sizeof(double)) != 0) {
            snprintf(j->failure, sizeof j->failure, "step %d: gather of the torques", k);
            return 1;
        }
    long long c[NC];
    for (int i = 0; i < NC; i++) {
        c[i] = j->s->v3 ? j->c_narrow[i] : j->c_wide[i];
        if (c[i] != (j->s->v3 ? (long long)j->c3[i] : (long long)j->c2[i])) {
            snprintf(j->failure, sizeof j->failure, "step %d: gather of the contacts", k);
            return 1;
        }
    }
    digest(j, j->t, j->reversed, c);
    return 0;
}

/* steps k .. k + BLOCK - 1 by qc_steps, digested from its rows */
static int in_block(Job *j, int k) {
    Block b;
    memset(&b, 0, sizeof b);
    b.t0 = 0.0;
    b.h = 1e-3;
    b.n = k;
    b.phase = PH_ADVANCE;
    b.n_end = k + BLOCK;
    b.advance = j->ops;
    b.n_advance = NOPS;
    b.exchange = NULL; /* an exchange of no operations */
    b.times = j->times;
    b.interval = 1;
    b.rows = j->rows;
    b.width = WIDTH;
    b.row_end = BLOCK;
    b.sources = j->sources;
    b.n_sources = 3;
    b.bounds = &j->bound;
    b.n_bounds = 1;
    b.log_count = &no_messages;
    b.stop = &no_stop;
    b.yield_after = 1e-9; /* hands back after every step: called again until the rows fill */
    int reason, calls = 0;
    do {
        reason = qc_steps(&b);
        calls++;
    } while (reason == R_YIELD);
    /* the rows are full at the block's end: R_ROWS before R_END */
    if (reason != R_ROWS || b.n != k + BLOCK || b.row != BLOCK || calls < 2 ||
        qc_steps(&b) != R_END) {
        snprintf(j->failure, sizeof j->failure, "steps from %d: qc_steps returned %d at %ld "
                 "(phase %ld, operation %ld, status %ld), %ld rows", k, reason, b.n, b.phase,
                 b.k, b.status, b.row);
        return 1;
    }
    for (int r = 0; r < BLOCK; r++) {
        const double *row = j->rows + r * WIDTH;
        long long c[NC];
        if (memcmp(&row[0], &(double){(k + r + 1) * 1e-3}, sizeof(double)) != 0) {
            snprintf(j->failure, sizeof j->failure, "step %d: the row's time", k + r);
            return 1;
        }
        for (int i = 0; i < NC; i++) c[i] = (long long)row[1 + 2 * NT + i];
        digest(j, row + 1, row + 1 + NT, c);
    }
    return 0;
}

static void *run(void *arg) {
    Job *j = arg;
    j->digest = 14695981039346656037ULL;
    j->rc = 0;
    if (start(j) != 0) {
        snprintf(j->failure, sizeof j->failure, "instantiation or initialization failed");
        j->rc = 1;
        finish(j);
        return NULL;
    }
    program(j);
    j->sources[0] = (RowSource){j->t, T_F64, 1, NT};
    j->sources[1] = (RowSource){j->reversed, T_F64, 1 + NT, NT};
    j->sources[2] = j->s->v3 ? (RowSource){j->c3, T_B8, 1 + 2 * NT, NC}
                             : (RowSource){j->c2, T_I32, 1 + 2 * NT, NC};
    j->bound = (Bound){j->t, 0, -1e300, 1e300};
    for (int k = 0; k < j->s->steps && !j->rc; k += BLOCK) {
        inputs(j, k);
        if (j->blocks) {
            j->rc = in_block(j, k);
        } else {
            for (int i = 0; i < BLOCK && k + i < j->s->steps && !j->rc; i++)
                j->rc = by_step(j, k + i);
        }
    }
    finish(j);
    return NULL;
}

int main(int argc, char **argv) {
    if (argc != 9) die("usage: engine_host LIB 2|3 GUID VR_Q VR_DQ VR_CONTACT VR_T STEPS");
    Setup s;
    s.lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!s.lib) die(dlerror());
    s.v3 = !strcmp(argv[2], "3");
    s.guid = argv[3];
    s.vr_q = (unsigned)atol(argv[4]);
    s.vr_dq = (unsigned)atol(argv[5]);
    s.vr_c = (unsigned)atol(argv[6]);
    s.vr_t = (unsigned)atol(argv[7]);
    s.steps = atoi(argv[8]);
    if (s.steps % BLOCK != 0) die("STEPS must be a multiple of 10");
    Job *jobs = calloc(4, sizeof *jobs);
    if (!jobs) die("out of memory");
    for (int i = 0; i < 4; i++) {
        jobs[i].s = &s;
        jobs[i].blocks = i % 2;
    }
    for (int i = 0; i < 2; i++) {
        run(&jobs[i]);
        if (jobs[i].rc) die(jobs[i].failure);
    }
    if (jobs[1].digest != jobs[0].digest) die("the run in blocks differs from the run by step");
    pthread_t th[2];
    for (int i = 0; i < 2; i++)
        if (pthread_create(&th[i], NULL, run, &jobs[2 + i]) != 0) die("pthread_create");
    for (int i = 0; i < 2; i++) pthread_join(th[i], NULL);
    for (int i = 2; i < 4; i++) {
        if (jobs[i].rc) die(jobs[i].failure);
        if (jobs[i].digest != jobs[0].digest) die("a thread's run differs from the run alone");
    }
    printf("engine: %d steps, in blocks as by step, two threads at once each as alone, "
           "digest %016llx\n", s.steps,
           jobs[0].digest);
    free(jobs);
    return 0;
}
