/* The interface between our FMU binary's two libraries.
 *
 * binaries/linux64/MODEL.so (fmi2.c or fmi3.c, instance.c) is the FMU: plain C, no Python
 * symbols, so any host can dlopen it. It keeps the state machine, checks every call, copies
 * values. When it needs Python it loads binaries/linux64/MODEL_python.so (bridge.c, compiled
 * against Python.h, its Python symbols resolved from the process: the host's interpreter, or
 * the libpython the FMU loaded globally before), checks that it speaks the same interface
 * version (qc_interface.h) with the same table sizes, lends it the one allocator (QcbHost) and
 * calls it through the functions below.
 *
 * Every function of the bridge takes the GIL itself (any thread may call), reports what went
 * wrong through the QcbLog callback as one line starting with `fn` (the FMI function that
 * called) and keeps no pointer to what it was given. Every failure, of memory or of Python,
 * is a status QCI_STATUS_ERROR (or NULL), never a crash.
 */
#ifndef QC_BRIDGE_H
#define QC_BRIDGE_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "qc_interface.h"

/* a message for the host's logger: status is a QCI_STATUS_* */
typedef void (*QcbLog)(void *ctx, int status, const char *category, const char *message);

/* what MODEL.so lends the bridge (QcbApi.init): its allocator, and in test builds the failure
 * hook of qc_alloc.h (NULL otherwise). Everything the bridge hands MODEL.so was allocated with
 * alloc and is freed by MODEL.so with release. */
typedef struct {
    uint32_t version; /* QCI_VERSION */
    uint32_t size;    /* sizeof(QcbHost) */
    void *(*alloc)(size_t size);
    void (*release)(void *p);
    int (*fail_point)(void);
} QcbHost;

/* what the unit says about its variables (owned by MODEL.so once filled) */
typedef struct {
    size_t n;
    QciScalar *scalar; /* n records, checked against qc_interface.h when read */
    char **name;       /* n names, pointing into name_block */
    char *name_block;
    size_t ncategory;
    char **category; /* log categories, pointing into category_block */
    char *category_block;
    size_t ngroup;
    QciGroup *group; /* FMI 3.0 variables, covering the scalars in order */
} QcbTables;

/* every block of t handed to release (qc_free, or the host's allocator on the bridge's side),
 * then t zeroed: the one way tables are freed, on both sides and in the worker */
static inline void qcb_tables_free(QcbTables *t, void (*release)(void *)) {
    release(t->scalar);
    release(t->name);
    release(t->name_block);
    release(t->category);
    release(t->category_block);
    release(t->group);
    memset(t, 0, sizeof *t);
}

/* where Python is and what the FMU needs of it (resources/python.cfg, its relative paths
 * made absolute against resources/) */
typedef struct {
    const char *home;       /* the bundled runtime (resources/python): prefix of the stdlib */
    const char *executable; /* a name under home (no file needed: Python derives paths) */
    const char *site;       /* site directories, separated by ':' (a Python host: appended) */
    const char *path;       /* the module search path, separated by ':' ("": Python's own) */
} QcbPython;

typedef struct {
    uint32_t version;     /* QCI_VERSION */
    uint32_t size;        /* sizeof(QcbApi) */
    uint32_t tables_size; /* sizeof(QcbTables) */
    uint32_t host_size;   /* sizeof(QcbHost) */
    /* first, once: the allocator to use; 0 or -1 with err filled */
    int (*init)(const QcbHost *host, char *err, size_t errlen);
    /* 1 if an interpreter runs in the process */
    int (*running)(void);
    /* start the interpreter (none runs): 0 or -1 with err filled. With py->path set, an
     * isolated one: home and module search path as given, no site, no user site, no
     * environment variables, no bytecode written, the process's signal handlers left alone.
     * It keeps nothing of py and no state but the calling thread's: a worker executable
     * that dlopens MODEL_python.so calls it the same way (QCB_ENTRY()->start). */
    int (*start)(const QcbPython *py, char *err, size_t errlen);
    /* make an instance: a handle or NULL (err filled); tables filled */
    void *(*create)(const char *resources, const char *module, const char *cls,
                    const char *instance, int visible, const char *site, QcbTables *tables,
                    char *err, size_t errlen);
    /* fill tables anew (after QCI_OP_RESET: new arrays): a status */
    int (*tables)(void *h, QcbTables *tables, const char *fn, QcbLog log, void *ctx);
    /* the unit's operation op (QCI_OP_*) with nargs (<= QCI_OP_MAX_ARGS) double arguments */
    int (*call)(void *h, int op, int nargs, const double *args, const char *fn, QcbLog log,
                void *ctx);
    /* the unit's step (its fast path); *terminated: it ended the simulation (with Discard) */
    int (*do_step)(void *h, double t, double step, int *terminated, const char *fn, QcbLog log,
                   void *ctx);
    /* values through Python, in the C types of qc_interface.h's QCI_TYPE_* (get: strings
     * allocated with QcbHost.alloc, the caller releases them; all NULL after a failure) */
    int (*get)(void *h, int type, const uint32_t *vr, size_t n, void *values, const char *fn,
               QcbLog log, void *ctx);
    int (*set)(void *h, int type, const uint32_t *vr, size_t n, const void *values,
               const char *fn, QcbLog log, void *ctx);
    /* FMU state: an opaque reference (NULL on failure) */
    void *(*state_get)(void *h, const char *fn, QcbLog log, void *ctx);
    int (*state_set)(void *h, void *state, const char *fn, QcbLog log, void *ctx);
    void (*state_free)(void *state);
    /* serialized: prefix bytes left free, then the unit's state (*size: prefix + its size),
     * allocated with QcbHost.alloc, or NULL */
    unsigned char *(*state_serialize)(void *h, void *state, size_t prefix, size_t *size,
                                      const char *fn, QcbLog log, void *ctx);
    void *(*state_deserialize)(void *h, const unsigned char *data, size_t size, const char *fn,
                               QcbLog log, void *ctx);
    void (*destroy)(void *h);
} QcbApi;

/* the one symbol the bridge exports */
typedef const QcbApi *(*QcbEntry)(void);
#define QCB_ENTRY "qcb_api"
const QcbApi *qcb_api(void);

#endif
