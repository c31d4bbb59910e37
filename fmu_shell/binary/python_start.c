/* Starting or finding Python for our FMU binary (python_start.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "python_start.h"

#ifndef MODEL_IDENTIFIER
#error "compile with -DMODEL_IDENTIFIER=\"Name\""
#endif

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
const QcbApi *api;


static void own_dir(char *out, size_t n) {
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&own_dir, &info) && info.dli_fname) {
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
        own_dir(dir, sizeof dir);
        snprintf(out, n, "%s/../../resources", dir);
        return access(out, R_OK) == 0 ? 0 : -1;
    }
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17)) p += 16;
    else if (!strncmp(p, "file:///", 8)) p += 7;
    else if (!strncmp(p, "file:/", 6)) p += 5;
    else if (strstr(p, "://")) return -1;
    size_t k = 0;
    for (; *p && k + 1 < n; p++) {
        if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            out[k++] = (char)(16 * hexval(p[1]) + hexval(p[2]));
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = '\0';
    return 0;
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
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        char *eq = strchr(line, '=');
        if (line[0] == '#' || !eq) continue;
        *eq = '\0';
        const char *v = eq + 1;
        if (!strcmp(line, "version")) snprintf(cfg->version, sizeof cfg->version, "%s", v);
        else if (!strcmp(line, "libpython")) snprintf(cfg->libpython, sizeof cfg->libpython, "%s", v);
        else if (!strcmp(line, "home")) snprintf(cfg->home, sizeof cfg->home, "%s", v);
        else if (!strcmp(line, "executable")) snprintf(cfg->executable, sizeof cfg->executable, "%s", v);
        else if (!strcmp(line, "site")) snprintf(cfg->site, sizeof cfg->site, "%s", v);
    }
    fclose(f);
    if (!cfg->version[0] || !cfg->libpython[0] || !cfg->home[0]) {
        snprintf(err, errlen, "%s lacks version, libpython or home", path);
        return -1;
    }
    return 0;
}

/* Python ready in this process (started if need be) and the bridge loaded: 0, else -1 */
int python_ready(const PythonCfg *cfg, char *err, size_t errlen) {
    pthread_mutex_lock(&python_lock);
    int rc = -1;
    if (api) {
        rc = 0;
        goto done;
    }
    int (*is_init)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (!is_init) {
        if (access(cfg->libpython, R_OK) != 0) {
            snprintf(err, errlen, "cannot start Python %s: %s is missing (the Python this FMU "
                     "was built with, resources/python.cfg)", cfg->version, cfg->libpython);
            goto done;
        }
        char stdlib[1200];
        snprintf(stdlib, sizeof stdlib, "%s/lib/python%s/os.py", cfg->home, cfg->version);
        if (access(stdlib, R_OK) != 0) {
            snprintf(err, errlen, "cannot start Python %s: its standard library %s is missing "
                     "(resources/python.cfg)", cfg->version, stdlib);
            goto done;
        }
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
    own_dir(dir, sizeof dir);
    snprintf(bridge, sizeof bridge, "%s/%s_python.so", dir, MODEL_IDENTIFIER);
    void *lib = dlopen(bridge, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(err, errlen, "cannot load %s: %s", bridge, dlerror());
        goto done;
    }
    QcbEntry entry = (QcbEntry)dlsym(lib, QCB_ENTRY);
    const QcbApi *a = entry ? entry() : NULL;
    if (!a || a->abi != QCB_ABI) {
        snprintf(err, errlen, "%s is not this FMU's bridge (ABI)", bridge);
        goto done;
    }
    if (!a->running()) {
        QcbPython py = {cfg->home, cfg->executable, cfg->site};
        if (a->start(&py, err, errlen) != 0) goto done;
    }
    api = a; /* the bridge stays loaded: Python objects outlive any one instance */
    rc = 0;
done:
    pthread_mutex_unlock(&python_lock);
    return rc;
}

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
    return 0;
}
