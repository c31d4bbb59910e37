/* The interface between our FMU binary's two libraries.
 *
 * binaries/linux64/MODEL.so (fmi2.c) is the FMU: plain C, no Python symbols, so any host can
 * dlopen it. It keeps the FMI 2.0 state machine, checks every call, copies values. When it
 * needs Python it loads binaries/linux64/MODEL_python.so (bridge.c, compiled against
 * Python.h, its Python symbols resolved from the process: the host's interpreter, or the
 * libpython the FMU loaded globally before), and calls it through the functions below.
 *
 * Every function of the bridge takes the GIL itself (any thread may call) and reports
 * messages through the QcbLog callback; none keeps a pointer to what it was given.
 */
#ifndef QC_BRIDGE_H
#define QC_BRIDGE_H

#include <stddef.h>
#include <stdint.h>

#define QCB_ABI 2

/* variable types, element types of direct addresses (fmu_shell/host.py) */
enum { QCB_REAL = 0, QCB_INTEGER = 1, QCB_BOOLEAN = 2, QCB_STRING = 3 };
enum { QCB_ELEM_NONE = 0, QCB_ELEM_F64 = 1, QCB_ELEM_I64 = 2, QCB_ELEM_BOOL = 3,
       QCB_ELEM_I32 = 4 };

/* a message for the host's logger: status is an fmi2Status */
typedef void (*QcbLog)(void *ctx, int status, const char *category, const char *message);

/* what the unit says about its variables: arrays of n (malloc'd by the bridge, owned by the
 * caller afterwards: free() each) */
typedef struct {
    size_t n;
    uint8_t *type, *causality, *variability, *initial, *element;
    void **address;         /* NULL: through qcb_get / qcb_set */
    char **name;            /* n NUL-terminated names in one block: free(name[0]), free(name) */
    char **category;        /* ncategory names, same layout */
    size_t ncategory;
    /* FMI 3.0 variables: variable j is the scalars group[2j] .. group[2j] + group[2j+1] - 1
     * (an array `name` of the scalars name[1]..name[n], or one scalar) */
    uint32_t *group;
    size_t ngroup;
} QcbTables;

/* where Python is and what the FMU needs of it (resources/python.cfg) */
typedef struct {
    const char *home;       /* sys.base_prefix of the building interpreter */
    const char *executable; /* its sys.executable (a venv's python finds the venv) */
    const char *site;       /* site directories, separated by ':' */
} QcbPython;

typedef struct {
    int abi;
    /* 1 if an interpreter runs in the process */
    int (*running)(void);
    /* start the interpreter (none runs): 0 or -1 with err filled */
    int (*start)(const QcbPython *py, char *err, size_t errlen);
    /* make an instance: a handle or NULL (err filled) */
    void *(*create)(const char *resources, const char *module, const char *cls,
                    const char *instance, int visible, const char *site, QcbTables *tables,
                    QcbLog log, void *ctx, char *err, size_t errlen);
    /* fill tables anew (after reset): 0 or -1 */
    int (*tables)(void *h, QcbTables *tables, QcbLog log, void *ctx);
    /* method with nargs double arguments; returns an fmi2Status */
    int (*call)(void *h, const char *method, int nargs, const double *args, QcbLog log,
                void *ctx);
    /* fmi2DoStep's call of the unit (its fast path): an fmi2Status */
    int (*do_step)(void *h, double t, double step, QcbLog log, void *ctx);
    /* whether the unit ended the simulation in its last do_step */
    int (*terminated)(void *h);
    /* values through Python: doubles for Real, int32 for Integer and Boolean, char* for
     * String (get: strings malloc'd, the caller frees them) */
    int (*get)(void *h, int type, const unsigned int *vr, size_t n, void *values, QcbLog log,
               void *ctx);
    int (*set)(void *h, int type, const unsigned int *vr, size_t n, const void *values,
               QcbLog log, void *ctx);
    /* FMU state: an opaque reference (NULL on failure) */
    void *(*state_get)(void *h, QcbLog log, void *ctx);
    int (*state_set)(void *h, void *state, QcbLog log, void *ctx);
    void (*state_free)(void *state);
    /* serialized: malloc'd bytes (the caller frees) or NULL */
    unsigned char *(*state_serialize)(void *h, void *state, size_t *size, QcbLog log,
                                      void *ctx);
    void *(*state_deserialize)(void *h, const unsigned char *data, size_t size, QcbLog log,
                               void *ctx);
    void (*destroy)(void *h);
} QcbApi;

/* the one symbol the bridge exports */
typedef const QcbApi *(*QcbEntry)(void);
#define QCB_ENTRY "qcb_api"

#endif
