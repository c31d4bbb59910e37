/* The library that holds every law (controller/c/_qclaws*.so): what it exports besides the
 * laws' own tables (qc_standpd_law, qc_raibert_law, qc_hopper_law). */
#ifndef QC_LAWS_LIB_H
#define QC_LAWS_LIB_H

#include <stddef.h>
#include <stdint.h>

#include "qc_law.h"

/* QC_LAW_API_VERSION as this library was compiled */
uint32_t qc_api_version(void);

/* The layout of the qc_law.h structs as compiled: writes up to n values into out, in this
 * order, and returns how many there are: sizeof(QcLaw), then offsetof every QcLaw member in
 * declaration order, sizeof(QcParam), its members' offsets, sizeof(QcDiag), its members'
 * offsets. The binding compares them with its own declaration. */
int32_t qc_layout(size_t *out, int32_t n);

/* n samples in a row: sample k at time t[k] with q + k n_q, dq + k n_q, contact + k n_contact,
 * command + k n_command, writing torque + k n_torque and diag + k n_diag (diag may be NULL when
 * the law has none). Returns QC_LAW_OK or the first step's error (the index of the failed sample
 * is written into *failed, when failed is not NULL). For replays and for timing the law
 * without a caller's per-call overhead. */
int qc_law_run(const QcLaw *law, void *state, int32_t n, const double *t, const double *q,
               const double *dq, const int32_t *contact, const double *command, double *torque,
               double *diag, int32_t *failed, char *err, size_t errlen);

/* Python's math.hypot(x, y), the one this library's laws use (for the tests) */
double qc_hypot(double x, double y);

#endif
