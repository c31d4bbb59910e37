/* Library-level entry points (see qc_laws.h). */
#include "qc_laws.h"

#include "qc_util.h"

uint32_t qc_api_version(void) { return QC_LAW_API_VERSION; }

int32_t qc_layout(size_t *out, int32_t n)
{
    const size_t layout[] = {
        sizeof(QcLaw),
        offsetof(QcLaw, api_version), offsetof(QcLaw, name), offsetof(QcLaw, description),
        offsetof(QcLaw, state_version), offsetof(QcLaw, params_size),
        offsetof(QcLaw, state_size), offsetof(QcLaw, n_params), offsetof(QcLaw, params),
        offsetof(QcLaw, n_q), offsetof(QcLaw, n_contact), offsetof(QcLaw, n_command),
        offsetof(QcLaw, n_torque), offsetof(QcLaw, n_diag), offsetof(QcLaw, diag),
        offsetof(QcLaw, command_names), offsetof(QcLaw, sample_period), offsetof(QcLaw, init),
        offsetof(QcLaw, reset), offsetof(QcLaw, step), offsetof(QcLaw, check_state),
        sizeof(QcParam),
        offsetof(QcParam, name), offsetof(QcParam, kind), offsetof(QcParam, offset),
        offsetof(QcParam, choices), offsetof(QcParam, n_choices),
        sizeof(QcDiag),
        offsetof(QcDiag, name), offsetof(QcDiag, kind), offsetof(QcDiag, unit),
        offsetof(QcDiag, description),
    };
    int32_t i, total = QC_COUNT(layout);
    for (i = 0; i < total && i < n; i++) {
        out[i] = layout[i];
    }
    return total;
}

int qc_law_run(const QcLaw *law, void *state, int32_t n, const double *t, const double *q,
               const double *dq, const int32_t *contact, const double *command, double *torque,
               double *diag, int32_t *failed, char *err, size_t errlen)
{
    int32_t k;
    size_t nq = (size_t)law->n_q, nc = (size_t)law->n_contact, ncmd = (size_t)law->n_command;
    size_t nt = (size_t)law->n_torque, nd = (size_t)law->n_diag;
    for (k = 0; k < n; k++) {
        size_t i = (size_t)k;
        if (law->step(state, t[i], q + i * nq, dq + i * nq, contact + i * nc, command + i * ncmd,
                      torque + i * nt, diag == NULL ? NULL : diag + i * nd, err, errlen)) {
            if (failed != NULL) {
                *failed = k;
            }
            return QC_LAW_ERROR;
        }
    }
    return QC_LAW_OK;
}

double qc_hypot(double x, double y) { return qc_py_hypot(x, y); }
