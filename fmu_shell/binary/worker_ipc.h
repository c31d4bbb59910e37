/* The exchange between our FMU binary and its worker process: one definition for both sides.
 *
 * When the host process runs a Python the FMU cannot share (python_start.h), MODEL.so runs the
 * unit in a worker: binaries/<platform>/MODEL_worker (worker.c), started by worker_proxy.c
 * with posix_spawn, no shell, a clean environment. The worker starts the FMU's own Python and
 * the real bridge (MODEL_python.so) and serves the calls of QcbApi (bridge.h) that the proxy
 * side forwards; instance.c, fmi2.c and fmi3.c see the same QcbApi either way.
 *
 * The two processes share one POSIX shared-memory segment (shm_open, unlinked at once, handed
 * to the worker as file descriptor WK_FD_SHM; mapped by both): a WkShared header, then the
 * mirror of the unit's directly addressed values (WK_SLOT bytes per scalar), then the data
 * area (values, value references, tables, state bytes; larger transfers go in chunks). Its
 * size is fixed when the unit is made: the worker reports its tables' sizes and the proxy
 * grows the segment once to fit them (WK_OP_RESIZE); a step allocates nothing.
 *
 * Turns. The proxy writes a request and posts to_worker; the worker answers with an event in
 * `event` and posts to_host: WK_EVENT_DONE ends the request, WK_EVENT_LOG carries one log line
 * of the unit (the proxy hands it to the host's logger and posts to_worker again). The proxy
 * waits in slices (sem_timedwait), checks the worker with waitpid between slices, and gives up
 * after QUADCOSIM_FMU_WORKER_TIMEOUT seconds (default WK_TIMEOUT_DEFAULT; the start, Python
 * and the unit made: QUADCOSIM_FMU_WORKER_START_TIMEOUT, default WK_START_TIMEOUT_DEFAULT):
 * the worker is killed and the call is Error with one log line, never a hang of the host.
 *
 * Values. A scalar the unit keeps at an address (QciScalar.address) has a slot in the mirror:
 * the proxy's tables point into the mirror, so instance.c reads and writes there as it would
 * in the unit's numpy arrays; the worker copies slots that changed into the unit's arrays
 * before each request and every slot back after it (bytes copied: bit for bit).
 *
 * Host death: the worker holds the read end of a pipe (WK_FD_LIFE) whose write end only the
 * host holds; a thread of the worker blocks on it and ends the worker at end of file.
 */
#ifndef QC_WORKER_IPC_H
#define QC_WORKER_IPC_H

#include <semaphore.h>
#include <stddef.h>
#include <stdint.h>

#include "qc_interface.h"

#define WK_MAGIC 0x71637700u /* "qcw" */
#define WK_VERSION 1u

/* the worker's file descriptors */
#define WK_FD_LIFE 3
#define WK_FD_SHM 4

/* the sizes of the exchange */
#define WK_SLOT 8                   /* bytes of one mirror slot (the widest element) */
#define WK_DATA_MIN (256u * 1024u)  /* the data area at least */
#define WK_TEXT 2048                /* a log line, an error text */
#define WK_NAME 1024                /* the instance's and module's names */
#define WK_PATH 4200                /* resources/ and the site directories */
#define WK_FN 64                    /* the FMI function's name */
#define WK_TIMEOUT_DEFAULT 600.0    /* seconds a request may take */
#define WK_START_TIMEOUT_DEFAULT 600.0

/* requests (op) */
enum {
    WK_OP_CREATE = 1, /* start Python, make the unit; reply: table sizes in sizes[] */
    WK_OP_RESIZE,     /* the segment was grown to `size` bytes: map it again */
    WK_OP_TABLES,     /* the tables as a blob (WkTableHead, records, names, ...) in data */
    WK_OP_REFRESH,    /* the unit's tables anew (after a reset); reply: sizes[] */
    WK_OP_CALL,       /* op code in `type`, nargs, args */
    WK_OP_STEP,       /* t, h; reply: terminated */
    WK_OP_GET,        /* type, n value references in data; values after them */
    WK_OP_SET,        /* the same, values given */
    WK_OP_STATE_GET,  /* reply: token */
    WK_OP_STATE_SET,  /* token */
    WK_OP_STATE_FREE, /* token */
    WK_OP_SERIALIZE,  /* token; reply: size (held by the worker until WK_OP_READ ends) */
    WK_OP_READ,       /* offset, size: bytes of the held image into data */
    WK_OP_WRITE,      /* offset, size (of total in `total`): bytes from data into the image */
    WK_OP_DESERIALIZE,/* the written image of `total` bytes; reply: token */
    WK_OP_DESTROY,    /* the unit is destroyed; the worker exits */
    WK_OP_COUNT
};

enum { WK_EVENT_DONE = 1, WK_EVENT_LOG = 2 };

/* what WK_OP_TABLES writes at the start of data, then: n QciScalar, the name block, the
 * category block, ngroup QciGroup (each one at an offset that is a multiple of 8) */
typedef struct {
    uint64_t n, name_bytes, ncategory, category_bytes, ngroup;
} WkTableHead;

typedef struct {
    uint32_t magic, version;
    sem_t to_worker, to_host;
    uint64_t size;        /* bytes of the whole segment */
    uint64_t mirror_at;   /* offset of the mirror */
    uint64_t mirror_n;    /* its slots */
    uint64_t data_at;     /* offset of the data area */
    uint64_t data_size;   /* its bytes */
    /* a request */
    int32_t op, type, nargs, visible;
    double t, h, args[QCI_OP_MAX_ARGS];
    uint64_t n, token, offset, total;
    char fn[WK_FN];
    char resources[WK_PATH], module[WK_NAME], cls[WK_NAME], instance[WK_NAME];
    char site[WK_PATH];
    /* its answer */
    int32_t event, status, terminated, log_status;
    uint64_t sizes[2]; /* tables blob bytes, scalars */
    char log_category[WK_FN];
    char text[WK_TEXT]; /* a log line, or the error of WK_OP_CREATE */
} WkShared;

/* round up to a multiple of 8 */
#define WK_ALIGN8(x) (((x) + 7u) & ~(uint64_t)7u)
/* bytes of one value in the data area: the bridge's C type of a QCI_TYPE_* but strings */
#define WK_VALUE 8

#endif
