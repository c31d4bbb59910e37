/* fmi3_host: a plain C FMI 3.0 co-simulation host that builds for every platform we ship
 * (x86-64 and aarch64 Linux, 64-bit Windows) and writes results that compare bit for bit.
 *
 *   fmi3_host FMU_DIR SCRIPT OUT [BINARIES_FOLDER]
 *
 * Loads FMU_DIR/binaries/<folder>/<modelIdentifier><.so|.dll> (folder: x86_64-linux,
 * aarch64-linux, x86_64-windows, or BINARIES_FOLDER), instantiates one co-simulation instance
 * (resourcePath: <absolute FMU_DIR>/resources/ with the platform's separator, no event mode,
 * no early return), runs SCRIPT and writes OUT.
 *
 * SCRIPT (host_common.h: tokens and value forms). T is a type: F64 F32 I8 U8 I16 U16 I32 U32
 * I64 U64 B S; a variable is VR (a scalar) or VR:N (an array of N elements):
 *   model ID            modelIdentifier (required)
 *   token TOKEN         instantiationToken (required)
 *   instance NAME       instance name (default "host")
 *   logging 0|1         loggingOn (default 0)
 *   start T0 / stop T1 / tolerance TOL     fmi3EnterInitializationMode (0 / none / none)
 *   step H              the communication step size (required when there are rows)
 *   param T VR VALUE... set in Instantiated (one value per element)
 *   init T VR VALUE...  set in Initialization Mode
 *   input T VAR...      the input columns of the rows, in order (N columns for VR:N)
 *   output T VAR...     the outputs written at every communication point, in order
 *   row VALUE...        one step: set every input, fmi3DoStep(t0 + n H, H)
 *
 * OUT: "# t T:VR[:N] ..." then, after fmi3ExitInitializationMode and after every step, one
 * line "t value...". A step whose terminateSimulation is true writes "terminate t" and ends
 * the stepping; fmi3Discard writes "discard t" and ends it too; fmi3Error or fmi3Fatal, a
 * missing function or a malformed script exits with status 2 and one line on stderr.
 */
#include <inttypes.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "host_common.h"

enum { F64, F32, I8, U8, I16, U16, I32, U32, I64, U64, B, S, NTYPES };
static const char *const TYPE_NAMES[NTYPES] = {"F64", "F32", "I8", "U8", "I16", "U16",
                                               "I32", "U32", "I64", "U64", "B", "S"};
static const char *const FMI_NAMES[NTYPES] = {"Float64", "Float32", "Int8", "UInt8", "Int16",
                                              "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                                              "Boolean", "String"};

typedef struct {
    int type;
    fmi3ValueReference vr;
    size_t n;
} Var;

typedef struct {
    HostLib lib;
    fmi3Instance inst;
    HostFunction get[NTYPES], set[NTYPES];
} Fmu;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    fprintf(stderr, "[%s] status %d: %s\n", category ? category : "", (int)status,
            message ? message : "");
}

static const char *status_name(fmi3Status s) {
    switch (s) {
    case fmi3OK: return "fmi3OK";
    case fmi3Warning: return "fmi3Warning";
    case fmi3Discard: return "fmi3Discard";
    case fmi3Error: return "fmi3Error";
    case fmi3Fatal: return "fmi3Fatal";
    default: return "an unknown status";
    }
}

static void check(fmi3Status s, const char *call) {
    if (s != fmi3OK && s != fmi3Warning) host_die("%s returned %s", call, status_name(s));
}

static HostFunction need(const Fmu *f, const char *name) { return host_require(&f->lib, name); }

static int type_of(const char *name) {
    for (int t = 0; t < NTYPES; t++)
        if (!strcmp(name, TYPE_NAMES[t])) return t;
    return -1;
}

static Var parse_var(const HostScript *s, const HostLine *l, const char *type, const char *tok,
                     int arrays) {
    Var v;
    uint64_t x, n = 1;
    char buf[64];
    v.type = type_of(type);
    if (v.type < 0)
        host_script_error(s, l, "the type is F64 F32 I8 U8 I16 U16 I32 U32 I64 U64 B S");
    if (strlen(tok) >= sizeof buf) host_script_error(s, l, "a variable is VR or VR:N");
    strcpy(buf, tok);
    char *colon = strchr(buf, ':');
    if (colon) {
        *colon = 0;
        if (!arrays || host_parse_u64(colon + 1, 1u << 20, &n) != 0 || n == 0)
            host_script_error(s, l, "a variable is VR or VR:N with 1 <= N <= 2^20");
    }
    if (host_parse_u64(buf, 0xFFFFFFFFu, &x) != 0)
        host_script_error(s, l, "a value reference is an unsigned 32-bit integer");
    v.vr = (fmi3ValueReference)x;
    v.n = (size_t)n;
    return v;
}

static void bad(const HostScript *s, const HostLine *l, int type) {
    char what[64];
    snprintf(what, sizeof what, "not a %s value", FMI_NAMES[type]);
    host_script_error(s, l, what);
}

#define SET_INT(T, ctype, lo, hi)                                                               \
    case T: {                                                                                   \
        ctype *b = host_malloc(sizeof(ctype) * v.n);                                            \
        for (size_t i = 0; i < v.n; i++) {                                                      \
            int64_t x;                                                                          \
            if (host_parse_i64(tok[i], lo, hi, &x) != 0) bad(s, l, T);                          \
            b[i] = (ctype)x;                                                                    \
        }                                                                                       \
        st = ((fmi3Set##ctype##TYPE *)fn)(f->inst, &v.vr, 1, b, v.n);                           \
        free(b);                                                                                \
        break;                                                                                  \
    }
#define SET_UINT(T, ctype, hi)                                                                  \
    case T: {                                                                                   \
        ctype *b = host_malloc(sizeof(ctype) * v.n);                                            \
        for (size_t i = 0; i < v.n; i++) {                                                      \
            uint64_t x;                                                                         \
            if (host_parse_u64(tok[i], hi, &x) != 0) bad(s, l, T);                              \
            b[i] = (ctype)x;                                                                    \
        }                                                                                       \
        st = ((fmi3Set##ctype##TYPE *)fn)(f->inst, &v.vr, 1, b, v.n);                           \
        free(b);                                                                                \
        break;                                                                                  \
    }

/* fmi3 function types are named after the C type without its prefix: fmi3SetInt8TYPE... */
typedef fmi3Int8 Int8;
typedef fmi3UInt8 UInt8;
typedef fmi3Int16 Int16;
typedef fmi3UInt16 UInt16;
typedef fmi3Int32 Int32;
typedef fmi3UInt32 UInt32;
typedef fmi3Int64 Int64;
typedef fmi3UInt64 UInt64;

/* set one variable from its v.n tokens */
static void set_var(const Fmu *f, const HostScript *s, const HostLine *l, Var v,
                    char *const *tok) {
    HostFunction fn = f->set[v.type];
    char call[96];
    fmi3Status st = fmi3OK;
    snprintf(call, sizeof call, "fmi3Set%s (vr %u)", FMI_NAMES[v.type], (unsigned)v.vr);
    if (!fn) host_die("the FMU does not export fmi3Set%s", FMI_NAMES[v.type]);
    switch (v.type) {
    case F64: {
        fmi3Float64 *b = host_malloc(sizeof *b * v.n);
        for (size_t i = 0; i < v.n; i++)
            if (host_parse_f64(tok[i], &b[i]) != 0) bad(s, l, F64);
        st = ((fmi3SetFloat64TYPE *)fn)(f->inst, &v.vr, 1, b, v.n);
        free(b);
        break;
    }
    case F32: {
        fmi3Float32 *b = host_malloc(sizeof *b * v.n);
        for (size_t i = 0; i < v.n; i++)
            if (host_parse_f32(tok[i], &b[i]) != 0) bad(s, l, F32);
        st = ((fmi3SetFloat32TYPE *)fn)(f->inst, &v.vr, 1, b, v.n);
        free(b);
        break;
    }
    SET_INT(I8, Int8, INT8_MIN, INT8_MAX)
    SET_UINT(U8, UInt8, UINT8_MAX)
    SET_INT(I16, Int16, INT16_MIN, INT16_MAX)
    SET_UINT(U16, UInt16, UINT16_MAX)
    SET_INT(I32, Int32, INT32_MIN, INT32_MAX)
    SET_UINT(U32, UInt32, UINT32_MAX)
    SET_INT(I64, Int64, INT64_MIN, INT64_MAX)
    SET_UINT(U64, UInt64, UINT64_MAX)
    case B: {
        fmi3Boolean *b = host_malloc(sizeof *b * v.n);
        for (size_t i = 0; i < v.n; i++) {
            int x;
            if (host_parse_bool(tok[i], &x) != 0) bad(s, l, B);
            b[i] = x ? fmi3True : fmi3False;
        }
        st = ((fmi3SetBooleanTYPE *)fn)(f->inst, &v.vr, 1, b, v.n);
        free(b);
        break;
    }
    default: {
        char **b = host_malloc(sizeof *b * v.n);
        fmi3String *cb = host_malloc(sizeof *cb * v.n);
        for (size_t i = 0; i < v.n; i++) {
            if (host_parse_string(tok[i], &b[i]) != 0) bad(s, l, S);
            cb[i] = b[i];
        }
        st = ((fmi3SetStringTYPE *)fn)(f->inst, &v.vr, 1, cb, v.n);
        for (size_t i = 0; i < v.n; i++) free(b[i]);
        free(b);
        free(cb);
        break;
    }
    }
    check(st, call);
}

#define GET_NUM(T, ctype, fmt, as)                                                              \
    case T: {                                                                                   \
        ctype *b = host_malloc(sizeof(ctype) * v.n);                                            \
        check(((fmi3Get##ctype##TYPE *)fn)(f->inst, &v.vr, 1, b, v.n), call);                   \
        for (size_t i = 0; i < v.n; i++) fprintf(out, "%s" fmt, i ? " " : "", (as)b[i]);       \
        free(b);                                                                                \
        break;                                                                                  \
    }

static void write_var(const Fmu *f, FILE *out, Var v) {
    HostFunction fn = f->get[v.type];
    char call[96];
    snprintf(call, sizeof call, "fmi3Get%s (vr %u)", FMI_NAMES[v.type], (unsigned)v.vr);
    if (!fn) host_die("the FMU does not export fmi3Get%s", FMI_NAMES[v.type]);
    switch (v.type) {
    case F64: {
        fmi3Float64 *b = host_malloc(sizeof *b * v.n);
        check(((fmi3GetFloat64TYPE *)fn)(f->inst, &v.vr, 1, b, v.n), call);
        for (size_t i = 0; i < v.n; i++) {
            if (i) fputc(' ', out);
            host_write_f64(out, b[i]);
        }
        free(b);
        break;
    }
    case F32: {
        fmi3Float32 *b = host_malloc(sizeof *b * v.n);
        check(((fmi3GetFloat32TYPE *)fn)(f->inst, &v.vr, 1, b, v.n), call);
        for (size_t i = 0; i < v.n; i++) {
            if (i) fputc(' ', out);
            host_write_f32(out, b[i]);
        }
        free(b);
        break;
    }
    GET_NUM(I8, Int8, "%d", int)
    GET_NUM(U8, UInt8, "%u", unsigned)
    GET_NUM(I16, Int16, "%d", int)
    GET_NUM(U16, UInt16, "%u", unsigned)
    GET_NUM(I32, Int32, "%" PRId32, int32_t)
    GET_NUM(U32, UInt32, "%" PRIu32, uint32_t)
    GET_NUM(I64, Int64, "%" PRId64, int64_t)
    GET_NUM(U64, UInt64, "%" PRIu64, uint64_t)
    case B: {
        fmi3Boolean *b = host_malloc(sizeof *b * v.n);
        check(((fmi3GetBooleanTYPE *)fn)(f->inst, &v.vr, 1, b, v.n), call);
        for (size_t i = 0; i < v.n; i++) fprintf(out, "%s%c", i ? " " : "", b[i] ? '1' : '0');
        free(b);
        break;
    }
    default: {
        fmi3String *b = host_malloc(sizeof *b * v.n);
        check(((fmi3GetStringTYPE *)fn)(f->inst, &v.vr, 1, b, v.n), call);
        for (size_t i = 0; i < v.n; i++) {
            if (i) fputc(' ', out);
            host_write_string(out, b[i]);
        }
        free(b);
        break;
    }
    }
}

static void write_outputs(const Fmu *f, FILE *out, const Var *outs, int nout, double t) {
    host_write_f64(out, t);
    for (int i = 0; i < nout; i++) {
        fputc(' ', out);
        write_var(f, out, outs[i]);
    }
    fputc('\n', out);
    if (ferror(out)) host_die("error writing the output file");
}

/* the values of a param / init line: one per element */
static void set_line(const Fmu *f, const HostScript *s, const HostLine *l) {
    Var v = parse_var(s, l, l->tok[1], l->tok[2], 0);
    v.n = (size_t)(l->ntok - 3);
    set_var(f, s, l, v, l->tok + 3);
}

static void end_line(FILE *out, const char *why, double t) {
    fputs(why, out);
    fputc(' ', out);
    host_write_f64(out, t);
    fputc('\n', out);
}

int host_main(int argc, char **argv) {
    host_program = "fmi3_host";
    if (argc < 4 || argc > 5) host_die("usage: fmi3_host FMU_DIR SCRIPT OUT [BINARIES_FOLDER]");
    const char *folder = argc == 5 ? argv[4] : HOST_FMI3_PLATFORM;
    HostScript s;
    host_read_script(&s, argv[2]);

    const char *model = NULL, *token = NULL, *instance = "host";
    int logging = 0, stop_defined = 0, tol_defined = 0, nin = 0, nout = 0, have_step = 0;
    size_t ncolumns = 0;
    double start = 0.0, stop = 0.0, tol = 0.0, h = 0.0;
    int cap = 1; /* no more variables than tokens */
    for (int i = 0; i < s.nlines; i++) cap += s.lines[i].ntok;
    Var *ins = host_malloc(sizeof(Var) * (size_t)cap);
    Var *outs = host_malloc(sizeof(Var) * (size_t)cap);
    for (int i = 0; i < s.nlines; i++) {
        const HostLine *l = &s.lines[i];
        const char *k = l->tok[0];
        if (!strcmp(k, "model") || !strcmp(k, "token") || !strcmp(k, "instance")) {
            if (l->ntok != 2) host_script_error(&s, l, "one value");
            if (!strcmp(k, "model")) model = l->tok[1];
            else if (!strcmp(k, "token")) token = l->tok[1];
            else instance = l->tok[1];
        } else if (!strcmp(k, "logging")) {
            if (l->ntok != 2 || host_parse_bool(l->tok[1], &logging) != 0)
                host_script_error(&s, l, "logging 0 or 1");
        } else if (!strcmp(k, "start") || !strcmp(k, "stop") || !strcmp(k, "tolerance") ||
                   !strcmp(k, "step")) {
            double x;
            if (l->ntok != 2 || host_parse_f64(l->tok[1], &x) != 0)
                host_script_error(&s, l, "one Float64 value");
            if (!strcmp(k, "start")) start = x;
            else if (!strcmp(k, "stop")) stop = x, stop_defined = 1;
            else if (!strcmp(k, "tolerance")) tol = x, tol_defined = 1;
            else h = x, have_step = 1;
        } else if (!strcmp(k, "input") || !strcmp(k, "output")) {
            if (l->ntok < 3) host_script_error(&s, l, "a type and at least one variable");
            for (int j = 2; j < l->ntok; j++) {
                Var v = parse_var(&s, l, l->tok[1], l->tok[j], 1);
                if (k[0] == 'i') {
                    ins[nin++] = v;
                    ncolumns += v.n;
                } else {
                    outs[nout++] = v;
                }
            }
        } else if (!strcmp(k, "param") || !strcmp(k, "init")) {
            if (l->ntok < 4) host_script_error(&s, l, "a type, a value reference and values");
            (void)parse_var(&s, l, l->tok[1], l->tok[2], 0);
        } else if (!strcmp(k, "row")) {
            if (!have_step) host_script_error(&s, l, "the step size comes before the rows");
            if ((size_t)(l->ntok - 1) != ncolumns) host_script_error(&s, l, "one value per column");
        } else {
            host_script_error(&s, l, "unknown keyword");
        }
    }
    if (!model || !token) host_die("%s: the script names no model or token", s.path);

    char dir[4096], lib_path[8192], resources[4200];
    if (host_abspath(argv[1], dir, sizeof dir) != 0) host_die("no FMU folder %s", argv[1]);
    char sep = host_separator();
    snprintf(lib_path, sizeof lib_path, "%s%cbinaries%c%s%c%s%s", dir, sep, sep, folder, sep,
             model, HOST_LIB_SUFFIX);
    snprintf(resources, sizeof resources, "%s%cresources%c", dir, sep, sep);

    Fmu f;
    memset(&f, 0, sizeof f);
    char err[1024];
    if (host_load(&f.lib, lib_path, err, sizeof err) != 0) host_die("cannot load %s", err);
    const char *version = ((fmi3GetVersionTYPE *)need(&f, "fmi3GetVersion"))();
    if (!version || strncmp(version, "3.", 2) != 0)
        host_die("%s: fmi3GetVersion is \"%s\", not 3.x", lib_path, version ? version : "");
    for (int t = 0; t < NTYPES; t++) {
        char name[64];
        snprintf(name, sizeof name, "fmi3Get%s", FMI_NAMES[t]);
        f.get[t] = host_symbol(&f.lib, name);
        snprintf(name, sizeof name, "fmi3Set%s", FMI_NAMES[t]);
        f.set[t] = host_symbol(&f.lib, name);
    }
    fmi3DoStepTYPE *doStep = (fmi3DoStepTYPE *)need(&f, "fmi3DoStep");

    f.inst = ((fmi3InstantiateCoSimulationTYPE *)need(&f, "fmi3InstantiateCoSimulation"))(
        instance, token, resources, fmi3False, logging ? fmi3True : fmi3False, fmi3False,
        fmi3False, NULL, 0, NULL, logger, NULL);
    if (!f.inst) host_die("fmi3InstantiateCoSimulation of %s returned NULL", lib_path);

    for (int i = 0; i < s.nlines; i++)
        if (!strcmp(s.lines[i].tok[0], "param")) set_line(&f, &s, &s.lines[i]);
    check(((fmi3EnterInitializationModeTYPE *)need(&f, "fmi3EnterInitializationMode"))(
              f.inst, tol_defined ? fmi3True : fmi3False, tol, start,
              stop_defined ? fmi3True : fmi3False, stop), "fmi3EnterInitializationMode");
    for (int i = 0; i < s.nlines; i++)
        if (!strcmp(s.lines[i].tok[0], "init")) set_line(&f, &s, &s.lines[i]);
    check(((fmi3ExitInitializationModeTYPE *)need(&f, "fmi3ExitInitializationMode"))(f.inst),
          "fmi3ExitInitializationMode");

    FILE *out = host_fopen(argv[3], "wb");
    if (!out) host_die("cannot write %s", argv[3]);
    fputs("# t", out);
    for (int i = 0; i < nout; i++) {
        fprintf(out, " %s:%u", TYPE_NAMES[outs[i].type], (unsigned)outs[i].vr);
        if (outs[i].n > 1) fprintf(out, ":%lu", (unsigned long)outs[i].n);
    }
    fputc('\n', out);
    write_outputs(&f, out, outs, nout, start);
    long n = 0;
    for (int i = 0; i < s.nlines; i++) {
        const HostLine *l = &s.lines[i];
        if (strcmp(l->tok[0], "row") != 0) continue;
        char *const *tok = l->tok + 1;
        for (int j = 0; j < nin; j++) {
            set_var(&f, &s, l, ins[j], tok);
            tok += ins[j].n;
        }
        double t = start + (double)n * h;
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        fmi3Status st = doStep(f.inst, t, h, fmi3True, &event, &terminate, &early, &last);
        n++;
        if (st == fmi3Discard) {
            end_line(out, "discard", t);
            break;
        }
        check(st, "fmi3DoStep");
        if (early) host_die("fmi3DoStep returned early although earlyReturnAllowed is false");
        write_outputs(&f, out, outs, nout, start + (double)n * h);
        if (terminate) {
            end_line(out, "terminate", start + (double)n * h);
            break;
        }
    }
    if (fclose(out) != 0) host_die("error writing %s", argv[3]);
    check(((fmi3TerminateTYPE *)need(&f, "fmi3Terminate"))(f.inst), "fmi3Terminate");
    ((fmi3FreeInstanceTYPE *)need(&f, "fmi3FreeInstance"))(f.inst);
    host_unload(&f.lib);
    printf("fmi3_host: %s, %ld steps\n", model, n);
    free(ins);
    free(outs);
    host_free_script(&s);
    return 0;
}
