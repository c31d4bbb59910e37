/* Where this FMU is (fmu_location.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "fmu_location.h"

void fmu_binary_dir(char *out, size_t n) {
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&fmu_binary_dir, &info) && info.dli_fname) {
        snprintf(out, n, "%s", info.dli_fname);
        char *slash = strrchr(out, '/');
        if (slash) *slash = '\0';
        else snprintf(out, n, ".");
    }
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* fmuResourceLocation (a file URI) as a path; NULL location: beside binaries/linux64/ */
int resources_dir(const char *uri, char *out, size_t n) {
    if (!uri || !*uri) {
        char dir[4096];
        fmu_binary_dir(dir, sizeof dir);
        if (snprintf(out, n, "%s/../../resources", dir) >= (int)n) return -1;
        return access(out, R_OK) == 0 ? 0 : -1;
    }
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17)) p += 16;
    else if (!strncmp(p, "file:///", 8)) p += 7;
    else if (!strncmp(p, "file:/", 6)) p += 5;
    else if (strstr(p, "://")) return -1;
    size_t k = 0;
    for (; *p; p++) {
        if (k + 1 >= n) return -1; /* too long: never cut a path */
        if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            char c = (char)(16 * hexval(p[1]) + hexval(p[2]));
            if (c == '\0') return -1;
            out[k++] = c;
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = '\0';
    return 0;
}
