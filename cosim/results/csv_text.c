/* results.csv text of a block of rows, made in C off the stepping thread
 * (cosim/results/csv_text.py builds and loads it; run_folder.CsvRecorder calls it).
 *
 * The text is byte for byte what the Python formatting of run_folder.CsvRecorder gives:
 *   - column 0 (time): the caller's text (Python's repr of each time, one line each);
 *   - a Real column: "%.12g" (glibc's printf and Python's formatting both round correctly,
 *     the same %g rules), NaN always "nan" and infinities "inf" / "-inf" as Python writes them;
 *   - an integer held as its float64 value (FMI 2.0 Integer, Boolean): "%d" of it;
 *   - an int64 or uint64 held as its bits (FMI 3.0 Int64, Enumeration, UInt64): every digit.
 * A column whose cells are bit-equal over the block is formatted once (the text is the same).
 *
 * `parsed` gets, for every Real column, the value its text reads back as (strtod rounds
 * correctly, as Python's float() does: what fmpy.util.read_csv gives for the column); for
 * every other column the cell itself.
 *
 * C99, no allocation: the caller passes every buffer. Returns the bytes written, or -1 when
 * `out` would overflow, -2 when a time line is missing. */
#include <inttypes.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#define QC_EXPORT __declspec(dllexport)
#else
#define QC_EXPORT __attribute__((visibility("default")))
#endif

enum { K_REAL = 0, K_INT_VALUE = 1, K_INT64_BITS = 2, K_UINT64_BITS = 3 };
/* the longest field: "-9223372036854775808", "18446744073709551615", "-1.23456789012e-308" */
#define FIELD 32

static uint64_t bits_of(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

/* one cell's text into f (FIELD bytes); its length */
static int field(double x, int kind, char *f) {
    int n;
    if (kind == K_REAL) {
        if (isnan(x)) {
            memcpy(f, "nan", 4);
            return 3;
        }
        if (isinf(x)) {
            if (x > 0) {
                memcpy(f, "inf", 4);
                return 3;
            }
            memcpy(f, "-inf", 5);
            return 4;
        }
        n = snprintf(f, FIELD, "%.12g", x);
    } else if (kind == K_INT_VALUE) {
        n = snprintf(f, FIELD, "%lld", (long long)x);
    } else if (kind == K_INT64_BITS) {
        int64_t v;
        memcpy(&v, &x, sizeof v);
        n = snprintf(f, FIELD, "%" PRId64, v);
    } else {
        uint64_t v;
        memcpy(&v, &x, sizeof v);
        n = snprintf(f, FIELD, "%" PRIu64, v);
    }
    return (n < 0 || n >= FIELD) ? -1 : n;
}

QC_EXPORT int qc_csv_text_version(void) { return 1; }

/* block: rows x cols float64 cells, row-major (column 0 is time); kinds[cols] (kinds[0] is
 * not read); times: rows lines of text, each ended by '\n'; out: cap bytes; parsed: rows x
 * cols; constant: cols flags; cache: cols * FIELD bytes; cache_len: cols ints (scratch). */
QC_EXPORT long qc_csv_text(const double *block, long rows, long cols, const int *kinds,
                           const char *times, long times_len, char *out, long cap,
                           double *parsed, unsigned char *constant, char *cache,
                           int *cache_len) {
    long pos = 0, tpos = 0;
    if (rows <= 0 || cols <= 0)
        return 0;
    for (long j = 1; j < cols; ++j) {
        uint64_t b0 = bits_of(block[j]);
        unsigned char c = 1;
        for (long i = 1; i < rows && c; ++i)
            c = bits_of(block[i * cols + j]) == b0;
        constant[j] = c;
        if (c) {
            int n = field(block[j], kinds[j], cache + j * FIELD);
            if (n < 0)
                return -1;
            cache_len[j] = n;
        }
    }
    for (long i = 0; i < rows; ++i) {
        const double *row = block + i * cols;
        double *prow = parsed + i * cols;
        long end = tpos;
        while (end < times_len && times[end] != '\n')
            ++end;
        if (end >= times_len)
            return -2;
        if (pos + (end - tpos) + cols * (FIELD + 1) + 1 > cap)
            return -1;
        memcpy(out + pos, times + tpos, (size_t)(end - tpos));
        pos += end - tpos;
        tpos = end + 1;
        prow[0] = row[0];
        for (long j = 1; j < cols; ++j) {
            char *f = out + pos + 1;
            int n;
            out[pos] = ',';
            if (constant[j]) {
                n = cache_len[j];
                memcpy(f, cache + j * FIELD, (size_t)n);
            } else {
                n = field(row[j], kinds[j], f);
                if (n < 0)
                    return -1;
            }
            if (kinds[j] == K_REAL) {
                if (constant[j] && i > 0) {
                    prow[j] = parsed[j];
                } else {
                    char tmp[FIELD];
                    memcpy(tmp, f, (size_t)n);
                    tmp[n] = '\0';
                    prow[j] = strtod(tmp, NULL);
                }
            } else {
                prow[j] = row[j];
            }
            pos += 1 + n;
        }
        out[pos++] = '\n';
    }
    return pos;
}
