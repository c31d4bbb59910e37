/* A build-time program: prints a control law's tables and its FMI variables (layout.h) as one
 * JSON object on stdout, for cosim/export/c_unit.py, which writes the model description from
 * it. Compiled with the law's sources and -DQC_LAW_GETTER=<the law's function returning its
 * QcLaw> (qc_standpd_law, ...); never shipped in an FMU.
 *
 * Exit status 0, or 1 with one line on stderr when the law's tables are not usable.
 */
#include <stdio.h>
#include <stdlib.h>

#include "layout.h"
#include "permissions.h"

#ifndef QC_LAW_GETTER
#error "compile with -DQC_LAW_GETTER=<the law's function returning its const QcLaw *>"
#endif

const QcLaw *QC_LAW_GETTER(void);

/* s as a JSON string */
static void json_string(const char *s) {
    putchar('"');
    for (const unsigned char *p = (const unsigned char *)(s ? s : ""); *p; p++) {
        if (*p == '"' || *p == '\\') printf("\\%c", *p);
        else if (*p < 0x20) printf("\\u%04x", (unsigned)*p);
        else putchar(*p);
    }
    putchar('"');
}

static void key(const char *k, int first) {
    if (!first) putchar(',');
    json_string(k);
    putchar(':');
}

int main(void) {
    const QcLaw *law = QC_LAW_GETTER();
    QclCounts c;
    char err[512];
    if (qcl_count(law, &c, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    QclVar *vars = calloc(c.n_vars ? c.n_vars : 1, sizeof *vars);
    QclGroup *groups = calloc(c.n_vars ? c.n_vars : 1, sizeof *groups);
    size_t ng = 0;
    if (!vars || !groups) {
        fprintf(stderr, "out of memory\n");
        return 1;
    }
    if (qcl_layout(law, &c, vars, groups, &ng, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    static const char *const TYPE[] = {"Real", "Integer", "Boolean", "String"};
    static const char *const VARIABILITY[] = {"constant", "fixed", "tunable", "discrete",
                                              "continuous"};
    static const char *const ROLE[] = {"parameter", "q", "dq", "contact", "torque", "command",
                                       "diagnostic"};
    putchar('{');
    key("name", 1);
    json_string(law->name);
    key("description", 0);
    json_string(law->description);
    printf(",\"api_version\":%lu,\"state_version\":%lu,\"params_size\":%lu,\"state_size\":%lu",
           (unsigned long)law->api_version, (unsigned long)law->state_version,
           (unsigned long)law->params_size, (unsigned long)law->state_size);
    printf(",\"n_q\":%ld,\"n_contact\":%ld,\"n_command\":%ld,\"n_torque\":%ld,\"n_diag\":%ld",
           (long)law->n_q, (long)law->n_contact, (long)law->n_command, (long)law->n_torque,
           (long)law->n_diag);
    key("variables", 0);
    putchar('[');
    for (size_t k = 0; k < c.n_vars; k++) {
        const QclVar *v = &vars[k];
        if (k) putchar(',');
        putchar('{');
        key("name", 1);
        json_string(v->name);
        key("type", 0);
        json_string(TYPE[v->type]);
        key("causality", 0);
        json_string(QCP_CAUSALITY_NAMES[v->causality]);
        key("variability", 0);
        json_string(VARIABILITY[v->variability]);
        key("role", 0);
        json_string(ROLE[v->role]);
        printf(",\"index\":%lu", (unsigned long)v->index);
        if (v->role == QCL_DIAG) {
            key("unit", 0);
            json_string(v->unit);
            key("description", 0);
            json_string(v->description);
        }
        if (v->type == QCL_STRING) {
            const QcParam *p = &law->params[v->index];
            key("choices", 0);
            putchar('[');
            for (int32_t i = 0; i < p->n_choices; i++) {
                if (i) putchar(',');
                json_string(p->choices[i]);
            }
            putchar(']');
        }
        putchar('}');
    }
    putchar(']');
    key("groups", 0);
    putchar('[');
    for (size_t g = 0; g < ng; g++) {
        if (g) putchar(',');
        putchar('{');
        key("name", 1);
        json_string(groups[g].name);
        printf(",\"first\":%lu,\"count\":%lu,\"is_array\":%s}", (unsigned long)groups[g].first,
               (unsigned long)groups[g].count, groups[g].is_array ? "true" : "false");
    }
    printf("]}\n");
    free(vars);
    free(groups);
    return 0;
}
