/* The FMI variables of a control law: see layout.h. */
#include "layout.h"

#include <stdio.h>
#include <string.h>

#include "permissions.h"

static int fail(char *err, size_t errlen, const char *what, const char *detail) {
    if (errlen > 0) snprintf(err, errlen, "control law table: %s%s", what, detail);
    return -1;
}

/* 1 if `kind` is a kind a parameter may have */
static int param_kind_ok(int32_t kind) {
    return kind == QC_REAL || kind == QC_INTEGER || kind == QC_BOOLEAN || kind == QC_CHOICE;
}

int qcl_count(const QcLaw *law, QclCounts *c, char *err, size_t errlen) {
    char detail[QCL_NAME_MAX + 160];
    detail[0] = '\0';
    if (!law) return fail(err, errlen, "no law (NULL)", "");
    if (law->api_version != QC_LAW_API_VERSION) {
        snprintf(detail, sizeof detail, " %lu, this shell implements %d",
                 (unsigned long)law->api_version, QC_LAW_API_VERSION);
        return fail(err, errlen, "api_version", detail);
    }
    if (!law->name || !law->name[0]) return fail(err, errlen, "the law has no name", "");
    if (!law->sample_period || !law->init || !law->reset || !law->step || !law->check_state)
        return fail(err, errlen, "a function of the law is NULL (sample_period, init, reset, "
                    "step, check_state)", "");
    if (law->params_size == 0 || law->state_size == 0)
        return fail(err, errlen, "params_size and state_size must be > 0", "");
    if (law->n_params < 0 || law->n_q < 0 || law->n_contact < 0 || law->n_command < 0
        || law->n_torque < 1 || law->n_diag < 0)
        return fail(err, errlen, "negative count (or n_torque < 1)", "");
    if (law->n_params > 0 && !law->params)
        return fail(err, errlen, "n_params > 0 but params is NULL", "");
    if (law->n_diag > 0 && !law->diag) return fail(err, errlen, "n_diag > 0 but diag is NULL", "");
    if (law->n_command > 0 && !law->command_names)
        return fail(err, errlen, "n_command > 0 but command_names is NULL", "");
    memset(c, 0, sizeof *c);
    size_t reals = 0, ints = 0;
    for (int32_t i = 0; i < law->n_params; i++) {
        const QcParam *p = &law->params[i];
        snprintf(detail, sizeof detail, " (parameter %ld, %s)", (long)i,
                 p->name ? p->name : "NULL");
        if (!p->name || !p->name[0]) return fail(err, errlen, "a parameter has no name", detail);
        if (!param_kind_ok(p->kind)) return fail(err, errlen, "unknown kind", detail);
        size_t width = p->kind == QC_REAL ? sizeof(double) : sizeof(int32_t);
        if (p->offset > law->params_size || law->params_size - p->offset < width)
            return fail(err, errlen, "offset outside params_size", detail);
        if (p->offset % width != 0) return fail(err, errlen, "offset not aligned", detail);
        if (p->kind == QC_CHOICE) {
            if (!p->choices || p->n_choices < 1)
                return fail(err, errlen, "a QC_CHOICE parameter without choices", detail);
            for (int32_t k = 0; k < p->n_choices; k++)
                if (!p->choices[k]) return fail(err, errlen, "a choice is NULL", detail);
        }
        if (p->kind == QC_REAL) reals++;
        else ints++;
    }
    for (int32_t i = 0; i < law->n_diag; i++) {
        const QcDiag *d = &law->diag[i];
        snprintf(detail, sizeof detail, " (diagnostic %ld)", (long)i);
        if (!d->name || !d->name[0]) return fail(err, errlen, "a diagnostic has no name", detail);
        if (d->kind != QC_REAL && d->kind != QC_INTEGER)
            return fail(err, errlen, "a diagnostic's kind must be QC_REAL or QC_INTEGER", detail);
    }
    for (int32_t i = 0; i < law->n_command; i++)
        if (!law->command_names[i] || !law->command_names[i][0])
            return fail(err, errlen, "a command has no name", "");
    size_t nq = (size_t)law->n_q;
    c->q_at = reals;
    c->dq_at = c->q_at + nq;
    c->command_at = c->dq_at + nq;
    c->torque_at = c->command_at + (size_t)law->n_command;
    c->diag_at = c->torque_at + (size_t)law->n_torque;
    c->n_reals = c->diag_at + (size_t)law->n_diag;
    c->contact_at = ints;
    c->n_ints = ints + (size_t)law->n_contact;
    c->n_vars = (size_t)law->n_params + 2 * nq + (size_t)law->n_contact + (size_t)law->n_torque
                + (size_t)law->n_command + (size_t)law->n_diag;
    return 0;
}

static int set_name(QclVar *v, const char *base, size_t element, char *err, size_t errlen) {
    int w = element ? snprintf(v->name, sizeof v->name, "%s[%lu]", base, (unsigned long)element)
                    : snprintf(v->name, sizeof v->name, "%s", base);
    if (w < 0 || (size_t)w >= sizeof v->name)
        return fail(err, errlen, "a variable name is too long: ", base);
    return 0;
}

static void kinds(QclVar *v, int type, int causality, int variability, int initial, int role,
                  size_t index, int store, size_t slot) {
    v->type = type;
    v->causality = causality;
    v->variability = variability;
    v->initial = initial;
    v->role = role;
    v->index = index;
    v->store = store;
    v->slot = slot;
    v->unit = NULL;
    v->description = NULL;
}

/* "base[k]" -> length of base and k (k >= 1, no leading zero); 0 if `name` is no element */
static size_t element_of(const char *name, unsigned long *k) {
    size_t n = strlen(name);
    if (n < 4 || name[n - 1] != ']') return 0;
    size_t open = n - 1;
    while (open > 0 && name[open - 1] != '[') open--;
    if (open < 2) return 0; /* no '[' or an empty base */
    size_t digits = n - 1 - open;
    if (digits == 0 || digits > 9 || name[open] == '0') return 0;
    unsigned long value = 0;
    for (size_t i = open; i < n - 1; i++) {
        if (name[i] < '0' || name[i] > '9') return 0;
        value = value * 10u + (unsigned long)(name[i] - '0');
    }
    *k = value;
    return open - 1;
}

static int same_kind(const QclVar *a, const QclVar *b) {
    return a->type == b->type && a->causality == b->causality
           && a->variability == b->variability && a->initial == b->initial;
}

/* the FMI 3.0 variables of vars[0..n) into groups; returns their number */
static size_t group(const QclVar *vars, size_t n, QclGroup *groups) {
    size_t ng = 0, i = 0;
    while (i < n) {
        unsigned long k = 0;
        size_t base = element_of(vars[i].name, &k);
        size_t j = i + 1;
        if (base && k == 1) {
            for (; j < n; j++) {
                unsigned long kj = 0;
                size_t bj = element_of(vars[j].name, &kj);
                if (bj != base || strncmp(vars[j].name, vars[i].name, base) != 0
                    || kj != (unsigned long)(j - i + 1) || !same_kind(&vars[j], &vars[i]))
                    break;
            }
        }
        QclGroup *g = &groups[ng++];
        g->first = i;
        g->count = j - i;
        g->is_array = base && k == 1;
        size_t len = g->is_array ? base : strlen(vars[i].name);
        memcpy(g->name, vars[i].name, len);
        g->name[len] = '\0';
        i = j;
    }
    return ng;
}

int qcl_layout(const QcLaw *law, const QclCounts *c, QclVar *vars, QclGroup *groups,
               size_t *n_groups, char *err, size_t errlen) {
    size_t k = 0, reals = 0, ints = 0;
    for (int32_t i = 0; i < law->n_params; i++) {
        const QcParam *p = &law->params[i];
        static const int TYPE_OF_KIND[] = {QCL_REAL, QCL_INTEGER, QCL_BOOLEAN, QCL_STRING};
        int real = p->kind == QC_REAL;
        if (set_name(&vars[k], p->name, 0, err, errlen) != 0) return -1;
        kinds(&vars[k], TYPE_OF_KIND[p->kind], QCP_PARAMETER, QCP_FIXED, QCP_EXACT, QCL_PARAM,
              (size_t)i, real ? QCL_IN_REALS : QCL_IN_INTS, real ? reals++ : ints++);
        k++;
    }
    static const char *const BLOCK_NAME[] = {"q", "dq"};
    for (int b = 0; b < 2; b++)
        for (int32_t i = 0; i < law->n_q; i++, k++) {
            if (set_name(&vars[k], BLOCK_NAME[b], (size_t)i + 1, err, errlen) != 0) return -1;
            kinds(&vars[k], QCL_REAL, QCP_INPUT, QCP_CONTINUOUS, QCP_INITIAL_NONE,
                  b ? QCL_DQ : QCL_Q, (size_t)i, QCL_IN_REALS,
                  (b ? c->dq_at : c->q_at) + (size_t)i);
        }
    for (int32_t i = 0; i < law->n_contact; i++, k++) {
        if (set_name(&vars[k], "contact", (size_t)i + 1, err, errlen) != 0) return -1;
        kinds(&vars[k], QCL_BOOLEAN, QCP_INPUT, QCP_DISCRETE, QCP_INITIAL_NONE, QCL_CONTACT,
              (size_t)i, QCL_IN_INTS, c->contact_at + (size_t)i);
    }
    for (int32_t i = 0; i < law->n_torque; i++, k++) {
        if (set_name(&vars[k], "T", (size_t)i + 1, err, errlen) != 0) return -1;
        kinds(&vars[k], QCL_REAL, QCP_OUTPUT, QCP_CONTINUOUS, QCP_CALCULATED, QCL_TORQUE,
              (size_t)i, QCL_IN_REALS, c->torque_at + (size_t)i);
    }
    for (int32_t i = 0; i < law->n_command; i++, k++) {
        if (set_name(&vars[k], law->command_names[i], 0, err, errlen) != 0) return -1;
        kinds(&vars[k], QCL_REAL, QCP_INPUT, QCP_CONTINUOUS, QCP_INITIAL_NONE, QCL_COMMAND,
              (size_t)i, QCL_IN_REALS, c->command_at + (size_t)i);
    }
    for (int32_t i = 0; i < law->n_diag; i++, k++) {
        const QcDiag *d = &law->diag[i];
        int integer = d->kind == QC_INTEGER;
        if (set_name(&vars[k], d->name, 0, err, errlen) != 0) return -1;
        kinds(&vars[k], integer ? QCL_INTEGER : QCL_REAL, QCP_OUTPUT,
              integer ? QCP_DISCRETE : QCP_CONTINUOUS, QCP_CALCULATED, QCL_DIAG, (size_t)i,
              QCL_IN_REALS, c->diag_at + (size_t)i);
        vars[k].unit = d->unit;
        vars[k].description = d->description;
    }
    if (groups) {
        size_t ng = group(vars, k, groups);
        if (n_groups) *n_groups = ng;
    }
    return 0;
}
