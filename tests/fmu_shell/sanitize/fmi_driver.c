/* A C host for the sanitizer tests of our FMU binary (fmu_shell/binary/): it dlopens one
 * MODEL.so (FMI 2.0 or 3.0; the Python-backed binary, or the one linked with the stub bridge)
 * and runs the whole life of an instance through it:
 *
 *   instantiate, logging, (setup), parameters, initialization with inputs set and outputs
 *   read, steps with inputs and outputs, get / serialize / deserialize / set FMU states, a
 *   replay from a restored state, terminate, reset, a second initialization and step, free.
 *
 *   fmi_driver path    LIB RESOURCES 2|3 CONFIG   the trace of every call and value (exact bits)
 *   fmi_driver sweep   LIB RESOURCES 2|3 CONFIG [FIRST [LAST [STRIDE]]]
 *   fmi_driver threads LIB RESOURCES 2|3 CONFIG [ROUNDS [alone-first]]
 *   fmi_driver probe   LIB RESOURCES 2|3 CONFIG race|leak
 *
 * sweep: for N = FIRST, FIRST + STRIDE, ... the library (a build with -DQC_ALLOC_FAIL_TEST)
 * fails its N-th fallible operation (qc_test_fail_at); the first call that does not return OK
 * must return Error (instantiate: NULL) with exactly one log line, the failure must be the
 * injected one, and after fmi?FreeInstance no block of the binary's allocator may be left
 * (qc_test_live); where Python runs in the process, the interpreter's allocated blocks must
 * be as many after a repeated run as before it (no reference leaked). It ends when a whole
 * life runs without reaching N.
 * threads: two instances, made and stepped from two threads at once (the first time before
 * any other instance, so both load the bridge at once; with alone-first after one run alone),
 * then ROUNDS times more: each thread's trace must be the trace of a run alone.
 * FMI_DRIVER_REPEAT_EVERY=K repeats (and checks Python's blocks after) only every K-th N;
 * FMI_DRIVER_REPS=R runs every N R times, FMI_DRIVER_VERBOSE=1 prints each N's failure and
 * FMI_DRIVER_TRACEMALLOC=1 what Python holds more after each run (to find a reference leak).
 * probe: what the sanitizers must report (race: one instance stepped from two threads at once,
 * which FMI forbids; leak: a block the driver loses).
 *
 * CONFIG, one item per line (value references as the FMI version numbers them; COUNT: FMI 2.0
 * the consecutive value references VR.., FMI 3.0 the values of VR):
 *   guid TOKEN          steps N          h STEP           category NAME
 *   python_blocks off   (no check of the interpreter's blocks: a unit that leaks by itself)
 *   real_param VR COUNT VALUE   int_param ...   string_param VR TEXT   (set when instantiated)
 *   real_in VR COUNT VALUE      int_in ...      bool_in ...            (set before each step)
 *   real_out VR COUNT           int_out ...     bool_out ...   string_out VR   (read after)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


#include "fmi_lib.h"

/* ------------------------------------------------------------------ what a run does */

#define MAX_ITEMS 32
typedef struct {
    char kind; /* R I B S */
    int role;  /* 0 param, 1 in, 2 out */
    unsigned vr;
    size_t count;
    double value;
    char text[128];
} Item;

typedef struct {
    char guid[128], category[64];
    int steps;
    int python_blocks; /* check the interpreter's blocks in a sweep */
    double h;
    Item item[MAX_ITEMS];
    int nitems;
} Config;

static void read_config(Config *c, const char *path) {
    memset(c, 0, sizeof *c);
    c->steps = 4;
    c->h = 0.01;
    c->python_blocks = 1;
    FILE *f = fopen(path, "r");
    if (!f) die("cannot read %s", path);
    char line[512], kind[32];
    while (fgets(line, sizeof line, f)) {
        if (sscanf(line, "%31s", kind) != 1) continue;
        Item it;
        memset(&it, 0, sizeof it);
        it.count = 1;
        if (!strcmp(kind, "guid")) sscanf(line, "guid %127s", c->guid);
        else if (!strcmp(kind, "category")) sscanf(line, "category %63s", c->category);
        else if (!strcmp(kind, "steps")) sscanf(line, "steps %d", &c->steps);
        else if (!strcmp(kind, "h")) sscanf(line, "h %lf", &c->h);
        else if (!strcmp(kind, "python_blocks")) c->python_blocks = !strstr(line, "off");
        else if (!strcmp(kind, "string_param")) {
            it.kind = 'S';
            if (sscanf(line, "string_param %u %127s", &it.vr, it.text) != 2) die("%s", line);
        } else if (!strcmp(kind, "string_out")) {
            it.kind = 'S';
            it.role = 2;
            if (sscanf(line, "string_out %u", &it.vr) != 1) die("%s", line);
        } else {
            char type[8], role[8];
            if (sscanf(kind, "%7[a-z]_%7s", type, role) != 2) die("bad line: %s", line);
            it.kind = !strcmp(type, "real") ? 'R' : !strcmp(type, "int") ? 'I' : 'B';
            it.role = !strcmp(role, "param") ? 0 : !strcmp(role, "in") ? 1 : 2;
            int got = sscanf(line, "%*s %u %zu %lf", &it.vr, &it.count, &it.value);
            if (got < 2 || it.count == 0 || it.count > 64) die("bad line: %s", line);
        }
        if (it.kind) {
            if (c->nitems == MAX_ITEMS) die("too many items");
            c->item[c->nitems++] = it;
        }
    }
    fclose(f);
    if (!c->guid[0]) die("%s: no guid", path);
}

/* ------------------------------------------------------------------ one instance */

typedef struct {
    int lines, errors; /* log lines, and those of status Error or Fatal */
    char last[1024];
} Log;

typedef struct {
    char *buf;
    size_t len, cap;
} Trace;

static void trace(Trace *t, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void trace(Trace *t, const char *fmt, ...) {
    char line[2048];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n >= sizeof line) n = sizeof line - 1;
    if (t->len + (size_t)n + 1 > t->cap) {
        size_t cap = (t->cap ? 2 * t->cap : 4096) + (size_t)n;
        char *b = realloc(t->buf, cap);
        if (!b) die("out of memory for the trace");
        t->buf = b;
        t->cap = cap;
    }
    memcpy(t->buf + t->len, line, (size_t)n + 1);
    t->len += (size_t)n;
}

static void record(Log *l, int status, const char *message) {
    l->lines++;
    if (status >= 3) l->errors++;
    snprintf(l->last, sizeof l->last, "%.1000s", message ? message : "(NULL)");
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    (void)name, (void)category;
    char buf[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    record(env, (int)status, buf);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)category;
    record(env, (int)status, message);
}

typedef struct {
    const Lib *l;
    const Config *c;
    void *inst;
    Log log;
    Trace *tr;
    fmi2CallbackFunctions cb;
    int stop_at_failure; /* sweep: stop at the first call that is not OK */
    /* the first call that was not OK */
    const char *failed_call;
    int failed_status, failed_lines, failed_errors;
    char failed_msg[1024];
} Run;

/* one call: its status traced; 0 to go on, -1 to stop the run */
static int done(Run *r, const char *what, int status, int lines_before, int errors_before) {
    trace(r->tr, "%s -> %d\n", what, status);
    if (status == 0 || r->failed_call) return 0;
    r->failed_call = what;
    r->failed_status = status;
    r->failed_lines = r->log.lines - lines_before;
    r->failed_errors = r->log.errors - errors_before;
    snprintf(r->failed_msg, sizeof r->failed_msg, "%s", r->log.last);
    return -1;
}

#define CALL(what, expr)                                                  \
    do {                                                                  \
        int l0_ = r->log.lines, e0_ = r->log.errors;                      \
        int s_ = (int)(expr);                                             \
        if (done(r, what, s_, l0_, e0_) != 0) return -1;                  \
    } while (0)

static size_t scalars_of(const Run *r, const Item *it) { (void)r; return it->count; }

/* set an item (value + k / 1000 for inputs, so steps differ) */
static int set_item(Run *r, const Item *it, int k) {
    const Lib *l = r->l;
    size_t n = scalars_of(r, it);
    unsigned vr[64];
    double d[64];
    int i2[64];
    int64_t i3[64];
    fmi3Boolean b3[64];
    for (size_t i = 0; i < n; i++) {
        vr[i] = it->vr + (unsigned)i;
        d[i] = it->value + (it->role == 1 ? k * 1e-3 : 0.0) + (double)i * 1e-6;
        i2[i] = (int)it->value;
        i3[i] = (int64_t)it->value;
        b3[i] = it->value != 0;
    }
    fmi3ValueReference one = it->vr;
    const char *s = it->text;
    if (!l->v3) switch (it->kind) {
        case 'R': CALL("fmi2SetReal", l->setR2(r->inst, vr, n, d)); break;
        case 'I': CALL("fmi2SetInteger", l->setI2(r->inst, vr, n, i2)); break;
        case 'B': CALL("fmi2SetBoolean", l->setB2(r->inst, vr, n, i2)); break;
        default: CALL("fmi2SetString", l->setS2(r->inst, vr, 1, &s)); break;
        }
    else switch (it->kind) {
        case 'R': CALL("fmi3SetFloat64", l->setR3(r->inst, &one, 1, d, n)); break;
        case 'I': CALL("fmi3SetInt64", l->setI3(r->inst, &one, 1, i3, n)); break;
        case 'B': CALL("fmi3SetBoolean", l->setB3(r->inst, &one, 1, b3, n)); break;
        default: CALL("fmi3SetString", l->setS3(r->inst, &one, 1, &s, 1)); break;
        }
    return 0;
}

static int get_item(Run *r, const Item *it) {
    const Lib *l = r->l;
    size_t n = scalars_of(r, it);
    unsigned vr[64];
    double d[64];
    int i2[64];
    int64_t i3[64];
    fmi3Boolean b3[64];
    const char *s[1] = {NULL};
    for (size_t i = 0; i < n; i++) vr[i] = it->vr + (unsigned)i;
    fmi3ValueReference one = it->vr;
    char kind = it->kind;
    if (!l->v3) switch (kind) {
        case 'R': CALL("fmi2GetReal", l->getR2(r->inst, vr, n, d)); break;
        case 'I': CALL("fmi2GetInteger", l->getI2(r->inst, vr, n, i2)); break;
        case 'B': CALL("fmi2GetBoolean", l->getB2(r->inst, vr, n, i2)); break;
        default: CALL("fmi2GetString", l->getS2(r->inst, vr, 1, s)); break;
        }
    else switch (kind) {
        case 'R': CALL("fmi3GetFloat64", l->getR3(r->inst, &one, 1, d, n)); break;
        case 'I': CALL("fmi3GetInt64", l->getI3(r->inst, &one, 1, i3, n)); break;
        case 'B': CALL("fmi3GetBoolean", l->getB3(r->inst, &one, 1, b3, n)); break;
        default: CALL("fmi3GetString", l->getS3(r->inst, &one, 1, s, 1)); break;
        }
    trace(r->tr, "  %c%u:", kind, it->vr);
    for (size_t i = 0; i < n; i++) switch (kind) {
        case 'R': trace(r->tr, " %a", d[i]); break;
        case 'I': trace(r->tr, " %lld", l->v3 ? (long long)i3[i] : (long long)i2[i]); break;
        case 'B': trace(r->tr, " %d", l->v3 ? (int)b3[i] : i2[i]); break;
        default: trace(r->tr, " %s", s[0] ? s[0] : "(NULL)"); break;
        }
    trace(r->tr, "\n");
    return 0;
}

static int items(Run *r, int role, int k) {
    for (int i = 0; i < r->c->nitems; i++) {
        const Item *it = &r->c->item[i];
        if (it->role != role) continue;
        if ((role == 2 ? get_item(r, it) : set_item(r, it, k)) != 0) return -1;
    }
    return 0;
}

static int instantiate(Run *r, const char *resources, const char *name) {
    const Lib *l = r->l;
    int l0 = r->log.lines, e0 = r->log.errors;
    if (!l->v3) {
        char uri[4200];
        snprintf(uri, sizeof uri, "file://%s", resources);
        r->cb.logger = logger2;
        r->cb.allocateMemory = calloc;
        r->cb.freeMemory = free;
        r->cb.componentEnvironment = &r->log;
        r->inst = l->i2(name, fmi2CoSimulation, r->c->guid, uri, &r->cb, fmi2False, fmi2True);
    } else {
        r->inst = l->i3(name, r->c->guid, resources, fmi3False, fmi3True, fmi3False, fmi3False,
                        NULL, 0, &r->log, logger3, NULL);
    }
    return done(r, l->v3 ? "fmi3InstantiateCoSimulation" : "fmi2Instantiate",
                r->inst ? 0 : 3, l0, e0);
}

static int step(Run *r, double t) {
    const Lib *l = r->l;
    if (!l->v3) {
        CALL("fmi2DoStep", l->step2(r->inst, t, r->c->h, fmi2True));
    } else {
        fmi3Boolean ev, term, early;
        fmi3Float64 last;
        CALL("fmi3DoStep", l->step3(r->inst, t, r->c->h, fmi3True, &ev, &term, &early, &last));
        trace(r->tr, "  last %a term %d\n", last, (int)term);
    }
    return 0;
}

static int init_and_start(Run *r, int with_params) {
    const Lib *l = r->l;
    double stop = (r->c->steps + 2) * r->c->h * 4;
    if (!l->v3) CALL("fmi2SetupExperiment", l->setup2(r->inst, fmi2False, 0, 0, fmi2True, stop));
    if (with_params && items(r, 0, 0) != 0) return -1;
    if (!l->v3) CALL("fmi2EnterInitializationMode", l->enter2(r->inst));
    else CALL("fmi3EnterInitializationMode", l->enter3(r->inst, fmi3False, 0, 0, fmi3True, stop));
    if (items(r, 1, 0) != 0 || items(r, 2, 0) != 0) return -1;
    if (!l->v3) CALL("fmi2ExitInitializationMode", l->exit2(r->inst));
    else CALL("fmi3ExitInitializationMode", l->exit3(r->inst));
    return 0;
}

/* the whole life but instantiate and free; -1 when a call was not OK */
static int life(Run *r) {
    const Lib *l = r->l;
    const Config *c = r->c;
    if (c->category[0]) {
        const char *cat = c->category;
        if (!l->v3) CALL("fmi2SetDebugLogging", l->log2(r->inst, fmi2True, 1, &cat));
        else CALL("fmi3SetDebugLogging", l->log3(r->inst, fmi3True, 1, &cat));
    }
    if (init_and_start(r, 1) != 0) return -1;
    int mid = c->steps / 2;
    void *saved = NULL, *restored = NULL;
    for (int k = 0; k < c->steps; k++) {
        if (k == mid) { /* an FMU state, and a copy of it through its serialized bytes */
            size_t size = 0;
            if (!l->v3) {
                CALL("fmi2GetFMUstate", l->gets2(r->inst, &saved));
                CALL("fmi2SerializedFMUstateSize", l->size2(r->inst, saved, &size));
            } else {
                CALL("fmi3GetFMUState", l->gets3(r->inst, &saved));
                CALL("fmi3SerializedFMUStateSize", l->size3(r->inst, saved, &size));
            }
            unsigned char *bytes = malloc(size ? size : 1);
            if (!bytes) die("out of memory");
            int l0 = r->log.lines, e0 = r->log.errors;
            int s = !l->v3 ? l->ser2(r->inst, saved, (fmi2Byte *)bytes, size)
                           : l->ser3(r->inst, saved, bytes, size);
            if (s == 0)
                s = !l->v3 ? l->deser2(r->inst, (const fmi2Byte *)bytes, size, &restored)
                           : l->deser3(r->inst, bytes, size, &restored);
            free(bytes);
            if (done(r, l->v3 ? "fmi3(De)SerializeFMUState" : "fmi2(De)SerializeFMUstate", s,
                     l0, e0) != 0)
                return -1;
        }
        if (items(r, 1, k) != 0 || step(r, k * c->h) != 0 || items(r, 2, k) != 0) return -1;
    }
    /* back to the middle from the deserialized copy: the same steps again */
    if (!l->v3) CALL("fmi2SetFMUstate", l->sets2(r->inst, restored));
    else CALL("fmi3SetFMUState", l->sets3(r->inst, restored));
    for (int k = mid; k < c->steps; k++)
        if (items(r, 1, k) != 0 || step(r, k * c->h) != 0 || items(r, 2, k) != 0) return -1;
    if (!l->v3) {
        CALL("fmi2FreeFMUstate", l->frees2(r->inst, &saved));
        CALL("fmi2FreeFMUstate", l->frees2(r->inst, &restored));
        CALL("fmi2Terminate", l->term2(r->inst));
        CALL("fmi2Reset", l->reset2(r->inst));
    } else {
        CALL("fmi3FreeFMUState", l->frees3(r->inst, &saved));
        CALL("fmi3FreeFMUState", l->frees3(r->inst, &restored));
        CALL("fmi3Terminate", l->term3(r->inst));
        CALL("fmi3Reset", l->reset3(r->inst));
    }
    if (init_and_start(r, 0) != 0 || step(r, 0.0) != 0 || items(r, 2, 0) != 0) return -1;
    /* an FMU state the host never frees: it goes with the instance */
    if (!l->v3) CALL("fmi2GetFMUstate", l->gets2(r->inst, &saved));
    else CALL("fmi3GetFMUState", l->gets3(r->inst, &saved));
    return 0;
}

static void release(Run *r) {
    if (!r->inst) return;
    if (!r->l->v3) r->l->free2(r->inst);
    else r->l->free3(r->inst);
    r->inst = NULL;
}

/* one whole life: 0, or -1 when a call was not OK (r->failed_*) */
static int run_once(Run *r, const Lib *l, const Config *c, const char *resources,
                    const char *name, Trace *tr) {
    memset(r, 0, sizeof *r);
    r->l = l;
    r->c = c;
    r->tr = tr;
    int rc = instantiate(r, resources, name);
    if (rc == 0) rc = life(r);
    release(r);
    return rc;
}

/* ------------------------------------------------------------------ Python's blocks */

typedef struct {
    int (*ensure)(void);
    void (*release)(int);
    long (*collect)(void);
    unsigned (*clear_cache)(void); /* the type attribute cache holds names it saw */
    long (*blocks)(void);
    int (*run)(const char *); /* PyRun_SimpleString: FMI_DRIVER_TRACEMALLOC=1 shows growth */
} Py;

static int python_blocks(Py *py, long *blocks) {
    if (!py->ensure) {
        py->ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        py->release = (void (*)(int))dlsym(RTLD_DEFAULT, "PyGILState_Release");
        py->collect = (long (*)(void))dlsym(RTLD_DEFAULT, "PyGC_Collect");
        py->clear_cache = (unsigned (*)(void))dlsym(RTLD_DEFAULT, "PyType_ClearCache");
        py->blocks = (long (*)(void))dlsym(RTLD_DEFAULT, "_Py_GetAllocatedBlocks");
        py->run = (int (*)(const char *))dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
        if (!py->release || !py->collect || !py->clear_cache || !py->blocks) py->ensure = NULL;
    }
    if (!py->ensure) return -1;
    int g = py->ensure();
    if (getenv("FMI_DRIVER_TRACEMALLOC") && py->run)
        py->run("import tracemalloc, gc, sys\n"
                "gc.collect()\n"
                "if not tracemalloc.is_tracing(): tracemalloc.start(30)\n"
                "s = tracemalloc.take_snapshot()\n"
                "p = getattr(sys, '_qc_snap', None)\n"
                "sys._qc_snap = s\n"
                "if p is not None:\n"
                "    for st in s.compare_to(p, 'traceback')[:3]:\n"
                "        print(st); print('\\n'.join(st.traceback.format()[-14:]))\n"
                "sys.stdout.flush()\n");
    py->clear_cache();
    py->collect();
    *blocks = py->blocks();
    py->release(g);
    return 0;
}

/* ------------------------------------------------------------------ modes */

static int sweep(const Lib *l, const Config *c, const char *resources, long first, long last,
                 long stride) {
    if (!l->fail_at || !l->failed || !l->live) die("the library is no -DQC_ALLOC_FAIL_TEST build");
    Py py = {0};
    long n, points = 0, leaks = 0, bad = 0;
    const char *every = getenv("FMI_DRIVER_REPEAT_EVERY");
    long repeat_every = every && atol(every) > 0 ? atol(every) : 1;
    Trace tr = {0};
    Run warm; /* a whole life first: what a process does once (imports, sys.path) is done */
    if (run_once(&warm, l, c, resources, "warm-up", &tr) != 0)
        die("warm-up: %s returned %d: %s", warm.failed_call, warm.failed_status,
            warm.failed_msg);
    for (n = first; last <= 0 || n <= last; n += stride) {
        Run r;
        int reps = (n - first) / stride % repeat_every == 0 ? 2 : 1;
        if (getenv("FMI_DRIVER_REPS")) reps = atoi(getenv("FMI_DRIVER_REPS"));
        for (int rep = 0; rep < reps; rep++) {
            long before = 0, after = 0;
            int have_py = rep >= 1 && c->python_blocks && python_blocks(&py, &before) == 0;
            tr.len = 0;
            l->fail_at(n);
            int rc = run_once(&r, l, c, resources, "sweep", &tr);
            int injected = l->failed();
            long ops = l->operations ? l->operations() : n - 1;
            l->fail_at(0);
            if (rep == 0) {
                if (rc == 0 && !injected) { /* a whole life without reaching operation n */
                    printf("sweep: %ld operations, %ld failed cleanly\n",
                           ops, points);
                    free(tr.buf);
                    return bad || leaks ? 1 : 0;
                }
                if (rc == 0) {
                    fprintf(stderr, "N=%ld: the failure was absorbed: every call returned OK\n",
                            n);
                    bad++;
                } else if (!injected) {
                    fprintf(stderr, "N=%ld: %s failed (%d) before the injected failure: %s\n", n,
                            r.failed_call, r.failed_status, r.failed_msg);
                    bad++;
                } else if (r.failed_status != 3 || r.failed_lines != 1 || r.failed_errors != 1) {
                    fprintf(stderr, "N=%ld: %s returned %d with %d log lines (%d errors), last "
                            "%s\n", n, r.failed_call, r.failed_status, r.failed_lines,
                            r.failed_errors, r.failed_msg);
                    bad++;
                } else if (getenv("FMI_DRIVER_VERBOSE")) {
                    printf("N=%ld %s: %s\n", n, r.failed_call, r.failed_msg);
                }
                points++;
            }
            if (l->live() != 0) {
                fprintf(stderr, "N=%ld: %ld blocks of the binary's allocator left after %s "
                        "failed and the instance was freed\n", n, l->live(), r.failed_call);
                leaks++;
            }
            if (have_py && python_blocks(&py, &after) == 0 && after != before) {
                fprintf(stderr, "N=%ld: Python holds %ld blocks more after %s failed (a "
                        "reference leaked?)\n", n, after - before, r.failed_call);
                leaks++;
            }
            if (bad + leaks > 20) die("too many failures");
        }
    }
    printf("sweep: operations %ld..%ld, %ld failed cleanly\n", first, last, points);
    free(tr.buf);
    return bad || leaks ? 1 : 0;
}

typedef struct {
    const Lib *l;
    const Config *c;
    const char *resources, *name;
    pthread_barrier_t *barrier;
    Trace tr;
    int rc;
    Run r;
} Job;

static void *job(void *arg) {
    Job *j = arg;
    pthread_barrier_wait(j->barrier);
    j->tr.len = 0;
    j->rc = run_once(&j->r, j->l, j->c, j->resources, j->name, &j->tr);
    return NULL;
}

/* both jobs at once (the first time, both also load the bridge at once) */
static void at_once(Job jobs[2], const Lib *l, const Config *c, const char *resources,
                    pthread_barrier_t *barrier) {
    pthread_t th[2];
    for (int i = 0; i < 2; i++) {
        jobs[i].l = l;
        jobs[i].c = c;
        jobs[i].resources = resources;
        jobs[i].name = i ? "second" : "first";
        jobs[i].barrier = barrier;
        if (pthread_create(&th[i], NULL, job, &jobs[i]) != 0) die("pthread_create");
    }
    for (int i = 0; i < 2; i++) pthread_join(th[i], NULL);
}

static int threads(const Lib *l, const Config *c, const char *resources, int rounds,
                   int alone_first) {
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, 2);
    Job jobs[2];
    memset(jobs, 0, sizeof jobs);
    Trace first[2] = {{0}}, alone = {0};
    Run r;
    if (alone_first && run_once(&r, l, c, resources, "alone", &alone) != 0)
        die("alone: %s returned %d: %s", r.failed_call, r.failed_status, r.failed_msg);
    at_once(jobs, l, c, resources, &barrier); /* before any run alone, unless alone_first */
    for (int i = 0; i < 2; i++) {
        first[i] = jobs[i].tr;
        jobs[i].tr = (Trace){0};
    }
    alone.len = 0;
    if (run_once(&r, l, c, resources, "alone", &alone) != 0)
        die("alone: %s returned %d: %s", r.failed_call, r.failed_status, r.failed_msg);
    for (int round = 0; round <= rounds; round++) {
        if (round > 0) at_once(jobs, l, c, resources, &barrier);
        for (int i = 0; i < 2; i++) {
            const Trace *t = round ? &jobs[i].tr : &first[i];
            if (jobs[i].rc != 0)
                die("round %d, thread %d: %s returned %d: %s", round, i, jobs[i].r.failed_call,
                    jobs[i].r.failed_status, jobs[i].r.failed_msg);
            if (t->len != alone.len || memcmp(t->buf, alone.buf, alone.len))
                die("round %d, thread %d: the trace differs from a run alone", round, i);
        }
    }
    pthread_barrier_destroy(&barrier);
    for (int i = 0; i < 2; i++) {
        free(jobs[i].tr.buf);
        free(first[i].buf);
    }
    printf("threads: %d rounds of two instances at once, each as alone (%zu bytes of trace)\n",
           rounds + 1, alone.len);
    free(alone.buf);
    return 0;
}

/* probes that the sanitizers of a test build are awake: one instance stepped from two threads
 * at once (what FMI forbids: ThreadSanitizer must report it), a block lost (LeakSanitizer
 * must report it whatever the suppressions say) */
typedef struct {
    Run *r;
    int n;
} Racer;

static void *race(void *arg) {
    Racer *x = arg;
    for (int k = 0; k < x->n; k++) step(x->r, 0.0);
    return NULL;
}

static int probe(const Lib *l, const Config *c, const char *resources, const char *what) {
    if (!strcmp(what, "leak")) { /* after a whole life: Python (where it is) runs */
        Trace tr = {0};
        Run r;
        if (run_once(&r, l, c, resources, "leaker", &tr) != 0)
            die("probe: %s returned %d: %s", r.failed_call, r.failed_status, r.failed_msg);
        free(tr.buf);
        char *lost = malloc(123);
        if (lost) snprintf(lost, 123, "a block the driver loses on purpose");
        lost = NULL;
        return 0;
    }
    Trace tr = {0};
    Run r;
    memset(&r, 0, sizeof r);
    r.l = l;
    r.c = c;
    r.tr = &tr;
    if (instantiate(&r, resources, "raced") != 0 || init_and_start(&r, 1) != 0)
        die("probe: %s returned %d: %s", r.failed_call, r.failed_status, r.failed_msg);
    Racer x = {&r, 200};
    pthread_t th[2];
    for (int i = 0; i < 2; i++) pthread_create(&th[i], NULL, race, &x);
    for (int i = 0; i < 2; i++) pthread_join(th[i], NULL);
    release(&r);
    free(tr.buf);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 6) die("usage: fmi_driver path|sweep|threads LIB RESOURCES 2|3 CONFIG [...]");
    Lib l;
    Config c;
    load(&l, argv[2], !strcmp(argv[4], "3"));
    read_config(&c, argv[5]);
    const char *resources = argv[3];
    int rc = 0;
    if (!strcmp(argv[1], "path")) {
        Trace tr = {0};
        Run r;
        if (run_once(&r, &l, &c, resources, "path", &tr) != 0)
            die("%s returned %d: %s", r.failed_call, r.failed_status, r.failed_msg);
        fwrite(tr.buf, 1, tr.len, stdout);
        if (l.live && l.live() != 0) die("%ld blocks of the binary's allocator left", l.live());
        free(tr.buf);
    } else if (!strcmp(argv[1], "sweep")) {
        long first = argc > 6 ? atol(argv[6]) : 1, last = argc > 7 ? atol(argv[7]) : 0;
        long stride = argc > 8 ? atol(argv[8]) : 1;
        rc = sweep(&l, &c, resources, first < 1 ? 1 : first, last, stride < 1 ? 1 : stride);
    } else if (!strcmp(argv[1], "threads")) {
        rc = threads(&l, &c, resources, argc > 6 ? atoi(argv[6]) : 3,
                     argc > 7 && !strcmp(argv[7], "alone-first"));
    } else if (!strcmp(argv[1], "probe")) {
        rc = probe(&l, &c, resources, argc > 6 ? argv[6] : "race");
    } else {
        die("unknown mode %s", argv[1]);
    }
    /* the library stays loaded: Python (where it runs) outlives it */
    return rc;
}
