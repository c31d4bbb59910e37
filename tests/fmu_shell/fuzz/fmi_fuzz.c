/* A call-sequence fuzzer of our FMU binaries (the Python-backed one, fmu_shell/binary/, and the
 * C-law shell, fmu_shell/cunit/): seeded and deterministic.
 *
 *   fmi_fuzz LIB RESOURCES 2|3 VARS SEED CALLS [SECONDS]
 *
 * It makes CALLS random FMI 2.0 or 3.0 calls on up to two instances of the MODEL.so LIB, in
 * legal and illegal orders: every function of the standard the binary exports, random value
 * references (the unit's and none of its) and counts, NULL pointers, NaN, infinities, huge
 * counts and sizes (with arrays of the true size: a host never lies about its memory),
 * strings that are not UTF-8, FMU states that are genuine, mutated, truncated, random or not
 * states at all, new instances with good and bad arguments, frees.
 *
 * Its own model of the state machine (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2, and the get
 * and set rules by causality, variability and initial: the permission table both binaries
 * use, fmu_shell/include/permissions.h, written out here again on purpose, so that a wrong
 * table shows) says of each call whether it is illegal; an illegal
 * call must return Error with exactly one log line "illegal call: ..." (a call with a NULL
 * instance: Error and nothing, there is nobody to log through), and a legal call must never
 * be called illegal. What a legal call returns is the unit's: the model follows it (Error:
 * error state, Fatal: fatal state, ...). A state restored through deserialization is only
 * "may fail" (the unit holds it to its shapes).
 *
 * stdout: "fuzz: ... digest 0x..." where the digest covers every status, every count of log
 * lines and every value read: the same seed gives the same digest with and without
 * sanitizers. Exit status 1 after any broken rule, and after any block of the binary's
 * allocator left once every instance is freed (test builds, qc_test_live). SECONDS (default
 * 120) ends a hang with SIGALRM; FMI_FUZZ_TRACE=1 prints every call before it is made.
 *
 * VARS, one item per line (value references as the FMI version numbers them):
 *   guid TOKEN
 *   categories NAME...
 *   max_step H          (steps longer than H are not made: a unit that cannot take them)
 *   step H              (the communication step of legal steps; default 0.01)
 *   format qcfs|cunit   (the FMU state image: the Python-backed binary's "QCFS" header, the
 *                        default, or the C-law shell's "QCUNITFS" image, unit.c)
 *   var VR R|I|B|S CAUSALITY VARIABILITY INITIAL COUNT NAME [direct|python|direct32] [FLAG..]
 *       (INITIAL: none, exact, approx or calculated; COUNT: FMI 3.0 array elements, else 1;
 *       where the binary sets it: at a direct address (direct32: an Integer kept in 32 bits),
 *       or through the unit's setter; FLAGs: noinf (a parameter that must be finite), posinf
 *       (a parameter that may be +inf only; without either any parameter may be infinite),
 *       choices=A,B,.. (a String that takes only these values))
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi_lib.h"

/* ------------------------------------------------------------------ randomness */

static uint64_t rng;

static uint64_t next(void) { /* splitmix64 */
    uint64_t z = (rng += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

static unsigned below(unsigned n) { return n ? (unsigned)(next() % n) : 0; }
static int chance(unsigned percent) { return below(100) < percent; }
/* a guided call (60 % of them) makes the next legal move with legal arguments, so that the
 * sequences reach deep states: BAD(p) is an odd argument's chance, never in a guided call */
static int guided;
#define BAD(percent) (!guided && chance(percent))

static double any_double(void) {
    static const double SPECIAL[] = {0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e300, DBL_MAX,
                                     DBL_MIN, 5e-324, 0.01, 1e-3};
    unsigned k = below(100);
    if (k < 25) return SPECIAL[below(sizeof SPECIAL / sizeof *SPECIAL)];
    if (k < 30) return NAN;
    if (k < 35) return chance(50) ? INFINITY : -INFINITY;
    if (k < 45) {
        uint64_t bits = next();
        double d;
        memcpy(&d, &bits, sizeof d);
        return d;
    }
    return ((double)(next() >> 11) / 9007199254740992.0 - 0.5) * 20.0;
}

static int64_t any_int64(void) {
    static const int64_t SPECIAL[] = {0, 1, -1, 2, 3, 4, 5, 6, 7, 8, INT32_MAX, INT32_MIN,
                                      (int64_t)1 << 40 | 1, INT64_MAX, INT64_MIN};
    if (chance(40)) return 0; /* most steps of a unit with a mode input do the ordinary */
    if (chance(60)) return SPECIAL[below(sizeof SPECIAL / sizeof *SPECIAL)];
    return (int64_t)next();
}

/* ------------------------------------------------------------------ the unit's variables */

enum { CA_PARAMETER, CA_CALCULATED, CA_INPUT, CA_OUTPUT, CA_LOCAL, CA_INDEPENDENT };
enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS };
enum { IN_NONE, IN_EXACT, IN_APPROX, IN_CALCULATED };

typedef struct {
    unsigned vr;
    char type; /* R I B S */
    int caus, vari, init;
    size_t count;
    int direct; /* 0 through Python, 1 at an address, 2 at an address in 32 bits */
    int inf;    /* a parameter: 2 may be +-inf, 1 +inf only, 0 finite only */
    char choices[8][32]; /* a String with choices: its values */
    int nchoices;
} Var;

#define MAX_VARS 1024
static Var vars[MAX_VARS];
static int nvars;
static unsigned max_vr; /* above every value reference of the unit */
static char guid[128];
static char categories[16][64];
static int ncategories;
static double max_step = INFINITY;
static double h_step = 0.01; /* the communication step of legal steps */
static int cunit_format;     /* FMU state images of the C-law shell */

static int code_of(const char *s, const char *const names[], int n) {
    for (int i = 0; i < n; i++)
        if (!strcmp(s, names[i])) return i;
    die("unknown code %s", s);
}

static void read_vars(const char *path) {
    static const char *const CA[] = {"parameter", "calculatedParameter", "input", "output",
                                     "local", "independent"};
    static const char *const VA[] = {"constant", "fixed", "tunable", "discrete", "continuous"};
    static const char *const IN[] = {"none", "exact", "approx", "calculated"};
    FILE *f = fopen(path, "r");
    if (!f) die("cannot read %s", path);
    char line[1024];
    while (fgets(line, sizeof line, f)) {
        char kind[32], ca[32], va[32], in[32], name[128], extra[16] = "", t;
        Var v;
        if (sscanf(line, "%31s", kind) != 1) continue;
        if (!strcmp(kind, "guid")) {
            sscanf(line, "guid %127s", guid);
        } else if (!strcmp(kind, "max_step")) {
            sscanf(line, "max_step %lf", &max_step);
        } else if (!strcmp(kind, "step")) {
            sscanf(line, "step %lf", &h_step);
        } else if (!strcmp(kind, "format")) {
            char f[16] = "";
            sscanf(line, "format %15s", f);
            if (strcmp(f, "qcfs") && strcmp(f, "cunit")) die("unknown format %s", f);
            cunit_format = !strcmp(f, "cunit");
        } else if (!strcmp(kind, "categories")) {
            char *p = line + strlen("categories");
            int used;
            while (ncategories < 16 && sscanf(p, "%63s%n", categories[ncategories], &used) == 1) {
                ncategories++;
                p += used;
            }
        } else if (!strcmp(kind, "var")) {
            if (nvars == MAX_VARS) die("too many variables");
            int used = 0;
            memset(&v, 0, sizeof v);
            if (sscanf(line, "var %u %c %31s %31s %31s %zu %127s %15s%n", &v.vr, &t, ca, va, in,
                       &v.count, name, extra, &used) < 7)
                die("bad line %s", line);
            v.inf = 2;
            char flag[300];
            int more;
            for (const char *p = used ? line + used : ""; sscanf(p, "%299s%n", flag, &more) == 1;
                 p += more) {
                if (!strcmp(flag, "noinf")) v.inf = 0;
                else if (!strcmp(flag, "posinf")) v.inf = 1;
                else if (!strncmp(flag, "choices=", 8)) {
                    for (char *c = strtok(flag + 8, ","); c && v.nchoices < 8; c = strtok(NULL, ","))
                        snprintf(v.choices[v.nchoices++], sizeof v.choices[0], "%s", c);
                } else die("unknown flag %s in %s", flag, line);
            }
            v.direct = !strcmp(extra, "python") ? 0 : !strcmp(extra, "direct32") ? 2 : 1;
            v.type = t;
            v.caus = code_of(ca, CA, 6);
            v.vari = code_of(va, VA, 5);
            v.init = code_of(in, IN, 4);
            vars[nvars++] = v;
            if (v.vr + 1 > max_vr) max_vr = v.vr + 1;
        }
    }
    fclose(f);
    if (!guid[0] || !nvars) die("%s: no guid or no variables", path);
}

/* ------------------------------------------------------------------ the model of an instance */

typedef enum {
    S_INSTANTIATED, S_CONFIG, S_INIT, S_STEP, S_FAILED, S_CANCELED, S_TERMINATED, S_ERROR,
    S_FATAL
} St; /* the binary's State codes: a deserialized state restores any but Fatal */
#define IN_STATES(st, ...) in_states(st, (const St[]){__VA_ARGS__}, \
                                     sizeof((const St[]){__VA_ARGS__}) / sizeof(St))
static int in_states(St st, const St *set, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (set[i] == st) return 1;
    return 0;
}
#define CAN_GET(st) IN_STATES(st, S_INIT, S_STEP, S_FAILED, S_CANCELED, S_TERMINATED, S_ERROR)
#define CAN_SET(st) IN_STATES(st, S_INSTANTIATED, S_INIT, S_STEP)

typedef struct {
    void *p;
    int alive;
    St st;
    int terminated;
    double time;
    int set_up;  /* the C-law shell's image holds the experiment too: set up, stop time */
    double stop;
} Snap;

typedef struct {
    int lines, illegal, errors;
    char last[512]; /* the last line, for a report */
} Log;

#define MAX_SNAPS 16
typedef struct {
    void *inst;
    Log log;
    fmi2CallbackFunctions cb;
    St st;
    double time, stop;
    int set_up, terminated;
    Snap snap[MAX_SNAPS];
    int nsnap;
} Ins;

static Ins ins[2];

typedef struct {
    unsigned char *bytes;
    size_t size;
} Blob;
#define MAX_BLOBS 6
static Blob blobs[MAX_BLOBS];
static int nblobs;

/* ------------------------------------------------------------------ the outcome of a call */

static uint64_t digest = 0xcbf29ce484222325ull;
static void mix(const void *p, size_t n) {
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++) digest = (digest ^ b[i]) * 0x100000001b3ull;
}
static void mix_int(long long v) { mix(&v, sizeof v); }

static long calls, n_illegal, n_legal, n_either, violations;
static long steps_ok, restored, deserialized; /* how deep the legal sequences went */
static const char *fn_name;
static int v3;
static Lib L;

static void record(Log *l, int status, const char *message) {
    snprintf(l->last, sizeof l->last, "%.500s", message ? message : "(NULL)");
    l->lines++;
    if (status >= 3) l->errors++;
    if (message && !strncmp(message, "illegal call: ", 14)) l->illegal++;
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

typedef enum { LEGAL, ILLEGAL, EITHER } Verdict;

static void violation(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void violation(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fuzz: call %ld (%s): ", calls, fn_name);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    violations++;
}

/* the call's status against the verdict; the model's state for an illegal or failed call */
static int judge(Ins *x, Log before, int status, Verdict v) {
    int lines = x->log.lines - before.lines, illegal = x->log.illegal - before.illegal;
    int errors = x->log.errors - before.errors;
    mix_int(status);
    mix_int(lines);
    if (status < 0 || status > 4) violation("status %d", status);
    switch (v) {
    case ILLEGAL:
        n_illegal++;
        if (status != 3 || lines != 1 || illegal != 1)
            violation("an illegal call returned %d with %d log lines (%d \"illegal call\")",
                      status, lines, illegal);
        if (x->st != S_FATAL) x->st = S_ERROR;
        return 0;
    case EITHER:
        n_either++;
        if (status != 0 && (status != 3 || lines != 1 || errors != 1))
            violation("returned %d with %d log lines (%d errors): OK, or Error with one line",
                      status, lines, errors);
        break;
    case LEGAL:
        n_legal++;
        if (illegal)
            violation("a legal call in state %d was called illegal (%s)", x->st, x->log.last);
        break;
    }
    if (status == 3 && x->st != S_FATAL) x->st = S_ERROR;
    if (status == 4) x->st = S_FATAL;
    return status;
}

static int tracing; /* FMI_FUZZ_TRACE=1: every call on stderr before it is made */
#define BEGIN(name)                                                         \
    fn_name = name;                                                         \
    calls++;                                                                \
    if (tracing) fprintf(stderr, "call %ld: %s (state %d, time %.17g)\n", calls, name, \
                         x->st, x->time);                                   \
    mix(name, strlen(name));                                                \
    Log before_ = x->log

/* ------------------------------------------------------------------ rules of values */

static int utf8_ok(const char *s) {
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned long cp;
        int more;
        if (*p < 0x80) { p++; continue; }
        if (*p >= 0xc2 && *p <= 0xdf) { cp = *p & 0x1f; more = 1; }
        else if (*p >= 0xe0 && *p <= 0xef) { cp = *p & 0x0f; more = 2; }
        else if (*p >= 0xf0 && *p <= 0xf4) { cp = *p & 0x07; more = 3; }
        else return 0;
        p++;
        for (int i = 0; i < more; i++, p++) {
            if ((*p & 0xc0) != 0x80) return 0;
            cp = cp << 6 | (*p & 0x3f);
        }
        if ((more == 2 && cp < 0x800) || (more == 3 && (cp < 0x10000 || cp > 0x10ffff))
            || (cp >= 0xd800 && cp <= 0xdfff))
            return 0;
    }
    return 1;
}

static int settable(const Var *v, St st) {
    switch (st) {
    case S_INSTANTIATED:
        return (v->vari != VA_CONSTANT && (v->init == IN_EXACT || v->init == IN_APPROX))
               || (v3 && v->caus == CA_INPUT);
#ifdef FUZZ_MUTANT /* a rule made wrong on purpose: the test that broken rules are seen */
    case S_INIT: return v->vari != VA_CONSTANT && v->init == IN_EXACT;
#else
    case S_INIT: return (v->vari != VA_CONSTANT && v->init == IN_EXACT) || v->caus == CA_INPUT;
#endif
    case S_STEP: return v->caus == CA_INPUT || (v->caus == CA_PARAMETER && v->vari == VA_TUNABLE);
    default: return 0;
    }
}

/* ------------------------------------------------------------------ values */

#define MAXV 512
static unsigned vr_buf[MAXV];
static double d_buf[MAXV];
static int i_buf[MAXV];
static int64_t l_buf[MAXV];
static fmi3Boolean b_buf[MAXV];
static const char *s_buf[MAXV];
static char s_text[MAXV][24];

static void random_string(char *out, size_t n) {
    /* the first 8 pieces are UTF-8, the others not (alone or as they end a string) */
    static const char *const PIECES[] = {"a", "b", "%", "%d", "Z", " ", "\xc3\xa9",
                                         "\xf0\x9f\x98\x80", "\xff", "\xc0\xaf",
                                         "\xed\xa0\x80", "\xe2\x82"};
    size_t len = below(5), k = 0;
    out[0] = '\0';
    for (size_t i = 0; i < len; i++) {
        const char *p = PIECES[below(guided ? 8 : sizeof PIECES / sizeof *PIECES)];
        if (k + strlen(p) + 1 > n) break;
        memcpy(out + k, p, strlen(p) + 1);
        k += strlen(p);
    }
}

/* values to set, of type t, for n scalars; 0 if one of them may not be set (the model) */
static int make_values(char t, size_t n, const Var *const *of) {
    int ok = 1;
    for (size_t i = 0; i < n; i++) {
        switch (t) {
        case 'R': {
            double d = guided || chance(70) ? ((double)below(2000) - 1000.0) / 500.0
                                            : any_double();
            d_buf[i] = d;
            if (of[i] && (isnan(d) || (isinf(d) && (of[i]->caus != CA_PARAMETER || !of[i]->inf
                                                    || (of[i]->inf == 1 && d < 0)))))
                ok = 0;
            break;
        }
        case 'I': {
            int64_t v = any_int64();
            l_buf[i] = v;
            i_buf[i] = (int)(v & 0x7fffffff) * (v < 0 ? -1 : 1);
            if (chance(50)) i_buf[i] = (int)(v % 9);
            l_buf[i] = v3 ? v : i_buf[i];
            break;
        }
        case 'B':
            i_buf[i] = chance(20) ? (int)next() : (int)below(2);
            b_buf[i] = (fmi3Boolean)(chance(20) ? next() & 0xff : below(2));
            break;
        default:
            if (BAD(5)) {
                s_buf[i] = NULL;
                if (of[i]) ok = 0;
            } else if (of[i] && of[i]->nchoices && (guided || chance(60))) {
                s_buf[i] = of[i]->choices[below((unsigned)of[i]->nchoices)];
            } else {
                random_string(s_text[i], sizeof s_text[i]);
                s_buf[i] = s_text[i];
                if (of[i] && !utf8_ok(s_text[i])) ok = 0;
                if (of[i] && of[i]->nchoices) { /* then only a choice is a value */
                    int found = 0;
                    for (int c = 0; c < of[i]->nchoices; c++)
                        found |= !strcmp(s_text[i], of[i]->choices[c]);
                    if (!found) ok = 0;
                }
            }
        }
    }
    return ok;
}

static void mix_values(char t, size_t n) {
    for (size_t i = 0; i < n; i++) switch (t) {
        case 'R': mix(&d_buf[i], sizeof d_buf[i]); break;
        case 'I': mix_int(v3 ? (long long)l_buf[i] : (long long)i_buf[i]); break;
        case 'B': mix_int(v3 ? b_buf[i] : i_buf[i]); break;
        default: mix(s_buf[i] ? s_buf[i] : "(NULL)", s_buf[i] ? strlen(s_buf[i]) : 6);
        }
}

/* ------------------------------------------------------------------ instances */

static int alive(void) { return (ins[0].inst != NULL) + (ins[1].inst != NULL); }

static void forget(Ins *x) {
    memset(x, 0, sizeof *x);
}

static void instantiate(Ins *x, const char *resources) {
    int bad = below(100);
    const char *name = "fuzzed";
    const char *token = guid;
    int wrong = 0;
    if (bad < 4) { name = ""; wrong = 1; }
    else if (bad < 8) { name = "bad\xff" "name"; wrong = 1; }
    else if (bad < 12) { token = "{not-this-build}"; wrong = 1; }
    else if (bad < 14) { token = NULL; wrong = 1; }
    forget(x);
    x->stop = INFINITY;
    Log before = x->log;
    fn_name = v3 ? "fmi3InstantiateCoSimulation" : "fmi2Instantiate";
    calls++;
    mix(fn_name, strlen(fn_name));
    if (!v3) {
        char uri[4200];
        snprintf(uri, sizeof uri, "file://%s", resources);
        x->cb.logger = logger2;
        x->cb.allocateMemory = calloc;
        x->cb.freeMemory = free;
        x->cb.componentEnvironment = &x->log;
        fmi2Type type = fmi2CoSimulation;
        if (!wrong && chance(3)) { type = fmi2ModelExchange; wrong = 1; }
        x->inst = L.i2(name, type, token, uri, &x->cb, fmi2False, (fmi2Boolean)below(2));
    } else {
        size_t nreq = 0;
        fmi3ValueReference req = 0;
        if (!wrong && chance(3)) { nreq = 1; wrong = 1; }
        x->inst = L.i3(name, token, resources, fmi3False, (fmi3Boolean)below(2), fmi3False,
                       fmi3False, nreq ? &req : NULL, nreq, &x->log, logger3, NULL);
    }
    int lines = x->log.lines - before.lines, errors = x->log.errors - before.errors;
    mix_int(x->inst != NULL);
    if (wrong) {
        n_illegal++;
        if (x->inst || lines != 1 || errors != 1)
            violation("instantiate with a wrong argument gave %s with %d lines",
                      x->inst ? "an instance" : "NULL", lines);
    } else {
        n_legal++;
        if (!x->inst)
            violation("instantiate failed with good arguments (%d lines: %s)", lines, x->log.last);
    }
    if (x->inst) {
        x->st = S_INSTANTIATED;
        x->time = 0.0;
    } else {
        forget(x);
    }
}

static void free_instance(Ins *x) {
    fn_name = "fmi?FreeInstance";
    calls++;
    if (!v3) L.free2(x->inst);
    else L.free3(x->inst);
    forget(x);
}

/* ------------------------------------------------------------------ calls */

static void c_logging(Ins *x) {
    BEGIN(v3 ? "fmi3SetDebugLogging" : "fmi2SetDebugLogging");
    const char *names[4];
    size_t n = below(4);
    int ok = x->st != S_FATAL;
    for (size_t i = 0; i < n; i++) {
        unsigned k = below(100);
        if (k < 80 && ncategories) names[i] = categories[below((unsigned)ncategories)];
        else if (k < 92) { names[i] = "logNoSuchCategory"; ok = 0; }
        else if (k < 96) { names[i] = "log\xff"; ok = 0; }
        else { names[i] = NULL; ok = 0; }
    }
    const char *const *arg = names;
    if (n && chance(5)) { arg = NULL; ok = 0; }
    int on = (int)below(2);
    int s = !v3 ? L.log2(x->inst, on, n, arg) : L.log3(x->inst, (fmi3Boolean)on, n, arg);
    judge(x, before_, s, ok ? LEGAL : ILLEGAL);
}

static double some_time(double around) {
    unsigned k = below(100);
    if (k < 60) return around;
    if (k < 70) return around + 1e-12;
    if (k < 80) return any_double();
    if (k < 90) return around + 0.5;
    return around - 0.01;
}

static void c_setup(Ins *x) {
    double start = guided || chance(70) ? 0.0 : any_double();
    int stop_def = (int)below(2), tol_def = (int)below(2);
    double stop = guided || chance(60) ? start + 10.0 : chance(50) ? start + 0.02 : any_double();
    double tol = any_double();
    int ok = x->st == S_INSTANTIATED && isfinite(start) && (!stop_def || stop >= start);
    if (!v3) {
        BEGIN("fmi2SetupExperiment");
        int s = L.setup2(x->inst, tol_def, tol, start, stop_def, stop);
        if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) >= 0 && ok) {
            x->time = start;
            x->stop = stop_def ? stop : INFINITY;
            x->set_up = 1;
        }
        return;
    }
    BEGIN("fmi3EnterInitializationMode");
    int s = L.enter3(x->inst, (fmi3Boolean)tol_def, tol, start, (fmi3Boolean)stop_def, stop);
    St was = x->st;
    judge(x, before_, s, ok ? LEGAL : ILLEGAL);
    if (ok) {
        x->time = start;
        x->stop = stop_def ? stop : INFINITY;
        x->set_up = 1;
        if (s <= 1) x->st = S_INIT;
        else if (s == 2 && was != S_FATAL) x->st = S_ERROR;
    }
}

static void c_transition(Ins *x, int which) {
    int s, ok;
    St to;
    switch (which) {
    case 0: {
        if (v3) { c_setup(x); return; }
        BEGIN("fmi2EnterInitializationMode");
        ok = x->st == S_INSTANTIATED && x->set_up;
        to = S_INIT;
        s = L.enter2(x->inst);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        break;
    }
    case 1: {
        BEGIN(v3 ? "fmi3ExitInitializationMode" : "fmi2ExitInitializationMode");
        ok = x->st == S_INIT;
        to = S_STEP;
        s = !v3 ? L.exit2(x->inst) : L.exit3(x->inst);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        break;
    }
    case 2: {
        BEGIN(v3 ? "fmi3Terminate" : "fmi2Terminate");
        ok = x->st == S_STEP || x->st == S_FAILED;
        to = S_TERMINATED;
        s = !v3 ? L.term2(x->inst) : L.term3(x->inst);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        break;
    }
    default: {
        BEGIN(v3 ? "fmi3Reset" : "fmi2Reset");
        ok = x->st != S_FATAL;
        to = S_INSTANTIATED;
        s = !v3 ? L.reset2(x->inst) : L.reset3(x->inst);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        if (ok && s <= 1) {
            x->time = 0.0;
            x->stop = INFINITY;
            x->set_up = 0;
            x->terminated = 0;
        }
        break;
    }
    }
    if (!ok) return;
    if (s <= 1) x->st = to;
    else if (s == 2 && x->st != S_FATAL) x->st = S_ERROR; /* Discard of these is Error */
}

/* value references for a get or set: FMI 2.0 scalars, FMI 3.0 variables (with nValues) */
static size_t pick_refs(size_t *nvr, const Var **of, int *refs_ok, char t, int setting, St st,
                        int *time_in) {
    size_t n = below(100) < 10 && !guided ? 0 : 1 + below(4), total = 0;
    *refs_ok = 1;
    *time_in = 0;
    if (guided) { /* only variables this call may take */
        const Var *fit[MAX_VARS];
        size_t nfit = 0;
        for (int i = 0; i < nvars; i++)
            if (vars[i].type == t && vars[i].caus != CA_INDEPENDENT
                && (!setting || settable(&vars[i], st)))
                fit[nfit++] = &vars[i];
        if (!nfit) n = 0;
        for (size_t i = 0; i < n; i++) {
            const Var *v = fit[below((unsigned)nfit)];
            if (total + v->count > MAXV) {
                n = i;
                break;
            }
            vr_buf[i] = v->vr;
            for (size_t k = 0; k < v->count; k++) of[total++] = v;
        }
        *nvr = n;
        return total;
    }
    for (size_t i = 0; i < n; i++) {
        const Var *v = NULL;
        if (chance(8)) {
            vr_buf[i] = max_vr + below(1000);
            if (chance(10)) vr_buf[i] = 0xffffffffu - below(3);
            *refs_ok = 0;
        } else {
            /* mostly a variable of this type */
            for (int tries = 0; tries < 8; tries++) {
                v = &vars[below((unsigned)nvars)];
                if (v->type == t || chance(10)) break;
            }
            vr_buf[i] = v->vr;
            if (v->caus == CA_INDEPENDENT) {
                *time_in = 1;
                if (setting || t != 'R') *refs_ok = 0;
                v = NULL;
            } else if (v->type != t || (setting && !settable(v, st))) {
                *refs_ok = 0;
            }
        }
        size_t count = v ? v->count : 1;
        if (total + count > MAXV) { /* never more values than the arrays hold */
            n = i;
            break;
        }
        for (size_t k = 0; k < count; k++) of[total++] = v;
    }
    *nvr = n;
    return total;
}

static void c_access(Ins *x, char t, int setting) {
    static const char *const NAMES2[2][4] = {
        {"fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"},
        {"fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"}};
    static const char *const NAMES3[2][4] = {
        {"fmi3GetFloat64", "fmi3GetInt64", "fmi3GetBoolean", "fmi3GetString"},
        {"fmi3SetFloat64", "fmi3SetInt64", "fmi3SetBoolean", "fmi3SetString"}};
    int ti = t == 'R' ? 0 : t == 'I' ? 1 : t == 'B' ? 2 : 3;
    BEGIN((v3 ? NAMES3 : NAMES2)[setting][ti]);
    static const Var *of[MAXV];
    size_t nvr;
    int refs_ok, time_in;
    size_t total = pick_refs(&nvr, of, &refs_ok, t, setting, x->st, &time_in);
    int values_ok = setting ? make_values(t, total, of) : 1;
    int all_direct = 1; /* then an Int64 beyond a 32-bit element's range is refused */
    for (size_t i = 0; i < total; i++)
        if (of[i] && !of[i]->direct) all_direct = 0;
    if (v3 && setting && t == 'I' && all_direct)
        for (size_t i = 0; i < total; i++)
            if (of[i] && of[i]->direct == 2 && (l_buf[i] < INT32_MIN || l_buf[i] > INT32_MAX))
                values_ok = 0;
    int ok = (setting ? CAN_SET(x->st) : CAN_GET(x->st)) && refs_ok && values_ok;
    const unsigned *vr = vr_buf;
    void *values = t == 'R' ? (void *)d_buf : t == 'S' ? (void *)s_buf
                 : v3 ? (t == 'I' ? (void *)l_buf : (void *)b_buf) : (void *)i_buf;
    size_t n_arg = v3 ? nvr : total, n_values = total;
    unsigned k = guided ? 100 : below(100);
    if (k < 3 && n_arg) { vr = NULL; ok = 0; }
    else if (k < 6 && (v3 ? n_values : n_arg)) { values = NULL; ok = 0; }
    else if (k < 8) { /* huge counts, NULL arrays */
        vr = NULL;
        values = NULL;
        n_arg = n_values = SIZE_MAX - below(4);
        ok = 0;
    } else if (v3 && k < 14) { /* a wrong count of values: refused before values is used */
        n_values = chance(50) ? total + 1 + below(3) : SIZE_MAX - below(2);
        ok = 0;
    }
    int s;
    if (!v3) {
        switch (ti) {
        case 0: s = setting ? L.setR2(x->inst, vr, n_arg, values) : L.getR2(x->inst, vr, n_arg, values); break;
        case 1: s = setting ? L.setI2(x->inst, vr, n_arg, values) : L.getI2(x->inst, vr, n_arg, values); break;
        case 2: s = setting ? L.setB2(x->inst, vr, n_arg, values) : L.getB2(x->inst, vr, n_arg, values); break;
        default: s = setting ? L.setS2(x->inst, vr, n_arg, values) : L.getS2(x->inst, vr, n_arg, values); break;
        }
    } else {
        switch (ti) {
        case 0: s = setting ? L.setR3(x->inst, vr, n_arg, values, n_values) : L.getR3(x->inst, vr, n_arg, values, n_values); break;
        case 1: s = setting ? L.setI3(x->inst, vr, n_arg, values, n_values) : L.getI3(x->inst, vr, n_arg, values, n_values); break;
        case 2: s = setting ? L.setB3(x->inst, vr, n_arg, values, n_values) : L.getB3(x->inst, vr, n_arg, values, n_values); break;
        default: s = setting ? L.setS3(x->inst, vr, n_arg, values, n_values) : L.getS3(x->inst, vr, n_arg, values, n_values); break;
        }
    }
    if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) == 0 && ok && !setting) mix_values(t, total);
}

static void c_step(Ins *x) {
    double t = guided ? x->time : some_time(x->time);
    static const double H[] = {0.01, 0.001, 0.01, 0.0, -0.01, NAN, INFINITY, 1e300, 5e-324};
    double h = guided || chance(70) ? h_step : H[below(sizeof H / sizeof *H)];
    if (h > max_step && isfinite(h)) h = h_step;
    double tol = 1e-9 * fmax(1.0, fabs(t));
    int ok = x->st == S_STEP && isfinite(t) && h > 0 && isfinite(h) && isfinite(t + h)
             && fabs(t - x->time) <= tol && t + h <= x->stop + tol;
    if (tracing) fprintf(stderr, "  t %.17g h %.17g (%s)\n", t, h, ok ? "legal" : "illegal");
    int s;
    if (!v3) {
        BEGIN("fmi2DoStep");
        s = L.step2(x->inst, t, h, (fmi2Boolean)below(2));
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
    } else {
        BEGIN("fmi3DoStep");
        fmi3Boolean ev = 7, term = 7, early = 7;
        fmi3Float64 last = -1;
        unsigned null_out = BAD(4) ? 1 + below(4) : 0; /* which output argument is NULL */
        if (null_out) ok = 0;
        s = L.step3(x->inst, t, h, (fmi3Boolean)below(2), null_out == 1 ? NULL : &ev,
                    null_out == 2 ? NULL : &term, null_out == 3 ? NULL : &early,
                    null_out == 4 ? NULL : &last);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        if (ok) {
            mix(&last, sizeof last);
            mix_int(term);
            if (ev != 0 || early != 0) violation("eventHandlingNeeded %d, earlyReturn %d", ev, early);
        }
    }
    if (!ok) return;
    if (s <= 1) {
        steps_ok++;
        x->st = S_STEP;
        x->time = t + h;
        x->terminated = 0;
    } else if (s == 2) {
        x->st = S_FAILED;
        x->time = t;
    }
}

static void c_status(Ins *x) {
    if (v3) return;
    int which = (int)below(5);
    fmi2StatusKind kind = (fmi2StatusKind)below(4);
    int in_state = IN_STATES(x->st, S_STEP, S_FAILED, S_CANCELED, S_TERMINATED);
    int null = chance(10);
    int s;
    Verdict v = in_state ? LEGAL : ILLEGAL;
    switch (which) {
    case 0: {
        BEGIN("fmi2GetStatus");
        fmi2Status out;
        s = L.getStatus2(x->inst, kind, &out);
        judge(x, before_, s, v);
        break;
    }
    case 1: {
        BEGIN("fmi2GetRealStatus");
        fmi2Real out = -1;
        if (in_state && null) v = ILLEGAL; /* a NULL value, whatever the kind */
        s = L.getRealStatus2(x->inst, kind, null ? NULL : &out);
        if (judge(x, before_, s, v) == 0 && v == LEGAL) mix(&out, sizeof out);
        break;
    }
    case 2: {
        BEGIN("fmi2GetIntegerStatus");
        fmi2Integer out;
        s = L.getIntegerStatus2(x->inst, kind, &out);
        judge(x, before_, s, v);
        break;
    }
    case 3: {
        BEGIN("fmi2GetBooleanStatus");
        fmi2Boolean out = -1;
        if (in_state && null) v = ILLEGAL;
        s = L.getBooleanStatus2(x->inst, kind, null ? NULL : &out);
        if (judge(x, before_, s, v) == 0 && v == LEGAL) mix_int(out);
        break;
    }
    default: {
        BEGIN("fmi2GetStringStatus");
        fmi2String out;
        s = L.getStringStatus2(x->inst, kind, &out);
        judge(x, before_, s, v);
        break;
    }
    }
}

/* functions this binary does not provide: illegal whatever the state */
static void c_unsupported(Ins *x) {
    int s;
    if (!v3) {
        switch (below(4)) {
        case 0: { BEGIN("fmi2CancelStep"); s = L.cancel2(x->inst); judge(x, before_, s, ILLEGAL); break; }
        case 1: {
            BEGIN("fmi2SetRealInputDerivatives");
            fmi2ValueReference vr = 0;
            fmi2Integer order = 1;
            fmi2Real value = 0;
            s = L.inder2(x->inst, &vr, 1, &order, &value);
            judge(x, before_, s, ILLEGAL);
            break;
        }
        case 2: {
            BEGIN("fmi2GetRealOutputDerivatives");
            fmi2ValueReference vr = 0;
            fmi2Integer order = 1;
            fmi2Real value = 0;
            s = L.outder2(x->inst, &vr, 1, &order, &value);
            judge(x, before_, s, ILLEGAL);
            break;
        }
        default: {
            BEGIN("fmi2GetDirectionalDerivative");
            fmi2ValueReference vr = 0;
            fmi2Real a = 1, b = 0;
            s = L.dirder2(x->inst, &vr, 1, &vr, 1, &a, &b);
            judge(x, before_, s, ILLEGAL);
            break;
        }
        }
        return;
    }
    switch (below(6)) {
    case 0: { BEGIN("fmi3EnterEventMode"); s = L.event3(x->inst); judge(x, before_, s, ILLEGAL); break; }
    case 1: { BEGIN("fmi3EnterStepMode"); s = L.stepmode3(x->inst); judge(x, before_, s, ILLEGAL); break; }
    case 2: { BEGIN("fmi3EnterConfigurationMode"); s = L.config3(x->inst); judge(x, before_, s, ILLEGAL); break; }
    case 3: {
        BEGIN("fmi3UpdateDiscreteStates");
        fmi3Boolean a, b, c, d, e;
        fmi3Float64 f;
        s = L.update3(x->inst, &a, &b, &c, &d, &e, &f);
        judge(x, before_, s, ILLEGAL);
        break;
    }
    default: { /* a type the unit has no variables of: legal with no value reference */
        BEGIN("fmi3GetFloat32/SetInt32");
        size_t n = below(3);
        fmi3ValueReference vr[2] = {0, (fmi3ValueReference)below(5)};
        fmi3Float32 f[2];
        fmi3Int32 k[2] = {1, 2};
        int get = chance(50); /* allowed where a get (a set) of any type is */
        int ok = (get ? CAN_GET(x->st) : CAN_SET(x->st)) && n == 0;
        s = get ? L.getF32(x->inst, n ? vr : NULL, n, f, n)
                : L.setI32(x->inst, chance(20) ? NULL : vr, n, k, n);
        judge(x, before_, s, ok ? LEGAL : ILLEGAL);
        break;
    }
    }
}

/* ------------------------------------------------------------------ FMU states */

static Snap *snap_of(Ins *x, void *p) {
    for (int i = 0; i < x->nsnap; i++)
        if (x->snap[i].p == p && x->snap[i].alive) return &x->snap[i];
    return NULL;
}

/* an FMU state argument: one of this instance's (alive or freed), NULL, another instance's,
 * or no state at all. A pointer that is not one of this instance's live states is never one
 * that equals a live one (the allocator may hand a freed address out again, ASan does not):
 * then a made-up one goes instead, so the outcome never depends on the allocator. */
static void *some_state(Ins *x, int *valid) {
    unsigned k = below(100);
    void *fake = (void *)(uintptr_t)(0x1000 + 16 * below(64)); /* never dereferenced */
    void *p = fake;
    Snap *s = NULL;
    if (k < 70 && x->nsnap) { /* its own, alive or freed (a freed one never equals a live one) */
        p = x->snap[below((unsigned)x->nsnap)].p;
        s = snap_of(x, p);
    } else if (k < 80) {
        p = NULL;
    } else {
        const Ins *other = &ins[x == &ins[0]];
        if (k < 90 && other->inst && other->nsnap) p = other->snap[below((unsigned)other->nsnap)].p;
        if (snap_of(x, p)) p = fake; /* the allocator gave x that address too */
    }
    *valid = s != NULL;
    return p;
}

/* a state the instance made, or made anew (its entry by position: the table evolves the same
 * way whatever addresses the allocator hands out) */
static void add_snap(Ins *x, void *p, St st, int terminated, double time, int set_up,
                     double stop) {
    Snap *s = snap_of(x, p);
    if (s) { /* overwritten in place */
        *s = (Snap){p, 1, st, terminated, time, set_up, stop};
        return;
    }
    for (int i = 0; i < x->nsnap; i++) /* an address freed and handed out again */
        if (x->snap[i].p == p) x->snap[i].p = (void *)(uintptr_t)(0x800 + 16 * i);
    if (x->nsnap == MAX_SNAPS) { /* forget the oldest freed one */
        int i = 0;
        while (i < MAX_SNAPS && x->snap[i].alive) i++;
        if (i == MAX_SNAPS) return;
        memmove(&x->snap[i], &x->snap[i + 1], (size_t)(MAX_SNAPS - 1 - i) * sizeof(Snap));
        x->nsnap--;
    }
    x->snap[x->nsnap++] = (Snap){p, 1, st, terminated, time, set_up, stop};
}

static int alive_snaps(const Ins *x) {
    int n = 0;
    for (int i = 0; i < x->nsnap; i++) n += x->snap[i].alive;
    return n;
}

static void c_get_state(Ins *x) {
    BEGIN(v3 ? "fmi3GetFMUState" : "fmi2GetFMUstate");
    int valid = 1;
    void *p = chance(40) || alive_snaps(x) >= MAX_SNAPS - 2 ? some_state(x, &valid) : NULL;
    if (p == NULL) valid = 1; /* a new one */
    int null_arg = chance(4);
    int ok = x->st != S_FATAL && valid && !null_arg;
    St st = x->st;
    int s = !v3 ? L.gets2(x->inst, null_arg ? NULL : &p) : L.gets3(x->inst, null_arg ? NULL : &p);
    if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) == 0 && ok) {
        if (!p) violation("no FMU state returned");
        else add_snap(x, p, st, x->terminated, x->time, x->set_up, x->stop);
    }
}

static void c_set_state(Ins *x) {
    BEGIN(v3 ? "fmi3SetFMUState" : "fmi2SetFMUstate");
    int valid;
    void *p = some_state(x, &valid);
    int ok = x->st != S_FATAL && valid;
    Snap *sn = snap_of(x, p);
    int s = !v3 ? L.sets2(x->inst, p) : L.sets3(x->inst, p);
    if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) <= 1 && ok && sn) {
        restored++;
        x->st = sn->st;
        x->terminated = sn->terminated;
        x->time = sn->time;
        if (cunit_format) { /* the shell restores the experiment as well */
            x->set_up = sn->set_up;
            x->stop = sn->stop;
        }
    }
}

static void c_free_state(Ins *x) {
    BEGIN(v3 ? "fmi3FreeFMUState" : "fmi2FreeFMUstate");
    int valid;
    void *p = some_state(x, &valid);
    if (!p) valid = 1;
    int null_arg = chance(4);
    int ok = x->st != S_FATAL && valid && !null_arg;
    Snap *sn = snap_of(x, p);
    int s = !v3 ? L.frees2(x->inst, null_arg ? NULL : &p) : L.frees3(x->inst, null_arg ? NULL : &p);
    if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) == 0 && ok) {
        if (sn) sn->alive = 0;
        if (p) violation("the freed FMU state pointer was not set to NULL");
    }
}

static void keep_blob(const unsigned char *b, size_t n) {
    if (nblobs == MAX_BLOBS) {
        free(blobs[0].bytes);
        memmove(blobs, blobs + 1, (MAX_BLOBS - 1) * sizeof *blobs);
        nblobs--;
    }
    unsigned char *copy = malloc(n ? n : 1);
    if (!copy) die("out of memory");
    memcpy(copy, b, n);
    blobs[nblobs++] = (Blob){copy, n};
}

static void c_serialize(Ins *x) {
    int valid;
    void *p = some_state(x, &valid);
    size_t size = 0;
    {
        BEGIN(v3 ? "fmi3SerializedFMUStateSize" : "fmi2SerializedFMUstateSize");
        int null_size = chance(4);
        int ok = x->st != S_FATAL && valid && !null_size;
        int s = !v3 ? L.size2(x->inst, p, null_size ? NULL : &size)
                    : L.size3(x->inst, p, null_size ? NULL : &size);
        if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) != 0 || !ok) return;
        mix_int((long long)size);
    }
    BEGIN(v3 ? "fmi3SerializeFMUState" : "fmi2SerializeFMUstate");
    unsigned char *buf = malloc(size + 1);
    if (!buf) die("out of memory");
    size_t given = size;
    int ok = x->st != S_FATAL;
    unsigned k = below(100);
    if (k < 10 && size) { given = size - 1 - below((unsigned)size); ok = 0; }
    else if (k < 20) given = SIZE_MAX - below(8); /* more room said than there is: never used */
    int null_data = chance(4);
    if (null_data) ok = 0;
    int s = !v3 ? L.ser2(x->inst, p, null_data ? NULL : (fmi2Byte *)buf, given)
                : L.ser3(x->inst, p, null_data ? NULL : buf, given);
    if (judge(x, before_, s, ok ? LEGAL : ILLEGAL) == 0 && ok) {
        mix(buf, size);
        keep_blob(buf, size);
    }
    free(buf);
}

/* what the binary checks of a serialized state before its unit sees it (instance.c) */
#define HEADER 96
static int header_ok(const unsigned char *b, size_t n, int *state, int *terminated,
                     double *time) {
    if (n < HEADER || memcmp(b, "QCFS", 4) != 0) return 0;
    uint32_t version;
    int32_t st, term;
    uint64_t payload;
    char g[64];
    memcpy(&version, b + 4, 4);
    memcpy(g, b + 8, 64);
    g[63] = '\0';
    memcpy(&st, b + 72, 4);
    memcpy(&term, b + 76, 4);
    memcpy(time, b + 80, 8);
    memcpy(&payload, b + 88, 8);
    if (version != 2 || strcmp(g, guid) != 0 || payload != n - HEADER) return 0;
    /* the states the binary restores into: FMI 2.0 has no Configuration Mode, FMI 3.0 no
     * stepCanceled, neither restores Fatal */
    if (st < 0 || st > 7 || (!v3 && st == 1) || (v3 && st == 5)) return 0;
    if ((term != 0 && term != 1) || !isfinite(*time)) return 0;
    *state = st;
    *terminated = term;
    return 1;
}

/* the C-law shell's image (fmu_shell/cunit/unit.c): magic, then at offset 176 the machine
 * state, at 180 its flags (1: terminated), at 184 the time (little-endian); every other check
 * of it is the shell's, each refusal an illegal call */
#define CUNIT_SHELL 232
static uint64_t le(const unsigned char *p, int n) {
    uint64_t x = 0;
    for (int i = n - 1; i >= 0; i--) x = x << 8 | p[i];
    return x;
}
static int cunit_header_ok(const unsigned char *b, size_t n, int *state, int *terminated,
                           double *time, int *set_up, double *stop) {
    if (n < CUNIT_SHELL || memcmp(b, "QCUNITFS", 8) != 0) return 0;
    uint64_t bits = le(b + 184, 8), stop_bits = le(b + 192, 8);
    *state = (int)le(b + 176, 4);
    *terminated = (int)(le(b + 180, 4) & 1u);
    *set_up = (le(b + 180, 4) & 4u) != 0;
    memcpy(time, &bits, sizeof *time);
    memcpy(stop, &stop_bits, sizeof *stop);
    return 1;
}

static St model_state(int binary_state) { return (St)binary_state; }

static void c_deserialize(Ins *x) {
    BEGIN(v3 ? "fmi3DeserializeFMUState" : "fmi2DeSerializeFMUstate");
    unsigned char scratch[512];
    unsigned char *data = scratch;
    size_t n, size;
    unsigned k = below(100);
    unsigned char *owned = NULL;
    if (nblobs && k < 75) {
        const Blob *b = &blobs[below((unsigned)nblobs)];
        owned = malloc(b->size + 1);
        if (!owned) die("out of memory");
        memcpy(owned, b->bytes, b->size);
        data = owned;
        n = b->size;
        if (k < 35) { /* genuine */
        } else if (k < 55) { /* a few bytes changed */
            for (unsigned i = 0, m = 1 + below(4); i < m && n; i++) {
                size_t at = chance(30) ? below(HEADER < n ? HEADER : (unsigned)n) : below((unsigned)n);
                data[at] ^= (unsigned char)(1u << below(8));
            }
        } else if (k < 70) { /* truncated */
            n = below((unsigned)n);
        } else { /* grown */
            data[n] = (unsigned char)next();
            n += 1;
        }
    } else {
        n = below(sizeof scratch);
        for (size_t i = 0; i < n; i++) scratch[i] = (unsigned char)next();
        if (n >= 8 && chance(50))
            memcpy(scratch, cunit_format ? "QCUNITFS" : "QCFS\x02\0\0\0", 8);
    }
    size = n;
    int st = 0, term = 0, set_up = x->set_up;
    double time = 0, stop = x->stop;
    int genuine_header = cunit_format ? cunit_header_ok(data, n, &st, &term, &time, &set_up, &stop)
                                      : header_ok(data, n, &st, &term, &time);
    if (chance(5) && n >= HEADER) { /* a huge size: the header's own payload never matches */
        size = SIZE_MAX - below(16);
        uint64_t payload;
        memcpy(&payload, data + 88, 8);
        if (payload == size - HEADER) size--;
        genuine_header = 0;
    }
    int valid;
    void *p = chance(80) ? NULL : some_state(x, &valid);
    if (!p) valid = 1;
    int null_data = chance(3), null_arg = chance(3);
    Verdict v = x->st != S_FATAL && valid && !null_data && !null_arg && genuine_header
                ? EITHER : ILLEGAL;
    int s = !v3 ? L.deser2(x->inst, null_data ? NULL : (const fmi2Byte *)data, size,
                           null_arg ? NULL : &p)
                : L.deser3(x->inst, null_data ? NULL : data, size, null_arg ? NULL : &p);
    if (judge(x, before_, s, v) == 0 && v == EITHER) {
        if (!p) violation("no FMU state returned");
        else add_snap(x, p, model_state(st), term, time, set_up, stop);
        deserialized++;
    }
    free(owned);
}

/* ------------------------------------------------------------------ guided moves */

static void guide(Ins *x) {
    guided = 1;
    unsigned k = below(100);
    char t = "RIBS"[below(4)];
    switch (x->st) {
    case S_INSTANTIATED:
        if (k < 30) c_access(x, t, 1);
        else if (!v3 && !x->set_up) c_setup(x);
        else c_transition(x, 0);
        break;
    case S_INIT:
        if (k < 60) c_access(x, t, (int)below(2));
        else c_transition(x, 1);
        break;
    case S_STEP:
        if (k < 55) {
            if (x->time + h_step > x->stop) c_transition(x, 2);
            else c_step(x);
        } else if (k < 75) c_access(x, t, 1);
        else if (k < 90) c_access(x, t, 0);
        else if (k < 95) c_get_state(x);
        else c_transition(x, 2);
        break;
    case S_FATAL: free_instance(x); break;
    default: c_transition(x, 3); break;
    }
    guided = 0;
}

/* ------------------------------------------------------------------ the run */

int main(int argc, char **argv) {
    if (argc < 7) die("usage: fmi_fuzz LIB RESOURCES 2|3 VARS SEED CALLS [SECONDS]");
    v3 = !strcmp(argv[3], "3");
    load(&L, argv[1], v3);
    read_vars(argv[4]);
    unsigned long long seed = strtoull(argv[5], NULL, 10);
    long ncalls = atol(argv[6]);
    alarm(argc > 7 ? (unsigned)atoi(argv[7]) : 120);
    rng = seed * 0x2545f4914f6cdd1dull + 1;
    tracing = getenv("FMI_FUZZ_TRACE") != NULL;
    const char *resources = argv[2];
    while (calls < ncalls) {
        if (!alive() || (alive() < 2 && chance(1))) {
            instantiate(&ins[ins[0].inst ? 1 : 0], resources);
            continue;
        }
        Ins *x = ins[0].inst && (!ins[1].inst || chance(70)) ? &ins[0] : &ins[1];
        if (chance(1)) { /* a NULL instance: Error, and nobody to tell */
            fn_name = "NULL instance";
            calls++;
            int s = !v3 ? L.exit2(NULL) : L.exit3(NULL);
            if (s != 3) violation("a NULL instance gave %d", s);
            continue;
        }
        if (chance(60)) {
            guide(x);
            continue;
        }
        unsigned k = below(1000);
        if (k < 5) free_instance(x);
        else if (k < 25) c_logging(x);
        else if (k < 70) c_setup(x);
        else if (k < 150) c_transition(x, (int)below(4));
        else if (k < 480) c_access(x, "RIBS"[below(4)], (int)below(2));
        else if (k < 700) c_step(x);
        else if (k < 740) c_status(x);
        else if (k < 770) c_unsupported(x);
        else if (k < 830) c_get_state(x);
        else if (k < 870) c_set_state(x);
        else if (k < 900) c_free_state(x);
        else if (k < 950) c_serialize(x);
        else c_deserialize(x);
        /* an instance in the model's error state gets back through reset most of the time */
        if ((x->st == S_ERROR || x->st == S_TERMINATED) && x->inst && chance(30))
            c_transition(x, 3);
        if (x->st == S_FATAL && x->inst && chance(20)) free_instance(x);
    }
    for (int i = 0; i < 2; i++)
        if (ins[i].inst) free_instance(&ins[i]);
    for (int i = 0; i < nblobs; i++) free(blobs[i].bytes);
    long live = L.live ? L.live() : 0;
    printf("fuzz: FMI %s seed %llu: %ld calls (%ld illegal, %ld legal, %ld may fail; %ld steps, "
           "%ld restores, %ld deserialized), %ld broken rules, %ld blocks left, digest "
           "0x%016llx\n", v3 ? "3.0" : "2.0", seed, calls, n_illegal, n_legal, n_either,
           steps_ok, restored, deserialized, violations, live, (unsigned long long)digest);
    return violations || live ? 1 : 0;
}
