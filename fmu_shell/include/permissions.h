/* Which FMI call is allowed in which state, and which variable may be set when: the one
 * written permission table of all our FMU binaries. Both include this file: the Python-backed
 * binary (fmu_shell/binary/instance.c, fmi2.c, fmi3.c) and the C-law shell
 * (fmu_shell/cunit/unit.c, fmi2.c, fmi3.c); it lives beside the FMI declarations
 * (fmu_shell/include/) and every C-law FMU ships it in sources/.
 *
 * Written from the state machines of the FMI 2.0 standard (section 4.2.4, co-simulation) and
 * the FMI 3.0 standard (section 4.2, co-simulation), and matching what the Modelica
 * Association's Reference-FMUs do. One set of state codes serves both standards: FMI 2.0's
 * stepComplete is FMI 3.0's Step Mode, stepFailed is Step Discarded. The state codes are also
 * what an FMU state image of either binary records.
 *
 * Two rules that are easy to get wrong:
 *  - reads: a get of ANY variable is answered in Initialization Mode, whatever its causality
 *    (the Reference-FMUs answer them; FMI 2.0's table only promises outputs), and gets are
 *    allowed in initializationMode, stepComplete, stepFailed, stepCanceled, terminated and
 *    error (to inspect a failed instance);
 *  - writes: a set is allowed only in instantiated, initializationMode and stepComplete, and
 *    there only for the variables the standard names by causality, variability and initial
 *    (qcp_set_violation).
 * A get or set of an FMI 3.0 type the FMU has no variables of (Float32, Int8, Binary, Clock,
 * ...) follows the same rows: QCP_GET or QCP_SET, legal with no value reference.
 *
 * Self-contained C99 (static tables and static inline functions), so it can be included by any
 * translation unit; the names all start with QCP_ / qcp_.
 */
#ifndef QC_PERMISSIONS_H
#define QC_PERMISSIONS_H

/* ---------------------------------------------------------------- states */

enum {
    QCP_INSTANTIATED,
    QCP_CONFIGURATION, /* FMI 3.0 Configuration Mode: never entered (no structural parameters) */
    QCP_INIT,          /* initializationMode / Initialization Mode */
    QCP_STEP,          /* stepComplete / Step Mode */
    QCP_STEP_FAILED,   /* stepFailed / Step Discarded: a step returned Discard */
    QCP_STEP_CANCELED, /* FMI 2.0 only; never reached: no step returns fmi2Pending */
    QCP_TERMINATED,
    QCP_ERROR,
    QCP_FATAL,
    QCP_N_STATES
};

#define QCP_BIT(state) (1u << (unsigned)(state))

/* the states in each standard's words (NULL: the standard has no such state) */
static const char *const QCP_STATE_NAMES_FMI2[QCP_N_STATES] = {
    "instantiated", NULL,         "initializationMode", "stepComplete", "stepFailed",
    "stepCanceled", "terminated", "error",              "fatal"};
static const char *const QCP_STATE_NAMES_FMI3[QCP_N_STATES] = {
    "Instantiated", "Configuration Mode", "Initialization Mode", "Step Mode", "Step Discarded",
    NULL,           "Terminated",         "Error",               "Fatal"};

/* where the rules are written down, for the log messages */
#define QCP_RULES_FMI2 "FMI 2.0 section 4.2.4"
#define QCP_RULES_FMI3 "FMI 3.0 section 4.2"

/* ---------------------------------------------------------------- calls */

enum {
    QCP_SET_DEBUG_LOGGING,
    QCP_SETUP_EXPERIMENT,      /* fmi2SetupExperiment */
    QCP_ENTER_INITIALIZATION,  /* fmi2/fmi3EnterInitializationMode */
    QCP_EXIT_INITIALIZATION,
    QCP_DO_STEP,
    QCP_CANCEL_STEP,           /* fmi2CancelStep: only while a step is in progress */
    QCP_GET_STATUS,            /* fmi2Get*Status */
    QCP_TERMINATE,
    QCP_RESET,
    QCP_GET,                   /* fmi2Get*, fmi3Get* of any type */
    QCP_SET,                   /* fmi2Set*, fmi3Set* of any type; then qcp_set_violation */
    QCP_FMU_STATE,             /* get/set/free, serialized size, serialize, deserialize */
    QCP_N_CALLS
};

#define QCP_ALL_BUT_FATAL                                                                    \
    (QCP_BIT(QCP_INSTANTIATED) | QCP_BIT(QCP_CONFIGURATION) | QCP_BIT(QCP_INIT)              \
     | QCP_BIT(QCP_STEP) | QCP_BIT(QCP_STEP_FAILED) | QCP_BIT(QCP_STEP_CANCELED)             \
     | QCP_BIT(QCP_TERMINATED) | QCP_BIT(QCP_ERROR))
#define QCP_READABLE                                                                          \
    (QCP_BIT(QCP_INIT) | QCP_BIT(QCP_STEP) | QCP_BIT(QCP_STEP_FAILED)                        \
     | QCP_BIT(QCP_STEP_CANCELED) | QCP_BIT(QCP_TERMINATED) | QCP_BIT(QCP_ERROR))
#define QCP_WRITABLE (QCP_BIT(QCP_INSTANTIATED) | QCP_BIT(QCP_INIT) | QCP_BIT(QCP_STEP))

/* THE table: per call, the states it is allowed in (both standards) */
static const unsigned QCP_ALLOWED[QCP_N_CALLS] = {
    /* QCP_SET_DEBUG_LOGGING    */ QCP_ALL_BUT_FATAL,
    /* QCP_SETUP_EXPERIMENT     */ QCP_BIT(QCP_INSTANTIATED),
    /* QCP_ENTER_INITIALIZATION */ QCP_BIT(QCP_INSTANTIATED),
    /* QCP_EXIT_INITIALIZATION  */ QCP_BIT(QCP_INIT),
    /* QCP_DO_STEP              */ QCP_BIT(QCP_STEP),
    /* QCP_CANCEL_STEP          */ 0u,
    /* QCP_GET_STATUS           */ QCP_BIT(QCP_STEP) | QCP_BIT(QCP_STEP_FAILED)
                                       | QCP_BIT(QCP_STEP_CANCELED) | QCP_BIT(QCP_TERMINATED),
    /* QCP_TERMINATE            */ QCP_BIT(QCP_STEP) | QCP_BIT(QCP_STEP_FAILED),
    /* QCP_RESET                */ QCP_ALL_BUT_FATAL,
    /* QCP_GET                  */ QCP_READABLE,
    /* QCP_SET                  */ QCP_WRITABLE,
    /* QCP_FMU_STATE            */ QCP_ALL_BUT_FATAL,
};

/* 1 if `call` is allowed in `state` */
static inline int qcp_allowed(int call, int state) {
    if (call < 0 || call >= QCP_N_CALLS || state < 0 || state >= QCP_N_STATES) return 0;
    return (QCP_ALLOWED[call] & QCP_BIT(state)) != 0u;
}

/* ---------------------------------------------------------------- sets by causality */

/* causality, variability and initial codes: the numbers of fmu_shell/host.py */
enum { QCP_PARAMETER, QCP_CALCULATED_PARAMETER, QCP_INPUT, QCP_OUTPUT, QCP_LOCAL,
       QCP_INDEPENDENT };
enum { QCP_CONSTANT, QCP_FIXED, QCP_TUNABLE, QCP_DISCRETE, QCP_CONTINUOUS };
enum { QCP_INITIAL_NONE, QCP_EXACT, QCP_APPROX, QCP_CALCULATED };

static const char *const QCP_CAUSALITY_NAMES[] = {
    "parameter", "calculatedParameter", "input", "output", "local", "independent"};

/* NULL if a variable of (causality, variability, initial) may be set in `state` (a state in
 * which sets are allowed at all), else the rule that forbids it. fmi3: FMI 3.0, where inputs
 * may be set in Instantiated too (FMI 2.0: from initializationMode on). */
static inline const char *qcp_set_violation(int state, int causality, int variability,
                                            int initial, int fmi3) {
    switch (state) {
    case QCP_INSTANTIATED:
        if (variability != QCP_CONSTANT && (initial == QCP_EXACT || initial == QCP_APPROX))
            return NULL;
        if (causality == QCP_INPUT && fmi3) return NULL;
        if (fmi3)
            return "in Instantiated only inputs and variables with variability != constant "
                   "and initial = exact or approx may be set";
        return "in instantiated only variables with variability != constant and initial = "
               "exact or approx may be set (inputs from initializationMode on)";
    case QCP_INIT:
        if ((variability != QCP_CONSTANT && initial == QCP_EXACT) || causality == QCP_INPUT)
            return NULL;
        return "in initializationMode only variables with variability != constant and "
               "initial = exact, or with causality = input, may be set";
    case QCP_STEP:
        if (causality == QCP_INPUT
            || (causality == QCP_PARAMETER && variability == QCP_TUNABLE))
            return NULL;
        return "in step mode only variables with causality = input, or causality = "
               "parameter and variability = tunable, may be set";
    default:
        return "no variable may be set in this state";
    }
}

#endif
