/* Whether a string is UTF-8: the one check of both FMU binaries (instance names, log
 * categories and string values go into log lines and Python strings, so bytes that are not
 * UTF-8 are refused by name).
 *
 * qc_utf8_problem(s, buf, n): NULL if s (NUL-ended) is well-formed UTF-8 (RFC 3629: no
 * overlong forms, no surrogates, nothing above U+10FFFF), else buf holding why not (its first
 * bad byte and that byte's offset). Self-contained C99 (a static inline function).
 */
#ifndef QC_UTF8_H
#define QC_UTF8_H

#include <stddef.h>
#include <stdio.h>

static inline const char *qc_utf8_problem(const char *s, char *buf, size_t n) {
    static const unsigned long LEAST[5] = {0, 0, 0x80, 0x800, 0x10000};
    const unsigned char *p = (const unsigned char *)s;
    for (size_t i = 0; p[i];) {
        unsigned c = p[i];
        size_t len = c < 0x80 ? 1 : (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3
                   : (c & 0xf8) == 0xf0 ? 4 : 0;
        unsigned long cp = len == 1 ? c : len == 2 ? (c & 0x1f) : len == 3 ? (c & 0x0f) : (c & 7);
        size_t k = 1;
        for (; len && k < len && (p[i + k] & 0xc0) == 0x80; k++) cp = (cp << 6) | (p[i + k] & 0x3f);
        if (!len || k < len || cp < LEAST[len] || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) {
            snprintf(buf, n, "byte 0x%02x at offset %lu", c, (unsigned long)i);
            return buf;
        }
        i += len;
    }
    return NULL;
}

#endif
