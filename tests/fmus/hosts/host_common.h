/* What the portable FMI hosts (fmi2_host.c, fmi3_host.c) share: loading a library and its
 * symbols (dlopen/dlsym on POSIX, LoadLibraryExW/GetProcAddress on Windows), UTF-8 file names
 * and arguments on every platform, the resource folder as an absolute path and a file URI,
 * and the host script: its lines, its tokens and the exact text form of values.
 *
 * Values are written so that results compare bit for bit across platforms without trusting
 * any C library's float <-> text conversion: a double is "x" and the 16 hex digits of its
 * IEEE-754 bits (a float: "x" and 8 digits); a double may also be read as a decimal number.
 * Integers are decimal, Booleans 0 or 1, strings percent-encoded ("%20" for a blank, "%25"
 * for "%", "%" alone for the empty string).
 *
 * C99, no global mutable data except the error state of host_die's program.
 */
#ifndef QC_HOST_COMMON_H
#define QC_HOST_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#if defined(__GNUC__)
#define HOST_PRINTF(f, a) __attribute__((format(printf, f, a)))
#define HOST_NORETURN __attribute__((noreturn))
#else
#define HOST_PRINTF(f, a)
#define HOST_NORETURN
#endif

/* the binaries folder of this build: FMI 2.0 name, FMI 3.0 tuple, file suffix */
#if defined(_WIN32) && defined(_WIN64)
#define HOST_FMI2_PLATFORM "win64"
#define HOST_FMI3_PLATFORM "x86_64-windows"
#define HOST_LIB_SUFFIX ".dll"
#elif defined(__linux__) && defined(__x86_64__)
#define HOST_FMI2_PLATFORM "linux64"
#define HOST_FMI3_PLATFORM "x86_64-linux"
#define HOST_LIB_SUFFIX ".so"
#elif defined(__linux__) && defined(__aarch64__)
#define HOST_FMI2_PLATFORM "aarch64-linux" /* FMI 2.0 names no ARM folder: a tool's choice */
#define HOST_FMI3_PLATFORM "aarch64-linux"
#define HOST_LIB_SUFFIX ".so"
#else
#error "fmi hosts: unknown platform (win64, x86-64 Linux, aarch64 Linux)"
#endif

/* the program's name in messages, set by the host before anything else */
extern const char *host_program;

/* print "<program>: <message>" to stderr and exit with status 2 */
HOST_NORETURN void host_die(const char *fmt, ...) HOST_PRINTF(1, 2);
/* malloc / calloc that never return NULL (they die) */
void *host_malloc(size_t n);
char *host_strdup(const char *s);

/* ---- libraries */
typedef void (*HostFunction)(void);
typedef struct HostLib {
    void *handle;
    char path[4096];
} HostLib;
/* load a shared library by its UTF-8 path: 0, or -1 with the reason in err */
int host_load(HostLib *lib, const char *path, char *err, size_t errlen);
/* a symbol, or NULL */
HostFunction host_symbol(const HostLib *lib, const char *name);
/* a symbol that must exist (else host_die) */
HostFunction host_require(const HostLib *lib, const char *name);
void host_unload(HostLib *lib);

/* ---- files and paths */
/* fopen of a UTF-8 path (on Windows: _wfopen) */
FILE *host_fopen(const char *path, const char *mode);
/* the absolute form of a UTF-8 path into out (n bytes): 0, or -1 */
int host_abspath(const char *path, char *out, size_t n);
/* the platform's path separator */
char host_separator(void);
/* "file:///..." of an absolute path (backslashes become slashes, reserved bytes %XX): 0, -1 */
int host_file_uri(const char *abspath, char *out, size_t n);

/* ---- the script: a text file of lines of blank-separated tokens; '#' starts a comment line */
typedef struct HostLine {
    int lineno;
    int ntok;
    char **tok; /* into the script's own copy of the text */
} HostLine;
typedef struct HostScript {
    char *text;
    HostLine *lines;
    int nlines;
    const char *path;
} HostScript;
/* read and split a script (dies with the file name on failure) */
void host_read_script(HostScript *s, const char *path);
void host_free_script(HostScript *s);
/* die naming the script line */
HOST_NORETURN void host_script_error(const HostScript *s, const HostLine *l, const char *what);

/* ---- values; each parse returns 0, or -1 when the token is not such a value */
int host_parse_f64(const char *tok, double *v);
int host_parse_f32(const char *tok, float *v);
int host_parse_i64(const char *tok, int64_t min, int64_t max, int64_t *v);
int host_parse_u64(const char *tok, uint64_t max, uint64_t *v);
int host_parse_bool(const char *tok, int *v);
/* percent-decode a string token into a new string (NUL bytes are refused: -1) */
int host_parse_string(const char *tok, char **v);
void host_write_f64(FILE *f, double v);
void host_write_f32(FILE *f, float v);
void host_write_string(FILE *f, const char *s);

/* the program: argv in UTF-8 on every platform */
int host_main(int argc, char **argv);

#endif
