/* Starting or finding Python for our FMU binary, shared by the FMI 2.0 and 3.0 entry points.
 *
 * A process that runs a Python interpreter (FMPy, libcosimpy, our master) is used as it is, if
 * its version is the one the FMU was built with (resources/python.cfg), else refused; a process
 * without Python gets the runtime the FMU carries (resources/python/, cosim/export/runtime.py):
 * its libpython is loaded globally and started isolated (QcbApi.start: home and module search
 * path from python.cfg, no site, no PYTHON* environment variables, the host's signal handlers
 * stay). python.cfg names paths relative to resources/; an absolute one is taken as it is. Then the bridge library
 * (MODEL_python.so, bridge.h) is loaded, held to this binary's interface version and sizes,
 * and lent the allocator (qc_alloc.h).
 *
 * Built with -DQC_LINKED_BRIDGE (tests only), the bridge is the one linked into the program
 * (a stub without Python, tests/fmu_shell/sanitize/stub_bridge.c) and no Python is looked for.
 */
#ifndef QC_PYTHON_START_H
#define QC_PYTHON_START_H

#include <stddef.h>

#include "bridge.h"
#include "fmu_location.h" /* resources_dir, for the entry points */

/* paths as absolute ones: a relative entry of python.cfg is relative to resources/ */
typedef struct {
    char version[32], libpython[4200], home[4200], executable[4200], site[8400], path[17000];
} PythonCfg;

/* resources/python.cfg: 0, or -1 with err filled */
int read_cfg(const char *resources, PythonCfg *cfg, char *err, size_t errlen);
/* Python running in the process and the bridge loaded (*api): 0, or -1 with err filled */
int python_ready(const PythonCfg *cfg, const QcbApi **api, char *err, size_t errlen);
/* the unit's module name from resources/slavemodule.txt: 0, or -1 with err filled */
int read_module(const char *resources, char *module, size_t n, char *err, size_t errlen);

#endif
