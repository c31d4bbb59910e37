/* What the build step (cosim/export/c_unit.py) generates for one FMU, in qc_unit_config.c:
 * the model's identity, the law it wraps and the start value and bounds of every FMI 2.0
 * scalar, in value-reference order (layout.h), taken from the model description it writes,
 * so the compiled FMU starts at its description's start values.
 *
 * The shell checks at instantiation that these names are the layout's, one by one: a
 * generated file from another law or another build of the shell is refused in one line.
 */
#ifndef QC_UNIT_CONFIG_H
#define QC_UNIT_CONFIG_H

#include <stddef.h>

#include "qc_law.h"

typedef struct {
    const char *name;
    double start;        /* Real, Integer (whole) and Boolean (0 or 1) scalars */
    const char *string;  /* String scalars (a QC_CHOICE parameter): its start, else NULL */
    int has_min, has_max;
    double min, max;     /* the parameter schema's bounds (modelDescription.xml min, max) */
    int infinite_ok;     /* 1: +inf is a legal value (a schema check "..._or_inf") */
} QcuStart;

extern const char qcu_guid[];
extern const char qcu_model_identifier[];
extern const QcuStart qcu_start[];
extern const size_t qcu_n_start;
/* the law this FMU wraps */
const QcLaw *qcu_law(void);

#endif
