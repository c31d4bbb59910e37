/* Whether this FMU's unit runs in a worker process (the worker itself: worker_proxy.h).
 *
 * worker_decide (called by python_ready, python_start.c) answers it. QUADCOSIM_FMU_PROCESS
 * forces it: `worker` always, `inprocess` never (the process's Python is used as before, or the
 * FMU's own started in the process); `auto` (the default, or unset): in a worker exactly when
 * the process already runs a Python that is not the very same build as the FMU's:
 * Py_GetVersion() differs from the one recorded in resources/runtime_build.cfg
 * (cosim/export/binary.py, runtime_record), or a package recorded there (numpy, exudyn, ...)
 * that the process has (imported or on its sys.path, found without importing it) has a core
 * extension of other bytes than the FMU's. A process without Python starts the FMU's own in
 * process. An FMU without runtime_build.cfg is never run in a worker by `auto`.
 */
#ifndef QC_WORKER_DECIDE_H
#define QC_WORKER_DECIDE_H

#include <stddef.h>

/* 1: a worker; 0: in this process; -1: err filled (a bad QUADCOSIM_FMU_PROCESS). The answer
 * of `auto` is found once per process (under the caller's lock). */
int worker_decide(int host_python, char *err, size_t errlen);

#endif
