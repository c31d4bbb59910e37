/* The worker process of our FMU binary (worker_ipc.h): binaries/<platform>/MODEL_worker.
 *
 * Started by worker_proxy.c as `MODEL_worker --quadcosim-fmu-worker <host pid>` with the
 * exchange's segment on WK_FD_SHM and the host's life pipe on WK_FD_LIFE. It starts the FMU's
 * own Python exactly as MODEL.so does in a host without Python (read_cfg and python_ready of
 * python_start.c, compiled here with QC_WORKER_PROCESS: never a worker of its own), makes the
 * unit through the real bridge and serves the proxy's requests until WK_OP_DESTROY, the end of
 * the life pipe (the host is gone) or a broken exchange. Every log line of the unit goes to the
 * host's logger through WK_EVENT_LOG.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <errno.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "python_start.h"
#include "qc_alloc.h"
#include "worker_ipc.h"

#ifndef QC_WORKER_PROCESS
#error "compile the worker with -DQC_WORKER_PROCESS"
#endif

static WkShared *sh;        /* the mapped segment */
static const QcbApi *api;   /* the real bridge */
static void *unit;          /* its handle */
static QcbTables tables;    /* the unit's, with the addresses of its arrays */
static int stale;           /* after a reset, until the tables are read anew: no addresses */
static size_t mapped;       /* bytes of the segment mapped here */
static unsigned char *image;/* a serialized state in transit */
static size_t image_size;

static unsigned char *data(void) { return (unsigned char *)sh + sh->data_at; }
static unsigned char *mirror(void) { return (unsigned char *)sh + sh->mirror_at; }

static size_t element_size(int element) {
    switch (element) {
    case QCI_ELEM_F64:
    case QCI_ELEM_I64: return 8;
    case QCI_ELEM_I32: return 4;
    case QCI_ELEM_BOOL: return 1;
    default: return 0;
    }
}

/* mirror slots the host changed into the unit's arrays (only those: bytes equal stay) */
static void sync_in(void) {
    if (!unit || stale || tables.n > sh->mirror_n) return;
    unsigned char *m = mirror();
    for (size_t k = 0; k < tables.n; k++) {
        size_t len = element_size(tables.scalar[k].element);
        void *p = (void *)(uintptr_t)tables.scalar[k].address;
        if (len && memcmp(p, m + WK_SLOT * k, len) != 0) memcpy(p, m + WK_SLOT * k, len);
    }
}

/* the unit's arrays into the mirror */
static void sync_out(void) {
    if (!unit || stale || tables.n > sh->mirror_n) return;
    unsigned char *m = mirror();
    for (size_t k = 0; k < tables.n; k++) {
        size_t len = element_size(tables.scalar[k].element);
        if (len) memcpy(m + WK_SLOT * k, (const void *)(uintptr_t)tables.scalar[k].address, len);
    }
}

static void wait_turn(void) {
    while (sem_wait(&sh->to_worker) != 0)
        if (errno != EINTR) _exit(3); /* the exchange is broken: nothing to answer to */
}

/* one log line of the unit to the host's logger, and back when it is handed on */
static void forward_log(void *ctx, int status, const char *category, const char *message) {
    (void)ctx;
    sh->log_status = status;
    snprintf(sh->log_category, sizeof sh->log_category, "%s", category ? category : "logAll");
    snprintf(sh->text, sizeof sh->text, "%s", message ? message : "");
    sh->event = WK_EVENT_LOG;
    if (sem_post(&sh->to_host) != 0) _exit(3);
    wait_turn();
}

/* the error of a request as one log line, status Error */
static int fail(const char *what) {
    char msg[WK_TEXT];
    snprintf(msg, sizeof msg, "%s: %s", sh->fn, what);
    forward_log(NULL, QCI_STATUS_ERROR, "logStatusError", msg);
    return QCI_STATUS_ERROR;
}

static size_t block_bytes(char **items, size_t count) {
    size_t n = 0;
    for (size_t i = 0; i < count; i++) n += strlen(items[i]) + 1;
    return n;
}

/* the tables blob's size (worker_ipc.h: WkTableHead and its parts, 8-aligned) */
static uint64_t blob_size(const QcbTables *t) {
    return WK_ALIGN8(sizeof(WkTableHead)) + WK_ALIGN8(t->n * sizeof(QciScalar))
           + WK_ALIGN8(block_bytes(t->name, t->n))
           + WK_ALIGN8(block_bytes(t->category, t->ncategory))
           + WK_ALIGN8(t->ngroup * sizeof(QciGroup));
}

static void report_sizes(void) {
    sh->sizes[0] = blob_size(&tables);
    sh->sizes[1] = tables.n;
}

static void pack_block(unsigned char **at, char **items, size_t count) {
    unsigned char *p = *at;
    for (size_t i = 0; i < count; i++) {
        size_t len = strlen(items[i]) + 1;
        memcpy(p, items[i], len);
        p += len;
    }
    *at += WK_ALIGN8((uint64_t)(p - *at));
}

static int write_tables(void) {
    if (blob_size(&tables) > sh->data_size)
        return fail("the unit's tables do not fit the exchange");
    unsigned char *p = data();
    WkTableHead head = {tables.n, block_bytes(tables.name, tables.n), tables.ncategory,
                        block_bytes(tables.category, tables.ncategory), tables.ngroup};
    memcpy(p, &head, sizeof head);
    p += WK_ALIGN8(sizeof head);
    if (tables.n) memcpy(p, tables.scalar, tables.n * sizeof(QciScalar));
    p += WK_ALIGN8(tables.n * sizeof(QciScalar));
    pack_block(&p, tables.name, tables.n);
    pack_block(&p, tables.category, tables.ncategory);
    if (tables.ngroup) memcpy(p, tables.group, tables.ngroup * sizeof(QciGroup));
    return QCI_STATUS_OK;
}

static void release_tables(QcbTables *t) { qcb_tables_free(t, qc_free); }

static int create_unit(void) {
    PythonCfg cfg;
    char err[WK_TEXT] = "";
    if (read_cfg(sh->resources, &cfg, err, sizeof err) != 0
        || python_ready(&cfg, &api, err, sizeof err) != 0) {
        snprintf(sh->text, sizeof sh->text, "%s", err);
        return QCI_STATUS_ERROR;
    }
    unit = api->create(sh->resources, sh->module, sh->cls, sh->instance, sh->visible, sh->site,
                       &tables, err, sizeof err);
    if (!unit) {
        snprintf(sh->text, sizeof sh->text, "%s", err);
        return QCI_STATUS_ERROR;
    }
    report_sizes();
    return QCI_STATUS_OK;
}

/* the segment grown by the host: mapped again at its new size */
static int remap(void) {
    struct stat st;
    uint64_t size = sh->size;
    if (fstat(WK_FD_SHM, &st) != 0 || (uint64_t)st.st_size < size) return QCI_STATUS_ERROR;
    void *p = mmap(NULL, (size_t)size, PROT_READ | PROT_WRITE, MAP_SHARED, WK_FD_SHM, 0);
    if (p == MAP_FAILED) return QCI_STATUS_ERROR;
    void *old = sh;
    size_t old_size = mapped;
    sh = p;
    mapped = (size_t)size;
    munmap(old, old_size);
    return QCI_STATUS_OK;
}

static int refresh(void) {
    QcbTables t;
    memset(&t, 0, sizeof t);
    int s = api->tables(unit, &t, sh->fn, forward_log, NULL);
    if (s != QCI_STATUS_OK) return s;
    if (t.n > sh->mirror_n || blob_size(&t) > sh->data_size) {
        release_tables(&t);
        return fail("after the reset the unit has more variables than the exchange "
                    "was made for");
    }
    release_tables(&tables);
    tables = t;
    stale = 0;
    report_sizes();
    return QCI_STATUS_OK;
}

static size_t value_bytes(uint64_t n) { return (size_t)WK_ALIGN8(n * sizeof(uint32_t)); }

/* n value references and their values fit the data area */
static int fits(uint64_t n) {
    return n <= sh->data_size / (sizeof(uint32_t) + WK_VALUE)
           && value_bytes(n) + n * WK_VALUE <= sh->data_size;
}

static int get_values(void) {
    uint64_t n = sh->n;
    if (!fits(n)) return fail("more values than the exchange holds");
    const uint32_t *vr = (const uint32_t *)data();
    unsigned char *values = data() + value_bytes(n);
    if (sh->type != QCI_TYPE_STRING)
        return api->get(unit, sh->type, vr, n, values, sh->fn, forward_log, NULL);
    char **strings = qc_calloc(n ? n : 1, sizeof(char *));
    if (!strings) return fail("out of memory for the strings");
    int s = api->get(unit, sh->type, vr, n, strings, sh->fn, forward_log, NULL);
    size_t room = sh->data_size - value_bytes(n), used = 0;
    for (size_t i = 0; s == QCI_STATUS_OK && i < n; i++) {
        size_t len = strlen(strings[i]) + 1;
        if (len > room - used) s = fail("the strings do not fit the exchange");
        else memcpy(values + used, strings[i], len);
        used += len;
    }
    for (size_t i = 0; i < n; i++) qc_free(strings[i]);
    qc_free(strings);
    return s;
}

static int set_values(void) {
    uint64_t n = sh->n;
    if (!fits(n)) return fail("more values than the exchange holds");
    const uint32_t *vr = (const uint32_t *)data();
    unsigned char *values = data() + value_bytes(n);
    if (sh->type != QCI_TYPE_STRING)
        return api->set(unit, sh->type, vr, n, values, sh->fn, forward_log, NULL);
    const char **strings = qc_calloc(n ? n : 1, sizeof(char *));
    if (!strings) return fail("out of memory for the strings");
    const char *p = (const char *)values, *end = (const char *)data() + sh->data_size;
    for (size_t i = 0; i < n; i++) {
        const char *nul = memchr(p, '\0', (size_t)(end - p));
        if (!nul) {
            qc_free(strings);
            return fail("strings that do not end within the exchange");
        }
        strings[i] = p;
        p = nul + 1;
    }
    int s = api->set(unit, sh->type, vr, n, strings, sh->fn, forward_log, NULL);
    qc_free(strings);
    return s;
}

static void drop_image(void) {
    qc_free(image);
    image = NULL;
    image_size = 0;
}

static int serialize(void) {
    drop_image();
    size_t size = 0;
    image = api->state_serialize(unit, (void *)(uintptr_t)sh->token, 0, &size, sh->fn,
                                 forward_log, NULL);
    if (!image) return QCI_STATUS_ERROR;
    image_size = size;
    sh->total = size;
    return QCI_STATUS_OK;
}

static int read_image(void) {
    if (!image || sh->offset > image_size || sh->n > image_size - sh->offset
        || sh->n > sh->data_size)
        return fail("a read outside the serialized FMU state");
    memcpy(data(), image + sh->offset, (size_t)sh->n);
    if (sh->offset + sh->n == image_size) drop_image();
    return QCI_STATUS_OK;
}

static int write_image(void) {
    if (sh->offset == 0) {
        drop_image();
        if (!(image = qc_malloc(sh->total ? (size_t)sh->total : 1)))
            return fail("out of memory for the FMU state");
        image_size = (size_t)sh->total;
    }
    if (!image || sh->total != image_size || sh->offset > image_size
        || sh->n > image_size - sh->offset || sh->n > sh->data_size)
        return fail("a write outside the FMU state being restored");
    memcpy(image + sh->offset, data(), (size_t)sh->n);
    return QCI_STATUS_OK;
}

static int deserialize(void) {
    if (!image || sh->total != image_size)
        return fail("no FMU state was written to restore");
    void *s = api->state_deserialize(unit, image, image_size, sh->fn, forward_log, NULL);
    drop_image();
    sh->token = (uint64_t)(uintptr_t)s;
    return s ? QCI_STATUS_OK : QCI_STATUS_ERROR;
}

/* one request: its status */
static int serve(int op) {
    int terminated = 0;
    void *state;
    switch (op) {
    case WK_OP_CREATE: return create_unit();
    case WK_OP_RESIZE: return remap();
    case WK_OP_TABLES: return write_tables();
    case WK_OP_REFRESH: return refresh();
    case WK_OP_CALL:
        /* a reset makes new arrays: the old addresses are not touched again */
        if (sh->type == QCI_OP_RESET) stale = 1;
        return api->call(unit, sh->type, sh->nargs, sh->args, sh->fn, forward_log, NULL);
    case WK_OP_STEP: {
        int s = api->do_step(unit, sh->t, sh->h, &terminated, sh->fn, forward_log, NULL);
        sh->terminated = terminated;
        return s;
    }
    case WK_OP_GET: return get_values();
    case WK_OP_SET: return set_values();
    case WK_OP_STATE_GET:
        state = api->state_get(unit, sh->fn, forward_log, NULL);
        sh->token = (uint64_t)(uintptr_t)state;
        return state ? QCI_STATUS_OK : QCI_STATUS_ERROR;
    case WK_OP_STATE_SET:
        return api->state_set(unit, (void *)(uintptr_t)sh->token, sh->fn, forward_log, NULL);
    case WK_OP_STATE_FREE: api->state_free((void *)(uintptr_t)sh->token); return QCI_STATUS_OK;
    case WK_OP_SERIALIZE: return serialize();
    case WK_OP_READ: return read_image();
    case WK_OP_WRITE: return write_image();
    case WK_OP_DESERIALIZE: return deserialize();
    default: return fail("a request the worker does not know");
    }
}

/* ends the worker when the host's end of the life pipe closes */
static void *watch_host(void *arg) {
    (void)arg;
    char c;
    for (;;) {
        ssize_t r = read(WK_FD_LIFE, &c, 1);
        if (r == 0 || (r < 0 && errno != EINTR)) _exit(0);
    }
    return NULL;
}

/* file descriptors the host did not mean to hand over: closed */
static void close_others(void) {
    DIR *d = opendir("/proc/self/fd");
    if (!d) return;
    int own = dirfd(d);
    struct dirent *e;
    int fds[256], n = 0;
    while ((e = readdir(d)) && n < 256) {
        int fd = atoi(e->d_name);
        if (e->d_name[0] != '.' && fd > WK_FD_SHM && fd != own) fds[n++] = fd;
    }
    closedir(d);
    for (int i = 0; i < n; i++) close(fds[i]);
}

int main(int argc, char **argv) {
    if (argc != 3 || strcmp(argv[1], "--quadcosim-fmu-worker") != 0) {
        fprintf(stderr, "%s: the worker process of an FMU; its FMU binary starts it\n",
                argc ? argv[0] : "worker");
        return 2;
    }
    close_others();
    /* its name in ps and top: MODEL_worker (also when run through the program interpreter) */
    const char *base = strrchr(argv[0], '/');
    prctl(PR_SET_NAME, base ? base + 1 : argv[0], 0, 0, 0);
    struct stat st;
    if (fstat(WK_FD_SHM, &st) != 0 || (size_t)st.st_size < sizeof(WkShared)) return 3;
    void *p = mmap(NULL, sizeof(WkShared), PROT_READ | PROT_WRITE, MAP_SHARED, WK_FD_SHM, 0);
    if (p == MAP_FAILED) return 3;
    sh = p;
    mapped = sizeof(WkShared);
    if (sh->magic != WK_MAGIC || sh->version != WK_VERSION) return 3;
    pthread_t watcher;
    if (pthread_create(&watcher, NULL, watch_host, NULL) != 0) return 3;
    pthread_detach(watcher);
    for (;;) {
        wait_turn();
        int op = sh->op, status = QCI_STATUS_OK;
        if (op == WK_OP_DESTROY) {
            if (unit) api->destroy(unit);
            unit = NULL;
        } else {
            /* the mirror is whole only from the resize on */
            if (op != WK_OP_CREATE && op != WK_OP_RESIZE) sync_in();
            status = serve(op);
            if (op != WK_OP_CREATE) sync_out();
        }
        if (op == WK_OP_DESTROY || (op == WK_OP_CREATE && status != QCI_STATUS_OK)) {
            /* Python is not finalized (in a host it never is): the process just ends */
            fflush(NULL);
            sh->status = status;
            sh->event = WK_EVENT_DONE;
            sem_post(&sh->to_host);
            _exit(0);
        }
        sh->status = status;
        sh->event = WK_EVENT_DONE;
        if (sem_post(&sh->to_host) != 0) _exit(3);
    }
}
