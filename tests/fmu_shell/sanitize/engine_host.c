/* A C host of the master's exchange engine (cosim/master/engine.c, included below: its Op,
 * StepFlags and codes are the ones this host builds programs from) for the sanitizer tests
 * (test_engine_sanitized.py). It dlopens a C-law FMU's MODEL.so (FMI 2.0 or 3.0) and runs,
 * per instance, a program of every kind of operation per step: the coordinates, velocities
 * and contacts set (fmi2Set* / fmi3Set*), the step (fmi2DoStep / fmi3DoStep with its flags),
 * the torques read, checked finite, and gathered into a second buffer in reverse order, and
 * the contacts gathered from int32 into int64 (FMI 2.0) or from bool into int32 (FMI 3.0).
 *
 *   engine_host LIB 2|3 GUID VR_Q VR_DQ VR_CONTACT VR_T STEPS
 *
 * One instance alone first, then two instances made and stepped from two threads at once (each
 * its own program, buffers and clock slots): each must give the digest of the run alone.
 * Prints "engine: STEPS steps, two threads at once each as alone, digest HEX".
 */
#include "engine.c" /* first: it sets the feature macros */

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

enum { NQ = 18, NT = 12, NC = 4, NOPS = 9 };

typedef struct {
    void *lib;
    int v3;
    const char *guid;
    unsigned vr_q, vr_dq, vr_c, vr_t;
    int steps;
} Setup;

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
    const double h = 1e-3;
    for (int k = 0; k < j->s->steps; k++) {
        for (int i = 0; i < NQ; i++) {
            j->q[i] = 0.01 * (i + 1) + 1e-4 * k;
            j->dq[i] = 0.02 - 1e-4 * (k % 7);
        }
        for (int i = 0; i < NC; i++) {
            j->c2[i] = (k / 50 + i) % 2;
            j->c3[i] = j->c2[i] != 0;
        }
        const double th[2] = {k * h, h};
        int status = 0;
        int at = qc_run(j->ops, 0, NOPS, th, j->times, &status);
        if (at >= 0) {
            snprintf(j->failure, sizeof j->failure, "step %d: operation %d gave %d", k, at,
                     status);
            j->rc = 1;
            break;
        }
        fnv(&j->digest, j->t, sizeof j->t);
        fnv(&j->digest, j->reversed, sizeof j->reversed);
        for (int i = 0; i < NT; i++)
            if (memcmp(&j->reversed[i], &j->t[NT - 1 - i], sizeof(double)) != 0) {
                snprintf(j->failure, sizeof j->failure, "step %d: gather of the torques", k);
                j->rc = 1;
            }
        for (int i = 0; i < NC; i++) {
            long long v = j->s->v3 ? j->c_narrow[i] : j->c_wide[i];
            if (v != (j->s->v3 ? (long long)j->c3[i] : (long long)j->c2[i])) {
                snprintf(j->failure, sizeof j->failure, "step %d: gather of the contacts", k);
                j->rc = 1;
            }
            fnv(&j->digest, &v, sizeof v);
        }
        if (j->rc) break;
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
    Job *jobs = calloc(3, sizeof *jobs);
    if (!jobs) die("out of memory");
    for (int i = 0; i < 3; i++) jobs[i].s = &s;
    run(&jobs[0]);
    if (jobs[0].rc) die(jobs[0].failure);
    pthread_t th[2];
    for (int i = 0; i < 2; i++)
        if (pthread_create(&th[i], NULL, run, &jobs[1 + i]) != 0) die("pthread_create");
    for (int i = 0; i < 2; i++) pthread_join(th[i], NULL);
    for (int i = 1; i < 3; i++) {
        if (jobs[i].rc) die(jobs[i].failure);
        if (jobs[i].digest != jobs[0].digest) die("a thread's run differs from the run alone");
    }
    printf("engine: %d steps, two threads at once each as alone, digest %016llx\n", s.steps,
           jobs[0].digest);
    free(jobs);
    return 0;
}
