/* fmi2_host: a plain C FMI 2.0 co-simulation host that builds for every platform we ship
 * (x86-64 and aarch64 Linux, 64-bit Windows) and writes results that compare bit for bit.
 *
 *   fmi2_host FMU_DIR SCRIPT OUT [BINARIES_FOLDER]
 *
 * Loads FMU_DIR/binaries/<folder>/<modelIdentifier><.so|.dll> (folder: linux64, win64, or
 * BINARIES_FOLDER), instantiates one co-simulation instance with the resource location
 * file:///<absolute FMU_DIR>/resources, runs SCRIPT and writes OUT.
 *
 * SCRIPT (host_common.h: tokens and value forms; T is R, I, B or S):
 *   model ID            modelIdentifier (required)
 *   guid GUID           (required)
 *   instance NAME       instance name (default "host")
 *   logging 0|1         loggingOn of fmi2Instantiate (default 0)
 *   start T0 / stop T1 / tolerance TOL     fmi2SetupExperiment (defaults 0 / none / none)
 *   step H              the communication step size (required when there are rows)
 *   param T VR VALUE    set after fmi2Instantiate (parameters, start values)
 *   init T VR VALUE     set in initialization mode
 *   input T VR...       the input columns of the rows, in order
 *   output T VR...      the outputs written at every communication point, in order
 *   row VALUE...        one communication step: set every input, fmi2DoStep(t0 + n H, H)
 *
 * OUT: "# t T:VR ..." then, after fmi2ExitInitializationMode and after every step, one line
 * "t value..." (the time and each output in the exact forms of host_common.h). A step that
 * returns fmi2Discard writes "discard t" and ends the stepping; fmi2Error or fmi2Fatal, a
 * missing function or a malformed script exits with status 2 and one line on stderr.
 */
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "host_common.h"

typedef struct {
    char type; /* R I B S */
    fmi2ValueReference vr;
} Var;

typedef struct {
    HostLib lib;
    fmi2Component c;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    const char *id;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    (void)env;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "", ap);
    va_end(ap);
    fprintf(stderr, "[%s] %s status %d: %s\n", category ? category : "", name ? name : "",
            (int)status, buf);
}

static void check(fmi2Status s, const char *call) {
    if (s == fmi2OK || s == fmi2Warning) return;
    host_die("%s returned %s", call,
             s == fmi2Discard ? "fmi2Discard" : s == fmi2Error ? "fmi2Error"
             : s == fmi2Fatal ? "fmi2Fatal" : s == fmi2Pending ? "fmi2Pending"
             : "an unknown status");
}

static HostFunction need(const Fmu *f, const char *name) { return host_require(&f->lib, name); }

static Var parse_var(const HostScript *s, const HostLine *l, const char *type, const char *vr) {
    Var v;
    uint64_t x;
    if (strlen(type) != 1 || !strchr("RIBS", type[0]))
        host_script_error(s, l, "the type is R, I, B or S");
    if (host_parse_u64(vr, 0xFFFFFFFFu, &x) != 0)
        host_script_error(s, l, "a value reference is an unsigned 32-bit integer");
    v.type = type[0];
    v.vr = (fmi2ValueReference)x;
    return v;
}

/* set one variable from its token */
static void set_var(const Fmu *f, const HostScript *s, const HostLine *l, Var v, const char *tok) {
    char call[64];
    snprintf(call, sizeof call, "fmi2Set (%c %u)", v.type, (unsigned)v.vr);
    switch (v.type) {
    case 'R': {
        double x;
        if (host_parse_f64(tok, &x) != 0) host_script_error(s, l, "not a Real value");
        check(f->setReal(f->c, &v.vr, 1, &x), call);
        break;
    }
    case 'I': {
        int64_t x;
        if (host_parse_i64(tok, INT32_MIN, INT32_MAX, &x) != 0)
            host_script_error(s, l, "not an Integer value");
        fmi2Integer i = (fmi2Integer)x;
        check(f->setInteger(f->c, &v.vr, 1, &i), call);
        break;
    }
    case 'B': {
        int x;
        if (host_parse_bool(tok, &x) != 0) host_script_error(s, l, "not a Boolean (0 or 1)");
        fmi2Boolean b = x ? fmi2True : fmi2False;
        check(f->setBoolean(f->c, &v.vr, 1, &b), call);
        break;
    }
    default: {
        char *str;
        if (host_parse_string(tok, &str) != 0) host_script_error(s, l, "not a String value");
        fmi2String cs = str;
        check(f->setString(f->c, &v.vr, 1, &cs), call);
        free(str);
        break;
    }
    }
}

static void write_outputs(const Fmu *f, FILE *out, const Var *outs, int nout, double t) {
    host_write_f64(out, t);
    for (int i = 0; i < nout; i++) {
        Var v = outs[i];
        fputc(' ', out);
        switch (v.type) {
        case 'R': {
            fmi2Real x;
            check(f->getReal(f->c, &v.vr, 1, &x), "fmi2GetReal");
            host_write_f64(out, x);
            break;
        }
        case 'I': {
            fmi2Integer x;
            check(f->getInteger(f->c, &v.vr, 1, &x), "fmi2GetInteger");
            fprintf(out, "%ld", (long)x);
            break;
        }
        case 'B': {
            fmi2Boolean x;
            check(f->getBoolean(f->c, &v.vr, 1, &x), "fmi2GetBoolean");
            fputc(x ? '1' : '0', out);
            break;
        }
        default: {
            fmi2String x = NULL;
            check(f->getString(f->c, &v.vr, 1, &x), "fmi2GetString");
            host_write_string(out, x);
            break;
        }
        }
    }
    fputc('\n', out);
    if (ferror(out)) host_die("error writing the output file");
}

int host_main(int argc, char **argv) {
    host_program = "fmi2_host";
    if (argc < 4 || argc > 5) host_die("usage: fmi2_host FMU_DIR SCRIPT OUT [BINARIES_FOLDER]");
    const char *folder = argc == 5 ? argv[4] : HOST_FMI2_PLATFORM;
    HostScript s;
    host_read_script(&s, argv[2]);

    const char *model = NULL, *guid = NULL, *instance = "host";
    int logging = 0, stop_defined = 0, tol_defined = 0, nin = 0, nout = 0, have_step = 0;
    double start = 0.0, stop = 0.0, tol = 0.0, h = 0.0;
    int cap = 1; /* no more variables than tokens */
    for (int i = 0; i < s.nlines; i++) cap += s.lines[i].ntok;
    Var *ins = host_malloc(sizeof(Var) * (size_t)cap);
    Var *outs = host_malloc(sizeof(Var) * (size_t)cap);
    for (int i = 0; i < s.nlines; i++) {
        const HostLine *l = &s.lines[i];
        const char *k = l->tok[0];
        if (!strcmp(k, "model") || !strcmp(k, "guid") || !strcmp(k, "instance")) {
            if (l->ntok != 2) host_script_error(&s, l, "one value");
            if (!strcmp(k, "model")) model = l->tok[1];
            else if (!strcmp(k, "guid")) guid = l->tok[1];
            else instance = l->tok[1];
        } else if (!strcmp(k, "logging")) {
            if (l->ntok != 2 || host_parse_bool(l->tok[1], &logging) != 0)
                host_script_error(&s, l, "logging 0 or 1");
        } else if (!strcmp(k, "start") || !strcmp(k, "stop") || !strcmp(k, "tolerance") ||
                   !strcmp(k, "step")) {
            double x;
            if (l->ntok != 2 || host_parse_f64(l->tok[1], &x) != 0)
                host_script_error(&s, l, "one Real value");
            if (!strcmp(k, "start")) start = x;
            else if (!strcmp(k, "stop")) stop = x, stop_defined = 1;
            else if (!strcmp(k, "tolerance")) tol = x, tol_defined = 1;
            else h = x, have_step = 1;
        } else if (!strcmp(k, "input") || !strcmp(k, "output")) {
            int is_in = k[0] == 'i';
            if (l->ntok < 3) host_script_error(&s, l, "a type and at least one value reference");
            for (int j = 2; j < l->ntok; j++) {
                Var v = parse_var(&s, l, l->tok[1], l->tok[j]);
                                if (is_in) ins[nin++] = v;
                else outs[nout++] = v;
            }
        } else if (!strcmp(k, "param") || !strcmp(k, "init")) {
            if (l->ntok != 4) host_script_error(&s, l, "a type, a value reference and a value");
            (void)parse_var(&s, l, l->tok[1], l->tok[2]);
        } else if (!strcmp(k, "row")) {
            if (!have_step) host_script_error(&s, l, "the step size comes before the rows");
        } else {
            host_script_error(&s, l, "unknown keyword");
        }
    }
    if (!model || !guid) host_die("%s: the script names no model or guid", s.path);

    char dir[4096], lib_path[8192], resources[4200], uri[16384];
    if (host_abspath(argv[1], dir, sizeof dir) != 0) host_die("no FMU folder %s", argv[1]);
    char sep = host_separator();
    snprintf(lib_path, sizeof lib_path, "%s%cbinaries%c%s%c%s%s", dir, sep, sep, folder, sep,
             model, HOST_LIB_SUFFIX);
    snprintf(resources, sizeof resources, "%s%cresources", dir, sep);
    if (host_file_uri(resources, uri, sizeof uri) != 0) host_die("path too long: %s", resources);

    Fmu f;
    memset(&f, 0, sizeof f);
    f.id = model;
    char err[1024];
    if (host_load(&f.lib, lib_path, err, sizeof err) != 0) host_die("cannot load %s", err);
    const char *version = ((fmi2GetVersionTYPE *)need(&f, "fmi2GetVersion"))();
    if (!version || strcmp(version, "2.0") != 0)
        host_die("%s: fmi2GetVersion is \"%s\", not \"2.0\"", lib_path, version ? version : "");
    const char *types = ((fmi2GetTypesPlatformTYPE *)need(&f, "fmi2GetTypesPlatform"))();
    if (!types || strcmp(types, "default") != 0)
        host_die("%s: fmi2GetTypesPlatform is \"%s\"", lib_path, types ? types : "");
    f.setReal = (fmi2SetRealTYPE *)need(&f, "fmi2SetReal");
    f.setInteger = (fmi2SetIntegerTYPE *)need(&f, "fmi2SetInteger");
    f.setBoolean = (fmi2SetBooleanTYPE *)need(&f, "fmi2SetBoolean");
    f.setString = (fmi2SetStringTYPE *)need(&f, "fmi2SetString");
    f.getReal = (fmi2GetRealTYPE *)need(&f, "fmi2GetReal");
    f.getInteger = (fmi2GetIntegerTYPE *)need(&f, "fmi2GetInteger");
    f.getBoolean = (fmi2GetBooleanTYPE *)need(&f, "fmi2GetBoolean");
    f.getString = (fmi2GetStringTYPE *)need(&f, "fmi2GetString");
    fmi2DoStepTYPE *doStep = (fmi2DoStepTYPE *)need(&f, "fmi2DoStep");

    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    f.c = ((fmi2InstantiateTYPE *)need(&f, "fmi2Instantiate"))(
        instance, fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
        logging ? fmi2True : fmi2False);
    if (!f.c) host_die("fmi2Instantiate of %s returned NULL", lib_path);

    for (int i = 0; i < s.nlines; i++)
        if (!strcmp(s.lines[i].tok[0], "param"))
            set_var(&f, &s, &s.lines[i], parse_var(&s, &s.lines[i], s.lines[i].tok[1],
                                                   s.lines[i].tok[2]), s.lines[i].tok[3]);
    check(((fmi2SetupExperimentTYPE *)need(&f, "fmi2SetupExperiment"))(
              f.c, tol_defined ? fmi2True : fmi2False, tol, start,
              stop_defined ? fmi2True : fmi2False, stop), "fmi2SetupExperiment");
    check(((fmi2EnterInitializationModeTYPE *)need(&f, "fmi2EnterInitializationMode"))(f.c),
          "fmi2EnterInitializationMode");
    for (int i = 0; i < s.nlines; i++)
        if (!strcmp(s.lines[i].tok[0], "init"))
            set_var(&f, &s, &s.lines[i], parse_var(&s, &s.lines[i], s.lines[i].tok[1],
                                                   s.lines[i].tok[2]), s.lines[i].tok[3]);
    check(((fmi2ExitInitializationModeTYPE *)need(&f, "fmi2ExitInitializationMode"))(f.c),
          "fmi2ExitInitializationMode");

    FILE *out = host_fopen(argv[3], "wb");
    if (!out) host_die("cannot write %s", argv[3]);
    fputs("# t", out);
    for (int i = 0; i < nout; i++) fprintf(out, " %c:%u", outs[i].type, (unsigned)outs[i].vr);
    fputc('\n', out);
    write_outputs(&f, out, outs, nout, start);
    long n = 0;
    for (int i = 0; i < s.nlines; i++) {
        const HostLine *l = &s.lines[i];
        if (strcmp(l->tok[0], "row") != 0) continue;
        if (l->ntok - 1 != nin) host_script_error(&s, l, "one value per input");
        for (int j = 0; j < nin; j++) set_var(&f, &s, l, ins[j], l->tok[j + 1]);
        double t = start + (double)n * h;
        fmi2Status st = doStep(f.c, t, h, fmi2True);
        n++;
        if (st == fmi2Discard) {
            fputs("discard ", out);
            host_write_f64(out, t);
            fputc('\n', out);
            break;
        }
        check(st, "fmi2DoStep");
        write_outputs(&f, out, outs, nout, start + (double)n * h);
    }
    if (fclose(out) != 0) host_die("error writing %s", argv[3]);
    check(((fmi2TerminateTYPE *)need(&f, "fmi2Terminate"))(f.c), "fmi2Terminate");
    ((fmi2FreeInstanceTYPE *)need(&f, "fmi2FreeInstance"))(f.c);
    host_unload(&f.lib);
    printf("fmi2_host: %s, %ld steps\n", model, n);
    free(ins);
    free(outs);
    host_free_script(&s);
    return 0;
}
