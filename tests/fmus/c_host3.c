/* A plain C FMI 3.0 co-simulation host: no Python, nothing prepared in the environment.
 *
 * Loads unzipped FMI 3.0 co-simulation FMUs with dlopen(RTLD_NOW | RTLD_LOCAL), instantiates
 * them, exchanges in Initialization Mode, steps all Jacobi-style (every input from the outputs
 * at t_n) and writes `t,value` of one Float64 element per communication point.
 *
 *   c_host3 WIRING OUT.csv STEPS H
 *
 * WIRING, one item per line:
 *   unit NAME DIR MODEL_IDENTIFIER TOKEN
 *   link F|B FROM_UNIT VR TO_UNIT VR N     (a whole array of N Float64 (F) or Boolean (B))
 *   watch UNIT VR N INDEX                  (element INDEX, 0-based, of a Float64[N])
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define MAX_UNITS 4
#define MAX_LINKS 16

typedef struct {
    char name[64], dir[2048], id[256], token[128];
    void *lib;
    fmi3Instance inst;
    fmi3GetFloat64TYPE *getF;
    fmi3SetFloat64TYPE *setF;
    fmi3GetBooleanTYPE *getB;
    fmi3SetBooleanTYPE *setB;
    fmi3DoStepTYPE *doStep;
} Unit;

typedef struct {
    char type;
    int from, to;
    fmi3ValueReference from_vr, to_vr;
    size_t n;
} Link;

static Unit units[MAX_UNITS];
static int nunits;
static Link links[MAX_LINKS];
static int nlinks;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    fprintf(stderr, "[%s] status %d: %s\n", category, (int)status, message);
}

static void die(const char *what, const char *detail) {
    fprintf(stderr, "c_host3: %s: %s\n", what, detail ? detail : "");
    exit(2);
}

static void *sym(Unit *u, const char *name) {
    void *p = dlsym(u->lib, name);
    if (!p) die("missing symbol", name);
    return p;
}

static void check(fmi3Status s, const Unit *u, const char *what) {
    if (s > fmi3Warning) die(what, u->name);
}

static void exchange(void) {
    double fbuf[64];
    fmi3Boolean bbuf[64];
    for (int i = 0; i < nlinks; i++) {
        Link *l = &links[i];
        Unit *a = &units[l->from], *b = &units[l->to];
        if (l->type == 'F') {
            check(a->getF(a->inst, &l->from_vr, 1, fbuf, l->n), a, "fmi3GetFloat64");
            check(b->setF(b->inst, &l->to_vr, 1, fbuf, l->n), b, "fmi3SetFloat64");
        } else {
            check(a->getB(a->inst, &l->from_vr, 1, bbuf, l->n), a, "fmi3GetBoolean");
            check(b->setB(b->inst, &l->to_vr, 1, bbuf, l->n), b, "fmi3SetBoolean");
        }
    }
}

static int unit_index(const char *name) {
    for (int i = 0; i < nunits; i++)
        if (!strcmp(units[i].name, name)) return i;
    die("unknown unit", name);
    return -1;
}

int main(int argc, char **argv) {
    if (argc < 5) die("usage", "c_host3 WIRING OUT.csv STEPS H");
    FILE *w = fopen(argv[1], "r");
    if (!w) die("cannot read", argv[1]);
    char line[4096];
    int watch_unit = 0;
    fmi3ValueReference watch_vr = 0;
    size_t watch_n = 1, watch_index = 0;
    while (fgets(line, sizeof line, w)) {
        char kind[16];
        if (sscanf(line, "%15s", kind) != 1) continue;
        if (!strcmp(kind, "unit")) {
            if (nunits == MAX_UNITS) die("too many units", line);
            Unit *u = &units[nunits++];
            if (sscanf(line, "unit %63s %2047s %255s %127s", u->name, u->dir, u->id, u->token) != 4)
                die("bad unit line", line);
        } else if (!strcmp(kind, "link")) {
            char t, from[64], to[64];
            unsigned fv, tv;
            size_t n;
            if (nlinks == MAX_LINKS) die("too many links", line);
            if (sscanf(line, "link %c %63s %u %63s %u %zu", &t, from, &fv, to, &tv, &n) != 6)
                die("bad link line", line);
            if (n == 0 || n > 64) die("a link of 1..64 values only", line);
            links[nlinks++] = (Link){t, unit_index(from), unit_index(to), fv, tv, n};
        } else if (!strcmp(kind, "watch")) {
            char u[64];
            unsigned vr;
            if (sscanf(line, "watch %63s %u %zu %zu", u, &vr, &watch_n, &watch_index) != 4)
                die("bad watch line", line);
            if (watch_n == 0 || watch_n > 64 || watch_index >= watch_n)
                die("a watch of 1..64 values and an index among them only", line);
            watch_unit = unit_index(u);
            watch_vr = vr;
        }
    }
    fclose(w);
    long steps = atol(argv[3]);
    double h = atof(argv[4]);
    for (int i = 0; i < nunits; i++) {
        Unit *u = &units[i];
        char path[4096], res[4200];
        snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", u->dir, u->id);
        u->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!u->lib) die("dlopen", dlerror());
        u->getF = sym(u, "fmi3GetFloat64");
        u->setF = sym(u, "fmi3SetFloat64");
        u->getB = sym(u, "fmi3GetBoolean");
        u->setB = sym(u, "fmi3SetBoolean");
        u->doStep = sym(u, "fmi3DoStep");
        snprintf(res, sizeof res, "%s/resources/", u->dir);
        u->inst = ((fmi3InstantiateCoSimulationTYPE *)sym(u, "fmi3InstantiateCoSimulation"))(
            u->name, u->token, res, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
            logger, NULL);
        if (!u->inst) die("fmi3InstantiateCoSimulation returned NULL", u->name);
    }
    for (int i = 0; i < nunits; i++)
        check(((fmi3EnterInitializationModeTYPE *)sym(&units[i], "fmi3EnterInitializationMode"))(
                  units[i].inst, fmi3False, 0.0, 0.0, fmi3False, 0.0), &units[i], "enter");
    exchange();
    for (int i = 0; i < nunits; i++)
        check(((fmi3ExitInitializationModeTYPE *)sym(&units[i], "fmi3ExitInitializationMode"))(
                  units[i].inst), &units[i], "exit");
    exchange();
    FILE *out = fopen(argv[2], "w");
    if (!out) die("cannot write", argv[2]);
    double wbuf[64];
    Unit *wu = &units[watch_unit];
    check(wu->getF(wu->inst, &watch_vr, 1, wbuf, watch_n), wu, "watch");
    fprintf(out, "time,value\n%.17g,%.17g\n", 0.0, wbuf[watch_index]);
    for (long n = 0; n < steps; n++) {
        for (int i = 0; i < nunits; i++) {
            fmi3Boolean ev, term, early;
            fmi3Float64 last;
            check(units[i].doStep(units[i].inst, n * h, h, fmi3True, &ev, &term, &early, &last),
                  &units[i], "fmi3DoStep");
        }
        exchange();
        check(wu->getF(wu->inst, &watch_vr, 1, wbuf, watch_n), wu, "watch");
        fprintf(out, "%.17g,%.17g\n", (n + 1) * h, wbuf[watch_index]);
    }
    fclose(out);
    for (int i = 0; i < nunits; i++) {
        check(((fmi3TerminateTYPE *)sym(&units[i], "fmi3Terminate"))(units[i].inst), &units[i],
              "terminate");
        ((fmi3FreeInstanceTYPE *)sym(&units[i], "fmi3FreeInstance"))(units[i].inst);
    }
    printf("c_host3: %ld steps of %g s\n", steps, h);
    return 0;
}
