/* Where this FMU is: the folder of the binary this code is linked into (MODEL.so in
 * binaries/<platform>/, or the worker executable beside it) and the FMU's resources folder.
 * Used by the start of Python (python_start.c), the entry points (fmi2.c, fmi3.c) and the
 * worker's proxy (worker_proxy.c). */
#ifndef QC_FMU_LOCATION_H
#define QC_FMU_LOCATION_H

#include <stddef.h>

/* the folder of the binary this function is in ("." if unknown; "" if dladdr fails) */
void fmu_binary_dir(char *out, size_t n);
/* the FMU's resources folder: from a file URI (FMI 2.0), or NULL: beside binaries/linux64;
 * 0, or -1 (not a file URI, too long, or, for NULL, no such folder) */
int resources_dir(const char *uri, char *out, size_t n);

#endif
