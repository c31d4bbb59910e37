/* Whether this FMU's unit runs in a worker process (worker_decide.h). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_location.h"
#include "worker_decide.h"

/* the Python C-API functions the check below calls: found in the process, used only once
 * Py_GetVersion() is the FMU's own (the same build, so the same ABI) */
typedef struct {
    int (*ensure)(void);
    void (*release)(int);
    void *(*dict_new)(void);
    int (*dict_set)(void *, const char *, void *);
    void *(*dict_get)(void *, const char *);
    void *(*decode)(const char *);
    const char *(*utf8)(void *);
    void *(*run)(const char *, int, void *, void *, void *);
    void (*decref)(void *);
    void (*clear)(void);
} PyFns;

#define PY_FILE_INPUT 257 /* Py_file_input */

/* runs in the host's Python: why its packages are not the FMU's ('' if they are); nothing
 * is imported but the standard library, the FMU's packages are only looked for */
static const char CHECK[] =
    "import hashlib, importlib.util, os, sys\n"
    "why = ''\n"
    "with open(path, encoding='utf-8') as f:\n"
    "    lines = f.read().splitlines()\n"
    "for line in lines:\n"
    "    if not line.startswith('module='):\n"
    "        continue\n"
    "    name, rest = line[7:].split(' ', 1)\n"
    "    rel, digest = rest.rsplit(' ', 1)\n"
    "    mod = sys.modules.get(name)\n"
    "    base = None\n"
    "    if mod is not None:\n"
    "        base = os.path.dirname(getattr(mod, '__file__', None) or '') or None\n"
    "    else:\n"
    "        spec = importlib.util.find_spec(name)\n"
    "        if spec is not None and spec.submodule_search_locations:\n"
    "            base = list(spec.submodule_search_locations)[0]\n"
    "    if base is None:\n"
    "        continue\n"
    "    try:\n"
    "        with open(os.path.join(base, rel), 'rb') as f:\n"
    "            same = hashlib.sha256(f.read()).hexdigest() == digest\n"
    "    except OSError:\n"
    "        same = False\n"
    "    if not same:\n"
    "        why = name + ' of the process (' + base + ') is another build'\n"
    "        break\n";

/* 1 when the process's packages recorded in path are the FMU's (or absent), else 0 */
static int same_packages(const char *path) {
    PyFns p;
    *(void **)&p.ensure = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    *(void **)&p.release = dlsym(RTLD_DEFAULT, "PyGILState_Release");
    *(void **)&p.dict_new = dlsym(RTLD_DEFAULT, "PyDict_New");
    *(void **)&p.dict_set = dlsym(RTLD_DEFAULT, "PyDict_SetItemString");
    *(void **)&p.dict_get = dlsym(RTLD_DEFAULT, "PyDict_GetItemString");
    *(void **)&p.decode = dlsym(RTLD_DEFAULT, "PyUnicode_DecodeFSDefault");
    *(void **)&p.utf8 = dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8");
    *(void **)&p.run = dlsym(RTLD_DEFAULT, "PyRun_StringFlags");
    *(void **)&p.decref = dlsym(RTLD_DEFAULT, "Py_DecRef");
    *(void **)&p.clear = dlsym(RTLD_DEFAULT, "PyErr_Clear");
    if (!p.ensure || !p.release || !p.dict_new || !p.dict_set || !p.dict_get || !p.decode
        || !p.utf8 || !p.run || !p.decref || !p.clear)
        return 0;
    int g = p.ensure(), same = 0;
    void *globals = p.dict_new(), *name = p.decode(path), *r = NULL;
    if (globals && name && p.dict_set(globals, "path", name) == 0
        && (r = p.run(CHECK, PY_FILE_INPUT, globals, globals, NULL))) {
        void *why = p.dict_get(globals, "why"); /* borrowed */
        const char *text = why ? p.utf8(why) : NULL;
        same = text && !*text;
    }
    p.clear();
    if (r) p.decref(r);
    if (name) p.decref(name);
    if (globals) p.decref(globals);
    p.release(g);
    return same;
}

/* 1 when the process's Python is the very build of resources/runtime_build.cfg (or the FMU
 * records none), else 0 */
static int same_build(void) {
    char res[4200], path[4300], line[512];
    if (resources_dir(NULL, res, sizeof res) != 0) return 0;
    snprintf(path, sizeof path, "%s/runtime_build.cfg", res);
    FILE *f = fopen(path, "r");
    if (!f) return 1; /* an FMU of before the record: its Python is shared as it always was */
    const char *(*version)(void) = NULL;
    *(void **)&version = dlsym(RTLD_DEFAULT, "Py_GetVersion");
    int same = 0, seen = 0;
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (strncmp(line, "python=", 7) != 0) continue;
        seen = 1;
        same = version && strcmp(version(), line + 7) == 0;
        break;
    }
    fclose(f);
    return seen && same && same_packages(path);
}

int worker_decide(int host_python, char *err, size_t errlen) {
    static int decided = -1; /* the answer of auto for this process */
    const char *v = getenv("QUADCOSIM_FMU_PROCESS");
    if (v && *v && strcmp(v, "auto") != 0) {
        if (!strcmp(v, "worker")) return 1;
        if (!strcmp(v, "inprocess")) return 0;
        snprintf(err, errlen, "QUADCOSIM_FMU_PROCESS=%.100s: expected worker, inprocess or "
                 "auto (the default)", v);
        return -1;
    }
    if (!host_python) return 0;
    if (decided < 0) decided = !same_build();
    return decided;
}
