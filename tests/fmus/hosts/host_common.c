/* The portable pieces of the FMI hosts: see host_common.h. */
#if !defined(_WIN32)
#define _XOPEN_SOURCE 700 /* realpath, dlopen */
#endif

#include "host_common.h"

#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#include <windows.h>
#else
#include <dlfcn.h>
#endif

const char *host_program = "fmi_host";

void host_die(const char *fmt, ...) {
    va_list ap;
    fprintf(stderr, "%s: ", host_program);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    fflush(stderr);
    exit(2);
}

void *host_malloc(size_t n) {
    void *p = calloc(n ? n : 1, 1);
    if (!p) host_die("out of memory (%lu bytes)", (unsigned long)n);
    return p;
}

char *host_strdup(const char *s) {
    size_t n = strlen(s) + 1;
    char *p = host_malloc(n);
    memcpy(p, s, n);
    return p;
}

/* ---------------------------------------------------------------- UTF-8 <-> UTF-16 (Windows) */
#if defined(_WIN32)
static wchar_t *widen(const char *s) {
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, NULL, 0);
    if (n <= 0) return NULL;
    wchar_t *w = host_malloc(sizeof(wchar_t) * (size_t)n);
    if (MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, w, n) != n) {
        free(w);
        return NULL;
    }
    return w;
}

static char *narrow(const wchar_t *w) {
    int n = WideCharToMultiByte(CP_UTF8, 0, w, -1, NULL, 0, NULL, NULL);
    if (n <= 0) return NULL;
    char *s = host_malloc((size_t)n);
    if (WideCharToMultiByte(CP_UTF8, 0, w, -1, s, n, NULL, NULL) != n) {
        free(s);
        return NULL;
    }
    return s;
}

static void last_error(char *err, size_t errlen, const char *what) {
    DWORD code = GetLastError();
    char msg[512] = "";
    DWORD n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL,
                             code, 0, msg, (DWORD)sizeof msg, NULL);
    while (n > 0 && (msg[n - 1] == '\n' || msg[n - 1] == '\r' || msg[n - 1] == ' ')) msg[--n] = 0;
    snprintf(err, errlen, "%s: error %lu%s%s", what, (unsigned long)code, n ? ": " : "", msg);
}
#endif

/* ---------------------------------------------------------------- libraries */
int host_load(HostLib *lib, const char *path, char *err, size_t errlen) {
    memset(lib, 0, sizeof *lib);
    if (strlen(path) >= sizeof lib->path) {
        snprintf(err, errlen, "path too long: %s", path);
        return -1;
    }
    strcpy(lib->path, path);
#if defined(_WIN32)
    wchar_t *w = widen(path);
    if (!w) {
        snprintf(err, errlen, "not UTF-8: %s", path);
        return -1;
    }
    /* an absolute path: its folder is searched for the DLLs it depends on */
    HMODULE h = LoadLibraryExW(w, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    free(w);
    if (!h) {
        last_error(err, errlen, path);
        return -1;
    }
    lib->handle = (void *)h;
#else
    lib->handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib->handle) {
        const char *e = dlerror();
        snprintf(err, errlen, "%s", e ? e : path);
        return -1;
    }
#endif
    return 0;
}

HostFunction host_symbol(const HostLib *lib, const char *name) {
    HostFunction f = NULL;
#if defined(_WIN32)
    FARPROC p = GetProcAddress((HMODULE)lib->handle, name);
    if (p) memcpy(&f, &p, sizeof f);
#else
    void *p = dlsym(lib->handle, name);
    if (p) memcpy(&f, &p, sizeof f); /* POSIX: a function's address as void * */
#endif
    return f;
}

HostFunction host_require(const HostLib *lib, const char *name) {
    HostFunction f = host_symbol(lib, name);
    if (!f) host_die("%s does not export %s", lib->path, name);
    return f;
}

void host_unload(HostLib *lib) {
    if (!lib->handle) return;
#if defined(_WIN32)
    if (!FreeLibrary((HMODULE)lib->handle)) host_die("FreeLibrary(%s) failed", lib->path);
#else
    if (dlclose(lib->handle) != 0) host_die("dlclose(%s): %s", lib->path, dlerror());
#endif
    lib->handle = NULL;
}

/* ---------------------------------------------------------------- files and paths */
FILE *host_fopen(const char *path, const char *mode) {
#if defined(_WIN32)
    wchar_t *wp = widen(path), *wm = widen(mode);
    FILE *f = (wp && wm) ? _wfopen(wp, wm) : NULL;
    free(wp);
    free(wm);
    return f;
#else
    return fopen(path, mode);
#endif
}

char host_separator(void) {
#if defined(_WIN32)
    return '\\';
#else
    return '/';
#endif
}

int host_abspath(const char *path, char *out, size_t n) {
#if defined(_WIN32)
    wchar_t *w = widen(path);
    if (!w) return -1;
    DWORD need = GetFullPathNameW(w, 0, NULL, NULL);
    if (need == 0) {
        free(w);
        return -1;
    }
    wchar_t *full = host_malloc(sizeof(wchar_t) * need);
    DWORD got = GetFullPathNameW(w, need, full, NULL);
    free(w);
    if (got == 0 || got >= need) {
        free(full);
        return -1;
    }
    char *s = narrow(full);
    free(full);
    if (!s || strlen(s) >= n) {
        free(s);
        return -1;
    }
    strcpy(out, s);
    free(s);
    return 0;
#else
    char *r = realpath(path, NULL);
    if (!r) return -1;
    if (strlen(r) >= n) {
        free(r);
        return -1;
    }
    strcpy(out, r);
    free(r);
    return 0;
#endif
}

int host_file_uri(const char *abspath, char *out, size_t n) {
    static const char hex[] = "0123456789ABCDEF";
    size_t k = 0;
    const char *prefix = abspath[0] == '/' ? "file://" : "file:///"; /* "C:\x": file:///C:/x */
    size_t plen = strlen(prefix);
    if (plen >= n) return -1;
    memcpy(out, prefix, plen);
    k = plen;
    for (const unsigned char *p = (const unsigned char *)abspath; *p; p++) {
        unsigned char c = *p == '\\' ? '/' : *p;
        int plain = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '.' || c == '_' || c == '~' || c == '/' ||
                    (c == ':' && p == (const unsigned char *)abspath + 1);
        if (k + (plain ? 1 : 3) >= n) return -1;
        if (plain) {
            out[k++] = (char)c;
        } else {
            out[k++] = '%';
            out[k++] = hex[c >> 4];
            out[k++] = hex[c & 15];
        }
    }
    out[k] = 0;
    return 0;
}

/* ---------------------------------------------------------------- the script */
static int is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

void host_read_script(HostScript *s, const char *path) {
    memset(s, 0, sizeof *s);
    s->path = path;
    FILE *f = host_fopen(path, "rb");
    if (!f) host_die("cannot read the script %s: %s", path, strerror(errno));
    size_t cap = 1 << 16, len = 0;
    s->text = host_malloc(cap);
    for (;;) {
        if (len + 1 >= cap) {
            char *bigger = realloc(s->text, cap * 2);
            if (!bigger) host_die("out of memory reading %s", path);
            s->text = bigger;
            cap *= 2;
        }
        size_t got = fread(s->text + len, 1, cap - 1 - len, f);
        len += got;
        if (got == 0) break;
    }
    if (ferror(f)) host_die("error reading %s", path);
    if (fclose(f) != 0) host_die("error closing %s", path);
    s->text[len] = 0;
    if (strlen(s->text) != len) host_die("%s holds a NUL byte", path);

    int nlines = 1;
    for (size_t i = 0; i < len; i++) nlines += s->text[i] == '\n';
    s->lines = host_malloc(sizeof(HostLine) * (size_t)nlines);
    char *p = s->text;
    int lineno = 0;
    while (*p || lineno == 0) {
        char *end = strchr(p, '\n');
        if (end) *end = 0;
        lineno++;
        /* count the tokens, then cut them */
        int ntok = 0;
        for (char *q = p; *q;) {
            while (*q && is_blank(*q)) q++;
            if (!*q) break;
            ntok++;
            while (*q && !is_blank(*q)) q++;
        }
        char *first = p;
        while (*first && is_blank(*first)) first++;
        if (ntok > 0 && *first != '#') {
            HostLine *l = &s->lines[s->nlines++];
            l->lineno = lineno;
            l->ntok = ntok;
            l->tok = host_malloc(sizeof(char *) * (size_t)ntok);
            int t = 0;
            for (char *q = p; *q;) {
                while (*q && is_blank(*q)) *q++ = 0;
                if (!*q) break;
                l->tok[t++] = q;
                while (*q && !is_blank(*q)) q++;
            }
        }
        if (!end) break;
        p = end + 1;
    }
}

void host_free_script(HostScript *s) {
    for (int i = 0; i < s->nlines; i++) free(s->lines[i].tok);
    free(s->lines);
    free(s->text);
    memset(s, 0, sizeof *s);
}

void host_script_error(const HostScript *s, const HostLine *l, const char *what) {
    host_die("%s line %d (%s): %s", s->path, l ? l->lineno : 0, l && l->ntok ? l->tok[0] : "",
             what);
}

/* ---------------------------------------------------------------- values */
static int hex_bits(const char *tok, int digits, uint64_t *bits) {
    if (tok[0] != 'x' || (int)strlen(tok + 1) != digits) return -1;
    uint64_t b = 0;
    for (int i = 1; i <= digits; i++) {
        char c = tok[i];
        int d = (c >= '0' && c <= '9') ? c - '0'
                : (c >= 'a' && c <= 'f') ? c - 'a' + 10
                : (c >= 'A' && c <= 'F') ? c - 'A' + 10 : -1;
        if (d < 0) return -1;
        b = (b << 4) | (uint64_t)d;
    }
    *bits = b;
    return 0;
}

int host_parse_f64(const char *tok, double *v) {
    uint64_t bits;
    if (tok[0] == 'x') {
        if (hex_bits(tok, 16, &bits) != 0) return -1;
        memcpy(v, &bits, sizeof *v);
        return 0;
    }
    char *end;
    errno = 0;
    double d = strtod(tok, &end);
    if (end == tok || *end || errno == ERANGE) return -1;
    *v = d;
    return 0;
}

int host_parse_f32(const char *tok, float *v) {
    uint64_t bits;
    if (tok[0] == 'x') {
        if (hex_bits(tok, 8, &bits) != 0) return -1;
        uint32_t b = (uint32_t)bits;
        memcpy(v, &b, sizeof *v);
        return 0;
    }
    double d;
    if (host_parse_f64(tok, &d) != 0) return -1;
    *v = (float)d;
    return 0;
}

int host_parse_i64(const char *tok, int64_t min, int64_t max, int64_t *v) {
    char *end;
    errno = 0;
    long long x = strtoll(tok, &end, 10);
    if (end == tok || *end || errno == ERANGE || x < min || x > max) return -1;
    *v = (int64_t)x;
    return 0;
}

int host_parse_u64(const char *tok, uint64_t max, uint64_t *v) {
    char *end;
    if (tok[0] == '-') return -1;
    errno = 0;
    unsigned long long x = strtoull(tok, &end, 10);
    if (end == tok || *end || errno == ERANGE || x > max) return -1;
    *v = (uint64_t)x;
    return 0;
}

int host_parse_bool(const char *tok, int *v) {
    if (!strcmp(tok, "0") || !strcmp(tok, "false")) {
        *v = 0;
        return 0;
    }
    if (!strcmp(tok, "1") || !strcmp(tok, "true")) {
        *v = 1;
        return 0;
    }
    return -1;
}

static int hexval(char c) {
    return (c >= '0' && c <= '9') ? c - '0'
           : (c >= 'a' && c <= 'f') ? c - 'a' + 10
           : (c >= 'A' && c <= 'F') ? c - 'A' + 10 : -1;
}

int host_parse_string(const char *tok, char **v) {
    size_t n = strlen(tok);
    char *s = host_malloc(n + 1);
    size_t k = 0;
    if (strcmp(tok, "%") != 0) {
        for (size_t i = 0; i < n; i++) {
            if (tok[i] != '%') {
                s[k++] = tok[i];
                continue;
            }
            int hi = i + 2 < n ? hexval(tok[i + 1]) : -1;
            int lo = hi >= 0 ? hexval(tok[i + 2]) : -1;
            if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                free(s);
                return -1;
            }
            s[k++] = (char)(hi * 16 + lo);
            i += 2;
        }
    }
    s[k] = 0;
    *v = s;
    return 0;
}

void host_write_f64(FILE *f, double v) {
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    fprintf(f, "x%016" PRIx64, bits);
}

void host_write_f32(FILE *f, float v) {
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    fprintf(f, "x%08" PRIx32, bits);
}

void host_write_string(FILE *f, const char *s) {
    if (!s) {
        fputs("%00", f); /* a NULL string: not a valid value, marked apart from "" */
        return;
    }
    if (!*s) {
        fputc('%', f);
        return;
    }
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p > ' ' && *p < 127 && *p != '%')
            fputc(*p, f);
        else
            fprintf(f, "%%%02X", *p);
    }
}

/* ---------------------------------------------------------------- main in UTF-8 */
#if defined(_WIN32)
int wmain(int argc, wchar_t **wargv);
int wmain(int argc, wchar_t **wargv) {
    char **argv = host_malloc(sizeof(char *) * ((size_t)argc + 1));
    for (int i = 0; i < argc; i++) {
        argv[i] = narrow(wargv[i]);
        if (!argv[i]) host_die("argument %d is not valid UTF-16", i);
    }
    argv[argc] = NULL;
    return host_main(argc, argv);
}
#else
int main(int argc, char **argv) { return host_main(argc, argv); }
#endif
