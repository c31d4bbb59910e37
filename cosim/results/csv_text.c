/* results.csv text of a block of rows, made in C off the stepping thread
 * (setup.py compiles it into the package as the plain library _qccsvtext, cosim/native.py;
 * cosim/results/csv_text.py loads it; run_folder.CsvRecorder calls it).
 *
 * The text is byte for byte what the Python formatting of run_folder.CsvRecorder gives:
 *   - column 0 (time): the caller's text (Python's repr of each time, one line each);
 *   - a Real column: "%.12g" (Python's formatting and C's printf both round correctly, the
 *     same %g rules): made from the correctly rounded 12 digits directly where they are
 *     certain (twelve_digits), else by printf; NaN always "nan", infinities "inf" / "-inf",
 *     zeros "0" / "-0", as Python writes them;
 *   - an integer held as its float64 value (FMI 2.0 Integer, Boolean): "%d" of it;
 *   - an int64 or uint64 held as its bits (FMI 3.0 Int64, Enumeration, UInt64): every digit.
 * A column whose cells are bit-equal over the block is formatted once (the text is the same).
 *
 * `parsed` gets, for every Real column, the value its text reads back as (correctly rounded,
 * as Python's float() reads it: what fmpy.util.read_csv gives for the column); for every
 * other column the cell itself.
 *
 * One call formats a block and writes it to the file descriptor (the writer thread's whole
 * work on a block, without the GIL). C99 and POSIX write(); no allocation: the caller passes
 * every buffer. */
#define _POSIX_C_SOURCE 200809L /* write() */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#if defined(_WIN32)
#define QC_EXPORT __declspec(dllexport)
#else
#define QC_EXPORT __attribute__((visibility("default")))
#endif
#ifndef QC_SOURCE_DIGEST
#define QC_SOURCE_DIGEST "" /* not built by setup.py or cosim/native.py: refused */
#endif

enum { K_REAL = 0, K_INT_VALUE = 1, K_INT64_BITS = 2, K_UINT64_BITS = 3 };
/* a failed write returns -(QC_WRITE_ERROR + errno) */
#define QC_WRITE_ERROR 1000
/* the longest field: "-9223372036854775808", "18446744073709551615", "-1.23456789012e-308" */
#define FIELD 32

static uint64_t bits_of(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

/* 10^0 .. 10^22: every one exact in a double */
static const double POW10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                 1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* The 12 significant digits of a (> 0) rounded correctly, as N (10^11 <= N < 10^12) and the
 * decimal exponent X of N's first digit (a ~ N 10^(X-11)), without printf: a 10^k (k = 11 - X,
 * 0 <= k <= 22, so 10^k is exact) is hi + lo exactly (fma), rounded to the nearest integer;
 * 0 when the rounding is not certain (the exact fraction within 2^-10 of one half: printf
 * decides those) or a is outside 1e-11 .. 1e12. */
static int twelve_digits(double a, int64_t *n_out, int *x_out) {
    /* the binary exponent times log10(2): the decimal exponent or one below it */
    int x = (int)floor((double)((int)((bits_of(a) >> 52) & 0x7ff) - 1023) * 0.30102999566398120);
    for (int tries = 0; tries < 3; ++tries) {
        int k = 11 - x;
        if (k < 0 || k > 22)
            return 0;
        double hi = a * POW10[k];
        double lo = fma(a, POW10[k], -hi); /* a 10^k = hi + lo exactly */
        double n0 = nearbyint(hi);
        double frac = (hi - n0) + lo;
        if (fabs(fabs(frac) - 0.5) < 0x1p-10)
            return 0;
        double n = fabs(frac) > 0.5 ? n0 + (frac > 0 ? 1.0 : -1.0) : n0;
        if (n < 1e11) {
            ++x; /* a 10^k below 10^11: the exponent was one too low */
            continue;
        }
        if (n > 1e12) {
            --x;
            continue;
        }
        if (n == 1e12) { /* rounded up to the next power of ten */
            n = 1e11;
            ++x;
        }
        *n_out = (int64_t)n;
        *x_out = x;
        return 1;
    }
    return 0;
}

/* "%.12g" of N 10^(X-11) (N from twelve_digits) into f, C's (and Python's) rules: fixed
 * notation for -4 <= X < 12, else d.ddd e+XX; trailing zeros and a bare point removed */
static int format_twelve(int negative, int64_t n, int x, char *f) {
    char d[12];
    int len = 12, pos = 0;
    for (int i = 11; i >= 0; --i) {
        d[i] = (char)('0' + n % 10);
        n /= 10;
    }
    while (len > 1 && d[len - 1] == '0')
        --len;
    if (negative)
        f[pos++] = '-';
    if (x >= -4 && x < 12) {
        if (x >= 0) {
            for (int i = 0; i <= x; ++i)
                f[pos++] = i < len ? d[i] : '0';
            if (len > x + 1) {
                f[pos++] = '.';
                for (int i = x + 1; i < len; ++i)
                    f[pos++] = d[i];
            }
        } else {
            f[pos++] = '0';
            f[pos++] = '.';
            for (int i = 0; i < -x - 1; ++i)
                f[pos++] = '0';
            for (int i = 0; i < len; ++i)
                f[pos++] = d[i];
        }
    } else {
        int e = x < 0 ? -x : x;
        f[pos++] = d[0];
        if (len > 1) {
            f[pos++] = '.';
            for (int i = 1; i < len; ++i)
                f[pos++] = d[i];
        }
        f[pos++] = 'e';
        f[pos++] = x < 0 ? '-' : '+';
        if (e >= 100)
            f[pos++] = (char)('0' + e / 100);
        f[pos++] = (char)('0' + e / 10 % 10);
        f[pos++] = (char)('0' + e % 10);
    }
    f[pos] = '\0';
    return pos;
}

/* A Real cell's text into f and, into *back, what the text reads back as (strtod's correctly
 * rounded value; from the digits directly when N and 10^|X-11| are exact doubles, so that one
 * multiplication or division rounds once: the same value) */
static int real_field(double v, char *f, double *back) {
    int64_t n;
    int x;
    if (v == 0.0) {
        *back = v;
        if (signbit(v)) {
            memcpy(f, "-0", 3);
            return 2;
        }
        memcpy(f, "0", 2);
        return 1;
    }
    if (isfinite(v) && twelve_digits(fabs(v), &n, &x)) {
        int len = format_twelve(v < 0, n, x, f);
        double m = (double)n;
        int e = x - 11;
        double a = e >= 0 ? m * POW10[e] : m / POW10[-e];
        *back = v < 0 ? -a : a;
        return len;
    }
    if (isnan(v)) {
        memcpy(f, "nan", 4);
        *back = NAN;
        return 3;
    }
    if (isinf(v)) {
        *back = v;
        if (v > 0) {
            memcpy(f, "inf", 4);
            return 3;
        }
        memcpy(f, "-inf", 5);
        return 4;
    }
    int len = snprintf(f, FIELD, "%.12g", v);
    if (len < 0 || len >= FIELD)
        return -1;
    *back = strtod(f, NULL);
    return len;
}

/* one cell's text into f (FIELD bytes), its length; *back: what the text reads back as (a
 * Real's, see real_field; the other kinds' cells are kept as they are) */
static int field(double x, int kind, char *f, double *back) {
    int n;
    *back = x;
    if (kind == K_REAL)
        return real_field(x, f, back);
    if (kind == K_INT_VALUE) {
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

QC_EXPORT int qc_csv_text_version(void) { return 2; }

/* SHA-256 of the sources this library was built from (cosim/native.py: source_digest) */
QC_EXPORT const char *qc_csv_text_source_digest(void) { return QC_SOURCE_DIGEST; }

/* Write n bytes to the file descriptor fd (short writes and EINTR retried): 0, or -errno. */
static long write_all(int fd, const char *buf, long n) {
    while (n > 0) {
        ssize_t w = write(fd, buf, (size_t)n);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return -(long)errno;
        }
        buf += w;
        n -= (long)w;
    }
    return 0;
}

/* block: rows x cols float64 cells, row-major (column 0 is time); kinds[cols] (kinds[0] is
 * not read); times: rows lines of text, each ended by '\n'; out: cap bytes; parsed: rows x
 * cols, or NULL; constant, cache, cache_len, cache_back: scratch of cols entries (cache:
 * cols * FIELD bytes); fd: the text is written there too when fd >= 0.
 * Returns the bytes of text, -1 when out would overflow, -2 when a time line is missing, or
 * -(QC_WRITE_ERROR + errno) when writing failed. */
QC_EXPORT long qc_csv_text(const double *block, long rows, long cols, const int *kinds,
                           const char *times, long times_len, char *out, long cap,
                           double *parsed, unsigned char *constant, char *cache,
                           int *cache_len, double *cache_back, int fd) {
    long pos = 0, tpos = 0;
    double scratch;
    if (rows <= 0 || cols <= 0)
        return 0;
    for (long j = 1; j < cols; ++j) {
        uint64_t b0 = bits_of(block[j]);
        unsigned char c = 1;
        for (long i = 1; i < rows && c; ++i)
            c = bits_of(block[i * cols + j]) == b0;
        constant[j] = c;
        if (c) { /* formatted once */
            int n = field(block[j], kinds[j], cache + j * FIELD, cache_back + j);
            if (n < 0)
                return -1;
            cache_len[j] = n;
        }
    }
    for (long i = 0; i < rows; ++i) {
        const double *row = block + i * cols;
        double *prow = parsed ? parsed + i * cols : NULL;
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
        if (prow)
            prow[0] = row[0];
        for (long j = 1; j < cols; ++j) {
            char *f = out + pos + 1;
            int n;
            out[pos] = ',';
            if (constant[j]) {
                n = cache_len[j];
                memcpy(f, cache + j * FIELD, (size_t)n);
                if (prow)
                    prow[j] = cache_back[j];
            } else {
                n = field(row[j], kinds[j], f, prow ? prow + j : &scratch);
                if (n < 0)
                    return -1;
            }
            pos += 1 + n;
        }
        out[pos++] = '\n';
    }
    if (fd >= 0) {
        long w = write_all(fd, out, pos);
        if (w < 0)
            return -QC_WRITE_ERROR + w;
    }
    return pos;
}
