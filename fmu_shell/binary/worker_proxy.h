/* The proxy side of the worker process (worker_ipc.h): worker_api is the QcbApi that
 * forwards every call to a worker of this instance's own. When a unit runs in a worker:
 * worker_decide.h.
 */
#ifndef QC_WORKER_PROXY_H
#define QC_WORKER_PROXY_H

#include <stddef.h>

#include "bridge.h"

const QcbApi *worker_api(void);

#endif
