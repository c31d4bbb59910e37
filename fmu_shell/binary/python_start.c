/* Starting or finding Python for our FMU binary (python_start.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmu_location.h"
#include "python_start.h"
#include "qc_alloc.h"
#include "worker_decide.h"
#include "worker_proxy.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif

/* guards `loaded`: the bridge, once loaded, checked and lent the allocator */
static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
static const QcbApi *loaded;

static const QcbHost HOST = {
    QCI_VERSION, sizeof(QcbHost), qc_malloc, qc_free,
#ifdef QC_ALLOC_FAIL_TEST
    qc_fail_point,
#else
    NULL,
#endif
};

/* value into field (n bytes): 0, or -1 when it does not fit */
static int field(char *dst, size_t n, const char *v) {
    return snprintf(dst, n, "%s", v) < (int)n ? 0 : -1;
}

/* a ':'-separated list of paths into dst, each relative one made absolute against
 * resources: 0, or -1 when it does not fit */
static int paths(char *dst, size_t n, const char *resources, const char *v) {
    size_t k = 0;
    dst[0] = '\0';
    for (const char *p = v;;) {
        const char *end = strchr(p, ':');
        int len = (int)(end ? (size_t)(end - p) : strlen(p));
        if (len > 0) {
            int w = snprintf(dst + k, n - k, "%s%s%s%.*s", k ? ":" : "",
                             p[0] == '/' ? "" : resources, p[0] == '/' ? "" : "/", len, p);
            if (w < 0 || (size_t)w >= n - k) return -1;
            k += (size_t)w;
        }
        if (!end) return 0;
        p = end + 1;
    }
}

int read_cfg(const char *resources, PythonCfg *cfg, char *err, size_t errlen) {
    char path[4200];
    snprintf(path, sizeof path, "%s/python.cfg", resources);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "cannot read %s (the FMU's record of its Python)", path);
        return -1;
    }
    memset(cfg, 0, sizeof *cfg);
    char line[4200];
    int rc = 0;
    while (rc == 0 && fgets(line, sizeof line, f)) {
        size_t len = strcspn(line, "\r\n");
        if (line[len] == '\0' && !feof(f)) { /* no end of line within the buffer */
            snprintf(err, errlen, "%s: a line longer than %zu bytes", path, sizeof line - 2);
            rc = -1;
            break;
        }
        line[len] = '\0';
        char *eq = strchr(line, '=');
        if (line[0] == '#' || !eq) continue;
        *eq = '\0';
        const char *v = eq + 1;
#define PATHS(f) paths(cfg->f, sizeof cfg->f, resources, v)
        if (!strcmp(line, "version")) rc = field(cfg->version, sizeof cfg->version, v);
        else if (!strcmp(line, "libpython")) rc = PATHS(libpython);
        else if (!strcmp(line, "home")) rc = PATHS(home);
        else if (!strcmp(line, "executable")) rc = PATHS(executable);
        else if (!strcmp(line, "site")) rc = PATHS(site);
        else if (!strcmp(line, "path")) rc = PATHS(path);
#undef PATHS
        if (rc != 0) snprintf(err, errlen, "%s: %s is too long", path, line);
    }
    fclose(f);
    if (rc != 0) return -1;
    if (!cfg->version[0] || !cfg->libpython[0] || !cfg->home[0]) {
        snprintf(err, errlen, "%s lacks version, libpython or home", path);
        return -1;
    }
    return 0;
}

/* the bridge's functions held to this binary's interface and lent the allocator */
static int adopt(const QcbApi *a, const char *where, char *err, size_t errlen) {
    if (!a || a->version != QCI_VERSION || a->size != sizeof(QcbApi)
        || a->tables_size != sizeof(QcbTables) || a->host_size != sizeof(QcbHost)) {
        snprintf(err, errlen, "%s speaks Python/C interface version %u (tables of %u bytes); "
                 "this FMU's " MODEL_IDENTIFIER ".so speaks version %d (tables of %zu bytes): "
                 "the two libraries are of different builds", where, a ? a->version : 0u,
                 a ? a->tables_size : 0u, QCI_VERSION, sizeof(QcbTables));
        return -1;
    }
    return a->init(&HOST, err, errlen);
}

#ifdef QC_LINKED_BRIDGE
extern const QcbApi *qcb_api(void);

int python_ready(const PythonCfg *cfg, const QcbApi **api, char *err, size_t errlen) {
    (void)cfg;
    pthread_mutex_lock(&python_lock);
    int rc = 0;
    if (!loaded) {
        const QcbApi *a = qcb_api();
        rc = adopt(a, "the linked bridge", err, errlen);
        if (rc == 0) loaded = a;
    }
    *api = loaded;
    pthread_mutex_unlock(&python_lock);
    return rc;
}
#else
/* Python ready in this process (started if need be) and the bridge loaded: 0, else -1 */
int python_ready(const PythonCfg *cfg, const QcbApi **api, char *err, size_t errlen) {
    pthread_mutex_lock(&python_lock);
    int rc = -1;
    void *lib = NULL;
    int (*is_init)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
#ifndef QC_WORKER_PROCESS
    /* where the unit runs (worker_decide.h): in a worker process of its own when the process
     * runs a Python that is not the very build of the FMU's, or QUADCOSIM_FMU_PROCESS says so */
    int in_worker = worker_decide(is_init && is_init(), err, errlen);
    if (in_worker != 0) {
        pthread_mutex_unlock(&python_lock);
        *api = in_worker > 0 ? worker_api() : NULL;
        return in_worker > 0 ? 0 : -1;
    }
#endif
    if (loaded) {
        rc = 0;
        goto done;
    }
    if (!is_init) {
        if (access(cfg->libpython, R_OK) != 0) {
            snprintf(err, errlen, "cannot start Python %s: %s is missing (the Python this FMU "
                     "was built with, resources/python.cfg)", cfg->version, cfg->libpython);
            goto done;
        }
        char stdlib[4300];
        snprintf(stdlib, sizeof stdlib, "%s/lib/python%s/os.pyc", cfg->home, cfg->version);
        if (access(stdlib, R_OK) != 0) stdlib[strlen(stdlib) - 1] = '\0'; /* os.py */
        if (access(stdlib, R_OK) != 0) {
            snprintf(err, errlen, "cannot start Python %s: its standard library %s is missing "
                     "(resources/python.cfg)", cfg->version, stdlib);
            goto done;
        }
        /* libpython stays loaded: the interpreter outlives every instance */
        if (!dlopen(cfg->libpython, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(err, errlen, "cannot start Python %s: %s", cfg->version, dlerror());
            goto done;
        }
        is_init = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        if (!is_init) {
            snprintf(err, errlen, "%s has no Py_IsInitialized", cfg->libpython);
            goto done;
        }
    }
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
    const char *running = get_version ? get_version() : "unknown";
    size_t vlen = strlen(cfg->version);
    if (strncmp(running, cfg->version, vlen) != 0 || running[vlen] != '.') {
        snprintf(err, errlen, "this FMU was built for Python %s (%s); the process runs Python "
                 "%.40s", cfg->version, cfg->executable, running);
        goto done;
    }
    char dir[4096], bridge[4300];
    fmu_binary_dir(dir, sizeof dir);
    snprintf(bridge, sizeof bridge, "%s/%s_python.so", dir, MODEL_IDENTIFIER);
    lib = dlopen(bridge, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(err, errlen, "cannot load %s: %s", bridge, dlerror());
        goto done;
    }
    QcbEntry entry = (QcbEntry)dlsym(lib, QCB_ENTRY);
    if (!entry) {
        snprintf(err, errlen, "%s exports no %s: it is no bridge of ours", bridge, QCB_ENTRY);
        goto done;
    }
    const QcbApi *a = entry();
    if (adopt(a, bridge, err, errlen) != 0) goto done;
    if (!a->running()) {
        QcbPython py = {cfg->home, cfg->executable, cfg->site, cfg->path};
        if (a->start(&py, err, errlen) != 0) goto done;
    }
    loaded = a; /* the bridge stays loaded: Python objects outlive any one instance */
    lib = NULL;
    rc = 0;
done:
    if (lib) dlclose(lib);
    *api = loaded;
    pthread_mutex_unlock(&python_lock);
    return rc;
}
#endif

int read_module(const char *resources, char *module, size_t n, char *err, size_t errlen) {
    char path[4200];
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources);
    FILE *f = fopen(path, "r");
    module[0] = '\0';
    if (!f || !fgets(module, (int)n, f)) {
        if (f) fclose(f);
        snprintf(err, errlen, "cannot read %s", path);
        return -1;
    }
    fclose(f);
    module[strcspn(module, "\r\n \t")] = '\0';
    if (!module[0]) {
        snprintf(err, errlen, "%s names no module", path);
        return -1;
    }
    return 0;
}
