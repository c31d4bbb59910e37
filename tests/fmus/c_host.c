/* A plain C co-simulation host: no Python, nothing prepared in the environment.
 *
 * Loads unzipped co-simulation FMUs (a plant and a controller; up to MAX_UNITS) with
 * dlopen(RTLD_NOW | RTLD_LOCAL), instantiates them, exchanges their outputs and inputs in
 * initialization mode, then steps all Jacobi-style (every input from the outputs at t_n,
 * every unit steps from t_n) and writes `t,value` of the watched outputs per communication
 * point.
 *
 *   c_host WIRING OUT.csv STEPS H [threads]
 *
 * WIRING, one item per line:
 *   unit NAME DIR MODEL_IDENTIFIER GUID       (e.g. the plant first, then the controller)
 *   link TYPE FROM_UNIT VR TO_UNIT VR         (TYPE: R real, B boolean)
 *   set UNIT VR VALUE                         (a Real set in initialization mode)
 *   watch UNIT VR                             (a Real written to OUT.csv: columns value,
 *                                              value2, ... in the order of the lines)
 * With "threads", every FMI call after fmi2Instantiate is made from a new worker thread that
 * is joined before the next call (as thread-pool hosts do; no thread is ever reused).
 */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_LINKS 256
#define MAX_UNITS 4
#define MAX_WATCH 8

typedef struct {
    char name[64], dir[2048], id[256], guid[128];
    void *lib;
    fmi2Component c;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2DoStepTYPE *doStep;
} Unit;

typedef struct {
    char type;
    int from, to;
    fmi2ValueReference from_vr, to_vr;
} Link;

static Unit units[MAX_UNITS];
static int nunits;
static Link links[MAX_LINKS];
static int nlinks;
static int watch_unit[MAX_WATCH], nwatch;
static fmi2ValueReference watch_vr[MAX_WATCH];
static struct { int unit; fmi2ValueReference vr; fmi2Real value; } sets[MAX_LINKS];
static int nsets;
static int threaded;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    fprintf(stderr, "[%s] %s status %d: %s\n", category, name, (int)status, buf);
}

static void die(const char *what, const char *detail) {
    fprintf(stderr, "c_host: %s: %s\n", what, detail ? detail : "");
    exit(2);
}

static void *sym(Unit *u, const char *name) {
    void *p = dlsym(u->lib, name);
    if (!p) die("missing symbol", name);
    return p;
}

/* ---- calls, optionally each from a fresh thread */
typedef struct {
    int what; /* 0 setup, 1 enter, 2 exit, 3 step, 4 terminate */
    Unit *u;
    double t, h;
    fmi2Status status;
} Job;

static void *run_job(void *arg) {
    Job *j = arg;
    Unit *u = j->u;
    switch (j->what) {
    case 0:
        j->status = ((fmi2SetupExperimentTYPE *)sym(u, "fmi2SetupExperiment"))(
            u->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        break;
    case 1:
        j->status = ((fmi2EnterInitializationModeTYPE *)sym(u, "fmi2EnterInitializationMode"))(u->c);
        break;
    case 2:
        j->status = ((fmi2ExitInitializationModeTYPE *)sym(u, "fmi2ExitInitializationMode"))(u->c);
        break;
    case 3: j->status = u->doStep(u->c, j->t, j->h, fmi2True); break;
    case 4: j->status = ((fmi2TerminateTYPE *)sym(u, "fmi2Terminate"))(u->c); break;
    }
    return NULL;
}

static void call(int what, Unit *u, double t, double h) {
    Job j = {what, u, t, h, fmi2OK};
    if (threaded) {
        pthread_t th;
        if (pthread_create(&th, NULL, run_job, &j) != 0) die("pthread_create", u->name);
        pthread_join(th, NULL);
    } else {
        run_job(&j);
    }
    if (j.status > fmi2Warning) {
        char d[128];
        snprintf(d, sizeof d, "%s: call %d at t = %g returned %d", u->name, what, t, j.status);
        die("FMI call failed", d);
    }
}

/* every link: read the source, write the destination */
static void exchange(void) {
    for (int i = 0; i < nlinks; i++) {
        Link *l = &links[i];
        Unit *a = &units[l->from], *b = &units[l->to];
        fmi2Status s;
        if (l->type == 'R') {
            fmi2Real v;
            s = a->getReal(a->c, &l->from_vr, 1, &v);
            if (s == fmi2OK) s = b->setReal(b->c, &l->to_vr, 1, &v);
        } else {
            fmi2Boolean v;
            s = a->getBoolean(a->c, &l->from_vr, 1, &v);
            if (s == fmi2OK) s = b->setBoolean(b->c, &l->to_vr, 1, &v);
        }
        if (s != fmi2OK) die("exchange failed", a->name);
    }
}

static int unit_index(const char *name) {
    for (int i = 0; i < nunits; i++)
        if (!strcmp(units[i].name, name)) return i;
    die("unknown unit", name);
    return -1;
}

int main(int argc, char **argv) {
    if (argc < 5) die("usage", "c_host WIRING OUT.csv STEPS H [threads]");
    threaded = argc > 5 && !strcmp(argv[5], "threads");
    FILE *w = fopen(argv[1], "r");
    if (!w) die("cannot read", argv[1]);
    char line[4096];
    while (fgets(line, sizeof line, w)) {
        char kind[16];
        if (sscanf(line, "%15s", kind) != 1) continue;
        if (!strcmp(kind, "unit")) {
            if (nunits == MAX_UNITS) die("too many units", line);
            Unit *u = &units[nunits++];
            if (sscanf(line, "unit %63s %2047s %255s %127s", u->name, u->dir, u->id, u->guid) != 4)
                die("bad unit line", line);
        } else if (!strcmp(kind, "link")) {
            char t, from[64], to[64];
            unsigned fv, tv;
            if (nlinks == MAX_LINKS) die("too many links", line);
            if (sscanf(line, "link %c %63s %u %63s %u", &t, from, &fv, to, &tv) != 5)
                die("bad link line", line);
            links[nlinks++] = (Link){t, unit_index(from), unit_index(to), fv, tv};
        } else if (!strcmp(kind, "set")) {
            char u[64];
            if (nsets == MAX_LINKS) die("too many set lines", line);
            if (sscanf(line, "set %63s %u %lf", u, &sets[nsets].vr, &sets[nsets].value) != 3)
                die("bad set line", line);
            sets[nsets++].unit = unit_index(u);
        } else if (!strcmp(kind, "watch")) {
            char u[64];
            if (nwatch == MAX_WATCH) die("too many watch lines", line);
            if (sscanf(line, "watch %63s %u", u, &watch_vr[nwatch]) != 2)
                die("bad watch line", line);
            watch_unit[nwatch++] = unit_index(u);
        }
    }
    fclose(w);
    if (nwatch == 0) die("no watch line in", argv[1]);
    long steps = atol(argv[3]);
    double h = atof(argv[4]);

    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    for (int i = 0; i < nunits; i++) {
        Unit *u = &units[i];
        char path[4096], uri[4200];
        snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", u->dir, u->id);
        u->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!u->lib) die("dlopen", dlerror());
        u->getReal = sym(u, "fmi2GetReal");
        u->setReal = sym(u, "fmi2SetReal");
        u->getBoolean = sym(u, "fmi2GetBoolean");
        u->setBoolean = sym(u, "fmi2SetBoolean");
        u->doStep = sym(u, "fmi2DoStep");
        snprintf(uri, sizeof uri, "file://%s/resources", u->dir);
        u->c = ((fmi2InstantiateTYPE *)sym(u, "fmi2Instantiate"))(
            u->name, fmi2CoSimulation, u->guid, uri, &cb, fmi2False, fmi2False);
        if (!u->c) die("fmi2Instantiate returned NULL", u->name);
    }
    for (int i = 0; i < nunits; i++) call(0, &units[i], 0, 0);
    for (int i = 0; i < nunits; i++) call(1, &units[i], 0, 0);
    for (int i = 0; i < nsets; i++) {
        Unit *u = &units[sets[i].unit];
        if (u->setReal(u->c, &sets[i].vr, 1, &sets[i].value) != fmi2OK)
            die("set failed", u->name);
    }
    exchange(); /* both have no feedthrough: one pass settles */
    for (int i = 0; i < nunits; i++) call(2, &units[i], 0, 0);
    exchange();

    FILE *out = fopen(argv[2], "w");
    if (!out) die("cannot write", argv[2]);
    fprintf(out, "time");
    for (int k = 0; k < nwatch; k++) {
        if (k) fprintf(out, ",value%d", k + 1);
        else fprintf(out, ",value");
    }
    fprintf(out, "\n");
    for (long n = 0; n <= steps; n++) {
        if (n > 0) {
            for (int i = 0; i < nunits; i++) call(3, &units[i], (n - 1) * h, h);
            exchange();
        }
        fprintf(out, "%.17g", n * h);
        for (int k = 0; k < nwatch; k++) {
            Unit *wu = &units[watch_unit[k]];
            fmi2Real z;
            if (wu->getReal(wu->c, &watch_vr[k], 1, &z) != fmi2OK)
                die("getReal failed", wu->name);
            fprintf(out, ",%.17g", z);
        }
        fprintf(out, "\n");
    }
    fclose(out);
    for (int i = 0; i < nunits; i++) {
        call(4, &units[i], steps * h, 0);
        ((fmi2FreeInstanceTYPE *)sym(&units[i], "fmi2FreeInstance"))(units[i].c);
    }
    printf("c_host: %ld steps of %g s, %s\n", steps, h, threaded ? "threads" : "one thread");
    return 0;
}
