/* What every law of controller/c/ shares besides the laws themselves: Python's float
 * semantics where they differ from plain C (min/max with NaN, %, math.hypot), one-line error
 * messages, and the checks of a parameter table (the rules of params/__init__.py: "positive",
 * "nonnegative", "any", "unit_interval", booleans and string choices).
 *
 * C99, libm only, no allocation, no mutable globals.
 */
#ifndef QC_UTIL_H
#define QC_UTIL_H

#include <stddef.h>
#include <stdint.h>

#include "qc_law.h"

/* Python's max(a, b) on floats: b if b > a else a (so max(nan, x) is nan, max(x, nan) is x) */
double qc_py_max(double a, double b);
/* Python's min(a, b) on floats: b if b < a else a */
double qc_py_min(double a, double b);
/* Python's float x % y (y != 0): fmod with the sign of y, a zero result signed as y */
double qc_py_mod(double x, double y);
/* Python 3.11's math.hypot(x, y): the scaled, compensated sum of squares with one
 * differential correction of the square root (CPython Modules/mathmodule.c vector_norm),
 * not libm's hypot (whose last bit may differ) */
double qc_py_hypot(double x, double y);

/* whether x is neither infinite nor NaN (C99 isfinite, without relying on the macro's
 * argument conversion rules) */
int qc_finite(double x);

/* shortest decimal text of x that reads back as x, like Python's repr (buf >= 32 bytes) */
void qc_format_double(char *buf, size_t len, double x);

/* write one line into err (errlen bytes, NUL-terminated when errlen > 0); returns QC_LAW_ERROR */
int qc_fail(char *err, size_t errlen, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* what a parameter entry must hold (params/__init__.py _CHECKS), besides its kind */
enum {
    QC_CHECK_NONE = 0,         /* a boolean or a choice: its kind says what it may hold */
    QC_CHECK_ANY = 1,          /* a finite number */
    QC_CHECK_POSITIVE = 2,     /* a finite number > 0 */
    QC_CHECK_NONNEGATIVE = 3,  /* a finite number >= 0 */
    QC_CHECK_UNIT_INTERVAL = 4 /* a number in [0, 1] */
};

/* the check and unit of one QcParam entry (a table parallel to the law's QcParam table,
 * generated from the same list) */
typedef struct QcCheck {
    int32_t check;
    const char *unit;
} QcCheck;

/* check every entry of a parameter table against its kind and its check; the message names
 * the entry's FMI name, its value and what was expected */
int qc_check_table(const QcParam *table, const QcCheck *checks, int32_t n, const void *params,
                   char *err, size_t errlen);

/* the value of a QC_REAL / int32_t entry of a parameter block */
double qc_real_at(const void *block, size_t offset);
int32_t qc_int_at(const void *block, size_t offset);

/* the name of the first entry of `table` whose bytes differ between two parameter blocks,
 * NULL if none does */
const char *qc_first_difference(const QcParam *table, int32_t n, const void *a, const void *b);

/* the entries of a table built from one list (see the laws' *_PARAMS macros):
 * QC_ENTRY_<kind>(struct type, member, FMI name, check or choices) */
#define QC_COUNT(a) ((int32_t)(sizeof(a) / sizeof((a)[0])))
#define QC_ENTRY_REAL(T, m, name, c) {name, QC_REAL, offsetof(T, m), NULL, 0},
#define QC_ENTRY_BOOL(T, m, name, c) {name, QC_BOOLEAN, offsetof(T, m), NULL, 0},
#define QC_ENTRY_CHOICE(T, m, name, c) {name, QC_CHOICE, offsetof(T, m), c, QC_COUNT(c)},
#define QC_CHECK_REAL(c, unit) {QC_CHECK_##c, unit},
#define QC_CHECK_BOOL(c, unit) {QC_CHECK_NONE, unit},
#define QC_CHECK_CHOICE(c, unit) {QC_CHECK_NONE, unit},
/* vectors: one entry per element, FMI names 1-based */
#define QC_VEC2(X, m, name, c, unit) \
    X(REAL, m[0], name "[1]", c, unit) X(REAL, m[1], name "[2]", c, unit)
#define QC_VEC3(X, m, name, c, unit) QC_VEC2(X, m, name, c, unit) X(REAL, m[2], name "[3]", c, unit)
#define QC_VEC12(X, m, name, c, unit)                                                        \
    QC_VEC3(X, m, name, c, unit) X(REAL, m[3], name "[4]", c, unit)                          \
    X(REAL, m[4], name "[5]", c, unit) X(REAL, m[5], name "[6]", c, unit)                    \
    X(REAL, m[6], name "[7]", c, unit) X(REAL, m[7], name "[8]", c, unit)                    \
    X(REAL, m[8], name "[9]", c, unit) X(REAL, m[9], name "[10]", c, unit)                   \
    X(REAL, m[10], name "[11]", c, unit) X(REAL, m[11], name "[12]", c, unit)

/* --- checks the laws share (the same Python schema, the same messages) --- */

/* controller/params.py LegChain: robot.<link>_com <= robot.<link>_length for the hip, the
 * thigh and the shank, in that order */
int qc_check_leg_chain(double hip_com, double hip_length, double thigh_com, double thigh_length,
                       double shank_com, double shank_length, char *err, size_t errlen);
/* controller/params.py Stance: t_min <= t_initial <= t_max, filter != 0 */
int qc_check_stance(double t_initial, double t_min, double t_max, double filter, char *err,
                    size_t errlen);
/* swing.torque_limit <= limits.torque */
int qc_check_swing_torque(double swing_limit, double limit, char *err, size_t errlen);
/* a step may come only after reset() (ready) and not before the last step's time t_prev;
 * law names the law in the message */
int qc_check_step_time(const char *law, int32_t ready, double t, double t_prev, char *err,
                       size_t errlen);
/* a state's flag member `name` holds 0 or 1 */
int qc_check_flag(const char *name, int32_t v, char *err, size_t errlen);
/* a state's copy of the parameters (`held`) equals those a fresh init made (`fresh`); a
 * nonzero pad_differs reports the block's padding when every entry is equal */
int qc_check_state_params(const QcParam *table, int32_t n, const void *held, const void *fresh,
                          int pad_differs, char *err, size_t errlen);
/* a state's derived constants (size bytes) equal those a fresh init made */
int qc_check_derived(const void *held, const void *fresh, size_t size, char *err, size_t errlen);
/* a state's phase lies in 0..n_phases-1 */
int qc_check_phase(int32_t phase, int n_phases, char *err, size_t errlen);
/* a state's stance_time is a finite time > 0 */
int qc_check_stance_time(double stance_time, char *err, size_t errlen);

/* the parameter entries two laws share because they share the Python schema
 * (controller/params.py LegChain with the body mass and gravity, Stance), in its order */
#define QC_LEG_CHAIN_PARAMS(X)                                                                \
    X(REAL, robot_body_mass, "robot.body_mass", POSITIVE, "kg")                               \
    X(REAL, robot_hip_mass, "robot.hip_mass", POSITIVE, "kg")                                 \
    X(REAL, robot_hip_length, "robot.hip_length", POSITIVE, "m")                              \
    X(REAL, robot_hip_com, "robot.hip_com", NONNEGATIVE, "m")                                 \
    X(REAL, robot_thigh_mass, "robot.thigh_mass", POSITIVE, "kg")                             \
    X(REAL, robot_thigh_length, "robot.thigh_length", POSITIVE, "m")                          \
    X(REAL, robot_thigh_com, "robot.thigh_com", NONNEGATIVE, "m")                             \
    X(REAL, robot_shank_mass, "robot.shank_mass", POSITIVE, "kg")                             \
    X(REAL, robot_shank_length, "robot.shank_length", POSITIVE, "m")                          \
    X(REAL, robot_shank_com, "robot.shank_com", NONNEGATIVE, "m")                             \
    X(REAL, robot_gravity, "robot.gravity", POSITIVE, "m/s^2")
#define QC_STANCE_PARAMS(X)                                                                   \
    X(REAL, stance_t_initial, "stance.t_initial", POSITIVE, "s")                              \
    X(REAL, stance_filter, "stance.filter", UNIT_INTERVAL, "-")                               \
    X(REAL, stance_t_min, "stance.t_min", POSITIVE, "s")                                      \
    X(REAL, stance_t_max, "stance.t_max", POSITIVE, "s")

/* a law's PARAMS and CHECKS tables from its one list (a macro of X, see above) of the
 * members of its parameter struct P */
#define QC_TABLE_ENTRY(kind, m, name, c, unit) QC_ENTRY_##kind(P, m, name, c)
#define QC_TABLE_CHECK(kind, m, name, c, unit) QC_CHECK_##kind(c, unit)
#define QC_PARAM_TABLES(LIST)                                \
    static const QcParam PARAMS[] = {LIST(QC_TABLE_ENTRY)}; \
    static const QcCheck CHECKS[] = {LIST(QC_TABLE_CHECK)}

#endif
