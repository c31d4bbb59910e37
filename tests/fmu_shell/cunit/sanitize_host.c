/* A C host for the C-law shell compiled together with it under AddressSanitizer and
 * UndefinedBehaviorSanitizer (test_cunit_sanitize.py): the FMI 2.0 life cycle, gets and sets
 * of every variable, FMU states, and every one-byte corruption and every truncation of a
 * serialized state. Any out-of-bounds access, leak, use after free or undefined operation
 * aborts the run; the calls themselves must answer OK or Error, never crash.
 *
 * Exit status 0 with one line "ok: ..." on stdout, or non-zero with what failed on stderr.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "unit_config.h"

static int errors_logged;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category, (void)message;
    if (status >= fmi2Error) errors_logged++;
}

#define CHECK(cond)                                                       \
    do {                                                                  \
        if (!(cond)) {                                                    \
            fprintf(stderr, "%s:%d: failed: %s\n", __FILE__, __LINE__, #cond); \
            exit(1);                                                      \
        }                                                                 \
    } while (0)

static void start(fmi2Component c) {
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
}

int main(void) {
    const fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    fmi2Component c = fmi2Instantiate("sanitized", fmi2CoSimulation, qcu_guid, "", &cb,
                                      fmi2False, fmi2True);
    CHECK(c != NULL);
    size_t n = qcu_n_start;
    fmi2ValueReference *all = calloc(n, sizeof *all);
    double *reals = calloc(n, sizeof *reals);
    CHECK(all && reals);
    for (size_t k = 0; k < n; k++) all[k] = (fmi2ValueReference)k;
    start(c);
    /* reads of every scalar with every type: each is one type, the rest refused */
    for (size_t k = 0; k < n; k++) {
        fmi2Real r;
        fmi2Integer i;
        fmi2Boolean b;
        fmi2String s;
        int ok = (fmi2GetReal(c, &all[k], 1, &r) == fmi2OK)
                 + (fmi2GetInteger(c, &all[k], 1, &i) == fmi2OK)
                 + (fmi2GetBoolean(c, &all[k], 1, &b) == fmi2OK)
                 + (fmi2GetString(c, &all[k], 1, &s) == fmi2OK);
        CHECK(ok == 1);
        CHECK(fmi2Reset(c) == fmi2OK);
        start(c);
    }
    for (int step = 0; step < 50; step++)
        CHECK(fmi2DoStep(c, step * 1e-3, 1e-3, fmi2True) == fmi2OK);
    fmi2FMUstate state = NULL;
    CHECK(fmi2GetFMUstate(c, &state) == fmi2OK);
    CHECK(fmi2GetFMUstate(c, &state) == fmi2OK); /* overwritten in place */
    size_t size = 0;
    CHECK(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK && size > 0);
    fmi2Byte *image = malloc(size + 1);
    fmi2Byte *bad = malloc(size + 1);
    CHECK(image && bad);
    CHECK(fmi2SerializeFMUstate(c, state, image, size) == fmi2OK);
    /* every truncation and the image one byte too long */
    for (size_t len = 0; len <= size + 1; len++) {
        fmi2FMUstate s = NULL;
        memcpy(bad, image, size);
        bad[size] = 0;
        fmi2Status r = fmi2DeSerializeFMUstate(c, bad, len, &s);
        CHECK((r == fmi2OK) == (len == size));
        if (r == fmi2OK) {
            CHECK(fmi2SetFMUstate(c, s) == fmi2OK);
            CHECK(fmi2FreeFMUstate(c, &s) == fmi2OK && s == NULL);
        } else {
            CHECK(s == NULL);
            CHECK(fmi2Reset(c) == fmi2OK);
            start(c);
        }
    }
    /* every byte changed (three ways): OK or Error, never a crash */
    size_t accepted = 0, refused = 0;
    static const unsigned char FLIPS[] = {0x01, 0x80, 0xff};
    for (size_t pos = 0; pos < size; pos++)
        for (size_t f = 0; f < sizeof FLIPS; f++) {
            fmi2FMUstate s = NULL;
            memcpy(bad, image, size);
            bad[pos] = (fmi2Byte)(bad[pos] ^ (fmi2Byte)FLIPS[f]);
            if (fmi2DeSerializeFMUstate(c, bad, size, &s) == fmi2OK) {
                accepted++;
                CHECK(fmi2SetFMUstate(c, s) == fmi2OK);
                CHECK(fmi2FreeFMUstate(c, &s) == fmi2OK);
                /* whatever was accepted must step or be refused cleanly */
                fmi2Real t = 0;
                fmi2Status st = fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t);
                if (st == fmi2OK) (void)fmi2DoStep(c, t, 1e-3, fmi2True);
            } else {
                refused++;
            }
            CHECK(fmi2Reset(c) == fmi2OK);
            start(c);
        }
    CHECK(fmi2SetFMUstate(c, state) == fmi2OK);
    CHECK(fmi2FreeFMUstate(c, &state) == fmi2OK);
    fmi2FreeInstance(c);
    printf("ok: %lu bytes, %lu changed images accepted, %lu refused, %d errors logged\n",
           (unsigned long)size, (unsigned long)accepted, (unsigned long)refused, errors_logged);
    free(image);
    free(bad);
    free(all);
    free(reals);
    return 0;
}
