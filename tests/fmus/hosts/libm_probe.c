/* libm_probe: the C library's mathematics functions that the project's C laws call, on
 * exact inputs, written exactly, so that the libm of each platform (glibc on x86-64 and
 * aarch64 Linux, mingw-w64's own on Windows) can be compared bit for bit.
 *
 *   libm_probe IN OUT
 *
 * IN: one pair "x y" per line (doubles in the exact forms of host_common.h).
 * OUT: one line per pair: sin(x) cos(x) atan(x) atan2(x, y) acos(c) pow(|y|, x / 4) sqrt(|x|)
 *      floor(x) fmod(x, y) hypot(x, y), with c = x clamped to [-1, 1] by fmin/fmax.
 */
#include <math.h>

#include "host_common.h"

int host_main(int argc, char **argv) {
    host_program = "libm_probe";
    if (argc != 3) host_die("usage: libm_probe IN OUT");
    HostScript s;
    host_read_script(&s, argv[1]);
    FILE *out = host_fopen(argv[2], "wb");
    if (!out) host_die("cannot write %s", argv[2]);
    for (int i = 0; i < s.nlines; i++) {
        const HostLine *l = &s.lines[i];
        double x, y;
        if (l->ntok != 2 || host_parse_f64(l->tok[0], &x) != 0 ||
            host_parse_f64(l->tok[1], &y) != 0)
            host_script_error(&s, l, "two doubles");
        double c = fmin(1.0, fmax(-1.0, x));
        double r[] = {sin(x), cos(x), atan(x), atan2(x, y), acos(c), pow(fabs(y), x / 4.0),
                      sqrt(fabs(x)), floor(x), fmod(x, y), hypot(x, y)};
        for (size_t k = 0; k < sizeof r / sizeof r[0]; k++) {
            if (k) fputc(' ', out);
            host_write_f64(out, r[k]);
        }
        fputc('\n', out);
    }
    if (ferror(out) || fclose(out) != 0) host_die("error writing %s", argv[2]);
    host_free_script(&s);
    return 0;
}
