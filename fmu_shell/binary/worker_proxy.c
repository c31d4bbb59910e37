/* The proxy side of the worker process (worker_proxy.h, worker_ipc.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <limits.h>
#include <signal.h>
#include <stdarg.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fmu_location.h"
#include "qc_alloc.h"
#include "worker_ipc.h"
#include "worker_proxy.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif

#define ERROR QCI_STATUS_ERROR

/* ------------------------------------------------------------------ the worker process */

typedef struct {
    pid_t pid;
    int reaped;  /* waited for: the pid is no longer ours */
    int dead;    /* the worker is gone: every call is Error */
    char gone[WK_TEXT];
    int shm_fd, life_fd;
    WkShared *sh;
    size_t mapped;
    double timeout; /* seconds a request may take */
    pthread_mutex_t lock;
} Conn;

typedef struct {
    Conn *c;
    uint64_t token; /* the worker's reference */
} ProxyState;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void log_line(QcbLog log, void *ctx, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void log_line(QcbLog log, void *ctx, const char *fmt, ...) {
    char msg[WK_TEXT + 256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (log) log(ctx, ERROR, "logStatusError", msg);
}

/* seconds from the environment variable name (a positive number), else fallback */
static double seconds(const char *name, double fallback) {
    const char *v = getenv(name);
    if (!v || !*v) return fallback;
    char *end;
    double s = strtod(v, &end);
    return (*end == '\0' && s > 0 && isfinite(s)) ? s : fallback;
}

static void describe_end(Conn *c, int st) {
    if (WIFEXITED(st))
        snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) exited with "
                 "status %d", (int)c->pid, WEXITSTATUS(st));
    else if (WIFSIGNALED(st))
        snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) was killed by "
                 "signal %d (%s)", (int)c->pid, WTERMSIG(st), strsignal(WTERMSIG(st)));
    else
        snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) ended",
                 (int)c->pid);
}

/* 0 while the worker runs; -1 once it has ended (c->gone says how) */
static int check_alive(Conn *c) {
    if (c->reaped) return -1;
    int st;
    pid_t r = waitpid(c->pid, &st, WNOHANG);
    if (r == 0 || (r < 0 && errno == EINTR)) return 0;
    c->reaped = 1;
    if (r == c->pid) describe_end(c, st);
    else snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) is gone",
                  (int)c->pid);
    return -1;
}

static void stop_worker(Conn *c) {
    if (c->reaped || c->pid <= 0) return;
    kill(c->pid, SIGKILL);
    int st;
    while (waitpid(c->pid, &st, 0) < 0 && errno == EINTR) {}
    c->reaped = 1;
}

/* the worker's answer to the request just posted: 0, or -1 with c->gone filled (the worker
 * stopped and every later call refused) */
static int await_reply(Conn *c, QcbLog log, void *ctx, double limit) {
    double start = now();
    for (;;) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_nsec += 50 * 1000 * 1000; /* a slice: then the worker is looked at */
        if (ts.tv_nsec >= 1000000000L) {
            ts.tv_sec += 1;
            ts.tv_nsec -= 1000000000L;
        }
        if (sem_timedwait(&c->sh->to_host, &ts) == 0) {
            if (c->sh->event == WK_EVENT_DONE) return 0;
            if (c->sh->event == WK_EVENT_LOG) {
                if (log) log(ctx, c->sh->log_status, c->sh->log_category, c->sh->text);
                start = now(); /* it lives */
                if (sem_post(&c->sh->to_worker) == 0) continue;
                snprintf(c->gone, sizeof c->gone, "the exchange with the FMU's worker process "
                         "failed: %s", strerror(errno));
            } else {
                snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) answered "
                         "with event %d, which this binary does not know", (int)c->pid,
                         (int)c->sh->event);
            }
        } else if (errno == EINTR) {
            continue;
        } else if (errno != ETIMEDOUT) {
            snprintf(c->gone, sizeof c->gone, "waiting for the FMU's worker process failed: %s",
                     strerror(errno));
        } else if (check_alive(c) == 0) {
            if (now() - start <= limit) continue;
            snprintf(c->gone, sizeof c->gone, "the FMU's worker process (pid %d) did not "
                     "answer within %g s (QUADCOSIM_FMU_WORKER_%sTIMEOUT): it was stopped",
                     (int)c->pid, limit, c->sh->op == WK_OP_CREATE ? "START_" : "");
        }
        stop_worker(c);
        c->dead = 1;
        return -1;
    }
}

/* one request (its fields already written): the worker's status, or Error with a log line */
static int request(Conn *c, int op, const char *fn, QcbLog log, void *ctx, double limit) {
    if (c->dead) {
        log_line(log, ctx, "%s: %s; this instance can only be freed", fn, c->gone);
        return ERROR;
    }
    c->sh->op = op;
    c->sh->event = 0;
    snprintf(c->sh->fn, sizeof c->sh->fn, "%s", fn);
    if (sem_post(&c->sh->to_worker) != 0) {
        snprintf(c->gone, sizeof c->gone, "the exchange with the FMU's worker process failed: "
                 "%s", strerror(errno));
        stop_worker(c);
        c->dead = 1;
    } else if (await_reply(c, log, ctx, limit) == 0) {
        int s = c->sh->status;
        if (s >= QCI_STATUS_OK && s <= QCI_STATUS_FATAL) return s;
        log_line(log, ctx, "%s: the FMU's worker process answered status %d", fn, s);
        return ERROR;
    }
    log_line(log, ctx, "%s: %s", fn, c->gone);
    return ERROR;
}

/* the folder of this library (MODEL.so) */
static int binary_dir(char *out, size_t n) {
    Dl_info info;
    if (!dladdr((void *)&binary_dir, &info) || !info.dli_fname) return -1;
    char real[PATH_MAX];
    if (!realpath(info.dli_fname, real)) return -1;
    int w = snprintf(out, n, "%s", real);
    if (w < 0 || (size_t)w >= n) return -1;
    char *slash = strrchr(out, '/');
    if (!slash) return -1;
    *slash = '\0';
    return 0;
}

/* the host program's interpreter (its PT_INTERP): a worker without its executable bit runs
 * through it */
static int find_interp(struct dl_phdr_info *info, size_t size, void *out) {
    (void)size;
    for (int i = 0; i < info->dlpi_phnum; i++)
        if (info->dlpi_phdr[i].p_type == PT_INTERP) {
            snprintf(out, 4096, "%s",
                     (const char *)(uintptr_t)(info->dlpi_addr + info->dlpi_phdr[i].p_vaddr));
            return 1;
        }
    return 1; /* the first object is the program: look no further */
}

/* the variables a worker inherits from the host: nothing else of its environment */
static const char *const KEEP[] = {"LANG", "LC_ALL", "LC_NUMERIC", "TZ", "TMPDIR",
                                   "LD_LIBRARY_PATH", "OMP_NUM_THREADS",
                                   "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "ASAN_OPTIONS",
                                   "UBSAN_OPTIONS", "LSAN_OPTIONS", "QUADCOSIM_EXUDYN", NULL};
static int spawn(Conn *c, char *err, size_t errlen) {
    char dir[4096], worker[4300], interp[4096] = "";
    if (binary_dir(dir, sizeof dir) != 0) {
        snprintf(err, errlen, "cannot find the folder of " MODEL_IDENTIFIER ".so");
        return -1;
    }
    snprintf(worker, sizeof worker, "%s/%s_worker", dir, MODEL_IDENTIFIER);
    if (access(worker, R_OK) != 0) {
        snprintf(err, errlen, "%s is missing (the FMU's worker process, for a host whose "
                 "Python is not the FMU's): %s", worker, strerror(errno));
        return -1;
    }
    /* an unzipped FMU may have lost the executable bit: then through the interpreter */
    if (access(worker, X_OK) != 0) dl_iterate_phdr(find_interp, interp);
    int pipe_fds[2];
    if (pipe2(pipe_fds, O_CLOEXEC) != 0) {
        snprintf(err, errlen, "pipe: %s", strerror(errno));
        return -1;
    }
    /* away from the numbers the worker gets them as */
    int life_r = fcntl(pipe_fds[0], F_DUPFD_CLOEXEC, 10);
    int life_w = fcntl(pipe_fds[1], F_DUPFD_CLOEXEC, 10);
    int shm = fcntl(c->shm_fd, F_DUPFD_CLOEXEC, 10);
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    char ppid[32];
    snprintf(ppid, sizeof ppid, "%d", (int)getpid());
    const char *env[sizeof KEEP / sizeof *KEEP];
    char envbuf[sizeof KEEP / sizeof *KEEP][1024];
    size_t ne = 0;
    for (size_t i = 0; KEEP[i]; i++) {
        const char *v = getenv(KEEP[i]);
        int w = v ? snprintf(envbuf[ne], sizeof envbuf[ne], "%s=%s", KEEP[i], v) : -1;
        if (w > 0 && (size_t)w < sizeof envbuf[ne]) {
            env[ne] = envbuf[ne];
            ne++;
        }
    }
    env[ne] = NULL;
    char *argv[5];
    int k = 0;
    if (interp[0]) argv[k++] = interp;
    argv[k++] = worker;
    argv[k++] = "--quadcosim-fmu-worker";
    argv[k++] = ppid;
    argv[k] = NULL;
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t attr;
    sigset_t none, defaults;
    sigemptyset(&none);
    sigemptyset(&defaults);
    static const int SIGNALS[] = {SIGPIPE, SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGCHLD,
                                  SIGUSR1, SIGUSR2, SIGALRM};
    for (size_t i = 0; i < sizeof SIGNALS / sizeof *SIGNALS; i++) sigaddset(&defaults, SIGNALS[i]);
    int rc = -1, e;
    if (life_r < 0 || life_w < 0 || shm < 0) {
        snprintf(err, errlen, "fcntl: %s", strerror(errno));
        goto out;
    }
    if ((e = posix_spawn_file_actions_init(&fa)) != 0) {
        snprintf(err, errlen, "posix_spawn_file_actions_init: %s", strerror(e));
        goto out;
    }
    if ((e = posix_spawnattr_init(&attr)) != 0) {
        posix_spawn_file_actions_destroy(&fa);
        snprintf(err, errlen, "posix_spawnattr_init: %s", strerror(e));
        goto out;
    }
    /* its own process group: a terminal's ^C reaches the host, which ends the worker */
    if ((e = posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0)) == 0
        && (e = posix_spawn_file_actions_adddup2(&fa, life_r, WK_FD_LIFE)) == 0
        && (e = posix_spawn_file_actions_adddup2(&fa, shm, WK_FD_SHM)) == 0
        && (e = posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF
                                                    | POSIX_SPAWN_SETPGROUP)) == 0
        && (e = posix_spawnattr_setsigmask(&attr, &none)) == 0
        && (e = posix_spawnattr_setsigdefault(&attr, &defaults)) == 0
        && (e = posix_spawnattr_setpgroup(&attr, 0)) == 0)
        e = posix_spawn(&c->pid, argv[0], &fa, &attr, argv, (char *const *)env);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (e != 0) {
        snprintf(err, errlen, "cannot start %s: %s", worker, strerror(e));
        goto out;
    }
    c->life_fd = life_w;
    life_w = -1;
    rc = 0;
out:
    if (life_r >= 0) close(life_r);
    if (life_w >= 0) close(life_w);
    if (shm >= 0) close(shm);
    return rc;
}

static void release_conn(Conn *c) {
    stop_worker(c);
    if (c->life_fd >= 0) close(c->life_fd);
    if (c->sh) munmap(c->sh, c->mapped);
    if (c->shm_fd >= 0) close(c->shm_fd);
    pthread_mutex_destroy(&c->lock);
    qc_free(c);
}

static size_t page_round(uint64_t n) {
    long page = sysconf(_SC_PAGESIZE);
    uint64_t p = page > 0 ? (uint64_t)page : 4096u;
    return (size_t)((n + p - 1) / p * p);
}

/* the segment at `size` bytes, mapped anew here: 0, or -1 with err */
static int map_segment(Conn *c, size_t size, char *err, size_t errlen) {
    if (ftruncate(c->shm_fd, (off_t)size) != 0) {
        snprintf(err, errlen, "shared memory of %zu bytes: %s", size, strerror(errno));
        return -1;
    }
    void *p = mmap(NULL, size, PROT_READ | PROT_WRITE, MAP_SHARED, c->shm_fd, 0);
    if (p == MAP_FAILED) {
        snprintf(err, errlen, "mapping %zu bytes of shared memory: %s", size, strerror(errno));
        return -1;
    }
    if (c->sh) munmap(c->sh, c->mapped);
    c->sh = p;
    c->mapped = size;
    c->sh->size = size;
    return 0;
}

static int open_segment(Conn *c, char *err, size_t errlen) {
    static unsigned counter;
    char name[96];
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    snprintf(name, sizeof name, "/quadcosim-%d-%u-%lx", (int)getpid(),
             __atomic_add_fetch(&counter, 1, __ATOMIC_RELAXED), (unsigned long)ts.tv_nsec);
    c->shm_fd = shm_open(name, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (c->shm_fd < 0) {
        snprintf(err, errlen, "shm_open %s: %s", name, strerror(errno));
        return -1;
    }
    if (shm_unlink(name) != 0) { /* only the two processes' descriptors keep it */
        snprintf(err, errlen, "shm_unlink %s: %s", name, strerror(errno));
        return -1;
    }
    if (map_segment(c, page_round(sizeof(WkShared)), err, errlen) != 0) return -1;
    c->sh->magic = WK_MAGIC;
    c->sh->version = WK_VERSION;
    if (sem_init(&c->sh->to_worker, 1, 0) != 0 || sem_init(&c->sh->to_host, 1, 0) != 0) {
        snprintf(err, errlen, "sem_init: %s", strerror(errno));
        return -1;
    }
    return 0;
}

static void release_tables(QcbTables *t) { qcb_tables_free(t, qc_free); }

/* a block of count NUL-ended strings (bytes long) copied, and its index: 0, or -1 */
static int unpack_block(const unsigned char *p, uint64_t bytes, uint64_t count, char **block,
                        char ***items) {
    *block = qc_memdup(p, bytes ? (size_t)bytes : 1);
    *items = qc_calloc(count ? (size_t)count : 1, sizeof(char *));
    if (!*block || !*items) return -1;
    size_t k = 0;
    for (uint64_t i = 0; i < bytes && k <= count; i++)
        if (i == 0 || (*block)[i - 1] == '\0') {
            if (k == count) return -1;
            (*items)[k++] = *block + i;
        }
    return k == count && (bytes == 0 || (*block)[bytes - 1] == '\0') ? 0 : -1;
}

/* WK_OP_TABLES' blob into t, each directly addressed scalar pointed at its mirror slot */
static int read_tables(Conn *c, QcbTables *t) {
    const unsigned char *p = (const unsigned char *)c->sh + c->sh->data_at;
    WkTableHead h;
    memcpy(&h, p, sizeof h);
    memset(t, 0, sizeof *t);
    uint64_t need = WK_ALIGN8(sizeof h) + WK_ALIGN8(h.n * sizeof(QciScalar))
                    + WK_ALIGN8(h.name_bytes) + WK_ALIGN8(h.category_bytes)
                    + WK_ALIGN8(h.ngroup * sizeof(QciGroup));
    if (h.n > c->sh->mirror_n || h.ngroup > h.n || need > c->sh->data_size) return -1;
    p += WK_ALIGN8(sizeof h);
    t->n = (size_t)h.n;
    t->ngroup = (size_t)h.ngroup;
    t->ncategory = (size_t)h.ncategory;
    if (!(t->scalar = qc_memdup(p, t->n * sizeof(QciScalar) + 1))) goto fail;
    p += WK_ALIGN8(h.n * sizeof(QciScalar));
    if (unpack_block(p, h.name_bytes, h.n, &t->name_block, &t->name) != 0) goto fail;
    p += WK_ALIGN8(h.name_bytes);
    if (unpack_block(p, h.category_bytes, h.ncategory, &t->category_block, &t->category) != 0)
        goto fail;
    p += WK_ALIGN8(h.category_bytes);
    if (!(t->group = qc_memdup(p, t->ngroup * sizeof(QciGroup) + 1))) goto fail;
    unsigned char *m = (unsigned char *)c->sh + c->sh->mirror_at;
    for (size_t k = 0; k < t->n; k++)
        if (t->scalar[k].element != QCI_ELEM_NONE)
            t->scalar[k].address = (uint64_t)(uintptr_t)(m + WK_SLOT * k);
    return 0;
fail:
    release_tables(t);
    return -1;
}

static int p_init(const QcbHost *host, char *err, size_t errlen) { return 0; }
static int p_running(void) { return 1; }
static int p_start(const QcbPython *py, char *err, size_t errlen) { return 0; }

static int put(char *dst, size_t n, const char *v, const char *what, char *err,
               size_t errlen) {
    if (snprintf(dst, n, "%s", v ? v : "") < (int)n) return 0;
    snprintf(err, errlen, "%s is longer than the worker's exchange holds (%zu bytes)", what, n);
    return -1;
}

static void *p_create(const char *resources, const char *module, const char *cls,
                      const char *instance, int visible, const char *site, QcbTables *t,
                      char *err, size_t errlen) {
    memset(t, 0, sizeof *t);
    Conn *c = qc_calloc(1, sizeof *c);
    if (!c) {
        snprintf(err, errlen, "out of memory (%zu bytes for the worker)", sizeof *c);
        return NULL;
    }
    c->shm_fd = c->life_fd = -1;
    c->timeout = seconds("QUADCOSIM_FMU_WORKER_TIMEOUT", WK_TIMEOUT_DEFAULT);
    if (pthread_mutex_init(&c->lock, NULL) != 0) {
        qc_free(c);
        snprintf(err, errlen, "pthread_mutex_init failed");
        return NULL;
    }
    if (open_segment(c, err, errlen) != 0) goto fail;
    WkShared *sh = c->sh;
    if (put(sh->resources, sizeof sh->resources, resources, "the resources path", err, errlen)
        || put(sh->module, sizeof sh->module, module, "the module name", err, errlen)
        || put(sh->cls, sizeof sh->cls, cls, "the class name", err, errlen)
        || put(sh->instance, sizeof sh->instance, instance, "the instance name", err, errlen)
        || put(sh->site, sizeof sh->site, site, "the site directories", err, errlen))
        goto fail;
    sh->visible = visible;
    if (spawn(c, err, errlen) != 0) goto fail;
    /* the start: the FMU's Python and its unit */
    sh->op = WK_OP_CREATE;
    snprintf(sh->fn, sizeof sh->fn, "instantiate");
    double start_limit = seconds("QUADCOSIM_FMU_WORKER_START_TIMEOUT",
                                 WK_START_TIMEOUT_DEFAULT);
    if (sem_post(&sh->to_worker) != 0 || await_reply(c, NULL, NULL, start_limit) != 0) {
        snprintf(err, errlen, "%s", c->gone[0] ? c->gone : "the worker did not start");
        goto fail;
    }
    if (sh->status != QCI_STATUS_OK) {
        snprintf(err, errlen, "%s (in the FMU's worker process)", sh->text);
        goto fail;
    }
    /* the exchange sized for this unit */
    uint64_t blob = sh->sizes[0], n = sh->sizes[1];
    if (n >= UINT32_MAX || blob > ((uint64_t)1 << 32)) {
        snprintf(err, errlen, "the worker reports %llu scalars (%llu bytes of tables)",
                 (unsigned long long)n, (unsigned long long)blob);
        goto fail;
    }
    uint64_t data_size = WK_ALIGN8(blob);
    if (data_size < WK_DATA_MIN) data_size = WK_DATA_MIN;
    if (data_size < 2 * n * (sizeof(uint32_t) + WK_VALUE) + 64)
        data_size = 2 * n * (sizeof(uint32_t) + WK_VALUE) + 64;
    uint64_t mirror_at = WK_ALIGN8(sizeof(WkShared));
    uint64_t data_at = mirror_at + WK_SLOT * n;
    if (map_segment(c, page_round(data_at + data_size), err, errlen) != 0) goto fail;
    sh = c->sh;
    sh->mirror_at = mirror_at;
    sh->mirror_n = n;
    sh->data_at = data_at;
    sh->data_size = c->mapped - data_at;
    if (request(c, WK_OP_RESIZE, "instantiate", NULL, NULL, c->timeout) != QCI_STATUS_OK
        || request(c, WK_OP_TABLES, "instantiate", NULL, NULL, c->timeout) != QCI_STATUS_OK) {
        snprintf(err, errlen, "the worker's exchange could not be set up%s%s",
                 c->gone[0] ? ": " : "", c->gone);
        goto fail;
    }
    if (read_tables(c, t) != 0) {
        snprintf(err, errlen, "the worker's tables are inconsistent or out of memory");
        goto fail;
    }
    return c;
fail:
    release_conn(c);
    return NULL;
}

static int p_tables(void *h, QcbTables *t, const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    pthread_mutex_lock(&c->lock);
    int s = request(c, WK_OP_REFRESH, fn, log, ctx, c->timeout);
    if (s == QCI_STATUS_OK) s = request(c, WK_OP_TABLES, fn, log, ctx, c->timeout);
    if (s == QCI_STATUS_OK && read_tables(c, t) != 0) {
        log_line(log, ctx, "%s: the worker's tables are inconsistent or out of memory", fn);
        s = ERROR;
    }
    pthread_mutex_unlock(&c->lock);
    return s == QCI_STATUS_OK ? s : ERROR;
}

static int p_call(void *h, int op, int nargs, const double *args, const char *fn, QcbLog log,
                  void *ctx) {
    Conn *c = h;
    if (nargs < 0 || nargs > QCI_OP_MAX_ARGS || (nargs > 0 && !args)) {
        log_line(log, ctx, "%s: operation %d with %d arguments: the Python/C interface takes "
                 "0..%d", fn, op, nargs, QCI_OP_MAX_ARGS);
        return ERROR;
    }
    pthread_mutex_lock(&c->lock);
    c->sh->type = op;
    c->sh->nargs = nargs;
    for (int i = 0; i < nargs; i++) c->sh->args[i] = args[i];
    int s = request(c, WK_OP_CALL, fn, log, ctx, c->timeout);
    pthread_mutex_unlock(&c->lock);
    return s;
}

static int p_do_step(void *h, double t, double step, int *terminated, const char *fn,
                     QcbLog log, void *ctx) {
    Conn *c = h;
    pthread_mutex_lock(&c->lock);
    c->sh->t = t;
    c->sh->h = step;
    c->sh->terminated = 0;
    int s = request(c, WK_OP_STEP, fn, log, ctx, c->timeout);
    *terminated = s == QCI_STATUS_DISCARD && c->sh->terminated;
    pthread_mutex_unlock(&c->lock);
    return s;
}

/* bytes of one value in the bridge's C type of `type` (strings: packed separately) */
static size_t value_size(int type) {
    return type == QCI_TYPE_BOOLEAN ? sizeof(int32_t) : WK_VALUE;
}

static size_t vr_bytes(size_t n) { return (size_t)WK_ALIGN8(n * sizeof(uint32_t)); }

/* the most value references (with their values) one request carries */
static size_t per_request(const Conn *c) {
    return (size_t)((c->sh->data_size - 8) / (sizeof(uint32_t) + WK_VALUE));
}

static int p_get(void *h, int type, const uint32_t *vr, size_t n, void *values,
                 const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    int s = QCI_STATUS_OK;
    size_t done = 0, made = 0; /* values read; strings copied */
    pthread_mutex_lock(&c->lock);
    unsigned char *d = (unsigned char *)c->sh + c->sh->data_at;
    const char *end = (const char *)d + c->sh->data_size;
    size_t per = per_request(c);
    while (s == QCI_STATUS_OK && done < n) {
        size_t m = n - done < per ? n - done : per;
        memcpy(d, vr + done, m * sizeof(uint32_t));
        c->sh->type = type;
        c->sh->n = m;
        s = request(c, WK_OP_GET, fn, log, ctx, c->timeout);
        const unsigned char *v = d + vr_bytes(m);
        if (s == QCI_STATUS_OK && type != QCI_TYPE_STRING)
            memcpy((unsigned char *)values + done * value_size(type), v, m * value_size(type));
        for (size_t i = 0; s == QCI_STATUS_OK && type == QCI_TYPE_STRING && i < m; i++) {
            const char *str = (const char *)v;
            const char *nul = memchr(str, '\0', (size_t)(end - str));
            char *copy = nul ? qc_strdup(str) : NULL;
            if (!copy) {
                log_line(log, ctx, "%s: %s", fn, nul ? "out of memory for a string"
                         : "a string of the worker does not end within the exchange");
                s = ERROR;
            } else {
                ((char **)values)[made++] = copy;
                v = (const unsigned char *)nul + 1;
            }
        }
        done += m;
    }
    if (s != QCI_STATUS_OK && type == QCI_TYPE_STRING) /* nothing half-made reaches the caller */
        for (size_t i = 0; i < n; i++) {
            if (i < made) qc_free(((char **)values)[i]);
            ((char **)values)[i] = NULL;
        }
    pthread_mutex_unlock(&c->lock);
    return s;
}

static int p_set(void *h, int type, const uint32_t *vr, size_t n, const void *values,
                 const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    int s = QCI_STATUS_OK;
    size_t done = 0;
    pthread_mutex_lock(&c->lock);
    unsigned char *d = (unsigned char *)c->sh + c->sh->data_at;
    size_t per = per_request(c), room = (size_t)c->sh->data_size;
    while (s == QCI_STATUS_OK && done < n) {
        size_t m = n - done < per ? n - done : per;
        if (type == QCI_TYPE_STRING) { /* as many as fit */
            size_t bytes = 0, k = 0;
            const char *const *str = (const char *const *)values + done;
            while (k < m && vr_bytes(k + 1) + bytes + strlen(str[k]) + 1 <= room)
                bytes += strlen(str[k++]) + 1;
            if (k == 0) {
                log_line(log, ctx, "%s: a string of %zu bytes: more than the worker's exchange "
                         "holds (%zu bytes)", fn, strlen(str[0]), room);
                s = ERROR;
                break;
            }
            m = k;
            unsigned char *v = d + vr_bytes(m);
            for (size_t i = 0; i < m; i++) {
                size_t len = strlen(str[i]) + 1;
                memcpy(v, str[i], len);
                v += len;
            }
        } else {
            memcpy(d + vr_bytes(m), (const unsigned char *)values + done * value_size(type),
                   m * value_size(type));
        }
        memcpy(d, vr + done, m * sizeof(uint32_t));
        c->sh->type = type;
        c->sh->n = m;
        s = request(c, WK_OP_SET, fn, log, ctx, c->timeout);
        done += m;
    }
    pthread_mutex_unlock(&c->lock);
    return s;
}

static ProxyState *new_state(Conn *c, const char *fn, QcbLog log, void *ctx) {
    ProxyState *p = qc_malloc(sizeof *p);
    if (!p) log_line(log, ctx, "%s: out of memory (%zu bytes for an FMU state)", fn, sizeof *p);
    else p->c = c;
    return p;
}

static void *p_state_get(void *h, const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    ProxyState *p = new_state(c, fn, log, ctx);
    if (!p) return NULL;
    pthread_mutex_lock(&c->lock);
    int s = request(c, WK_OP_STATE_GET, fn, log, ctx, c->timeout);
    p->token = c->sh->token;
    pthread_mutex_unlock(&c->lock);
    if (s == QCI_STATUS_OK && p->token) return p;
    qc_free(p);
    return NULL;
}

static int p_state_set(void *h, void *state, const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    ProxyState *p = state;
    pthread_mutex_lock(&c->lock);
    c->sh->token = p->token;
    int s = request(c, WK_OP_STATE_SET, fn, log, ctx, c->timeout);
    pthread_mutex_unlock(&c->lock);
    return s;
}

static void p_state_free(void *state) {
    ProxyState *p = state;
    if (!p) return;
    Conn *c = p->c;
    pthread_mutex_lock(&c->lock);
    if (!c->dead) {
        c->sh->token = p->token;
        request(c, WK_OP_STATE_FREE, "freeing an FMU state", NULL, NULL, c->timeout);
    }
    pthread_mutex_unlock(&c->lock);
    qc_free(p);
}

static unsigned char *p_state_serialize(void *h, void *state, size_t prefix, size_t *size,
                                        const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    ProxyState *p = state;
    unsigned char *out = NULL;
    pthread_mutex_lock(&c->lock);
    c->sh->token = p->token;
    int s = request(c, WK_OP_SERIALIZE, fn, log, ctx, c->timeout);
    uint64_t total = c->sh->total;
    if (s == QCI_STATUS_OK && total > SIZE_MAX - prefix) {
        log_line(log, ctx, "%s: an FMU state of %llu bytes: too large", fn,
                 (unsigned long long)total);
        s = ERROR;
    }
    if (s == QCI_STATUS_OK && !(out = qc_malloc(prefix + (size_t)total + 1))) {
        log_line(log, ctx, "%s: out of memory (%zu bytes for an FMU state)", fn,
                 prefix + (size_t)total);
        s = ERROR;
    }
    const unsigned char *d = (const unsigned char *)c->sh + c->sh->data_at;
    for (uint64_t off = 0; s == QCI_STATUS_OK && off < total;) {
        uint64_t m = total - off < c->sh->data_size ? total - off : c->sh->data_size;
        c->sh->offset = off;
        c->sh->n = m;
        s = request(c, WK_OP_READ, fn, log, ctx, c->timeout);
        if (s == QCI_STATUS_OK) memcpy(out + prefix + off, d, (size_t)m);
        off += m;
    }
    pthread_mutex_unlock(&c->lock);
    if (s != QCI_STATUS_OK) {
        qc_free(out);
        return NULL;
    }
    *size = prefix + (size_t)total;
    return out;
}

static void *p_state_deserialize(void *h, const unsigned char *data, size_t size,
                                 const char *fn, QcbLog log, void *ctx) {
    Conn *c = h;
    ProxyState *p = new_state(c, fn, log, ctx);
    if (!p) return NULL;
    pthread_mutex_lock(&c->lock);
    unsigned char *d = (unsigned char *)c->sh + c->sh->data_at;
    int s = QCI_STATUS_OK;
    uint64_t off = 0;
    do {
        uint64_t m = size - off < c->sh->data_size ? size - off : c->sh->data_size;
        if (m) memcpy(d, data + off, (size_t)m);
        c->sh->offset = off;
        c->sh->n = m;
        c->sh->total = size;
        s = request(c, WK_OP_WRITE, fn, log, ctx, c->timeout);
        off += m;
    } while (s == QCI_STATUS_OK && off < size);
    if (s == QCI_STATUS_OK) s = request(c, WK_OP_DESERIALIZE, fn, log, ctx, c->timeout);
    p->token = c->sh->token;
    pthread_mutex_unlock(&c->lock);
    if (s == QCI_STATUS_OK && p->token) return p;
    qc_free(p);
    return NULL;
}

static void p_destroy(void *h) {
    Conn *c = h;
    if (!c) return;
    if (!c->dead) {
        request(c, WK_OP_DESTROY, "freeing the instance", NULL, NULL, 30.0);
        /* it ends by itself now; a worker that does not within 10 s is stopped */
        for (double until = now() + 10.0; !c->reaped && now() < until;) {
            if (check_alive(c) != 0) break;
            struct timespec ts = {0, 2 * 1000 * 1000};
            nanosleep(&ts, NULL);
        }
    }
    release_conn(c);
}

static const QcbApi PROXY = {
    .version = QCI_VERSION,
    .size = sizeof(QcbApi),
    .tables_size = sizeof(QcbTables),
    .host_size = sizeof(QcbHost),
    .init = p_init,
    .running = p_running,
    .start = p_start,
    .create = p_create,
    .tables = p_tables,
    .call = p_call,
    .do_step = p_do_step,
    .get = p_get,
    .set = p_set,
    .state_get = p_state_get,
    .state_set = p_state_set,
    .state_free = p_state_free,
    .state_serialize = p_state_serialize,
    .state_deserialize = p_state_deserialize,
    .destroy = p_destroy,
};

const QcbApi *worker_api(void) { return &PROXY; }
