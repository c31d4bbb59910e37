/* Prints the one permission table of our FMU binaries (fmu_shell/include/permissions.h) as
 * JSON, so the tests derive what each call in each state must answer from the table itself:
 *
 *   {"states": [[fmi2 name, fmi3 name], ...], "rules": [fmi2, fmi3],
 *    "allowed": {CALL: [state, ...]},
 *    "set": [[state, causality, variability, initial, fmi3, violation or null], ...]}
 *
 * (a NULL state name is JSON null; set: every combination in the states where sets are
 * allowed at all). */
#include <stdio.h>

#include "permissions.h"

static void name(const char *s) {
    if (s) printf("\"%s\"", s);
    else printf("null");
}

int main(void) {
    static const char *const CALLS[QCP_N_CALLS] = {
        "SET_DEBUG_LOGGING", "SETUP_EXPERIMENT", "ENTER_INITIALIZATION",
        "EXIT_INITIALIZATION", "DO_STEP", "CANCEL_STEP", "GET_STATUS", "TERMINATE", "RESET",
        "GET", "SET", "FMU_STATE"};
    printf("{\"states\": [");
    for (int s = 0; s < QCP_N_STATES; s++) {
        printf("%s[", s ? ", " : "");
        name(QCP_STATE_NAMES_FMI2[s]);
        printf(", ");
        name(QCP_STATE_NAMES_FMI3[s]);
        printf("]");
    }
    printf("], \"rules\": [\"%s\", \"%s\"], \"allowed\": {", QCP_RULES_FMI2, QCP_RULES_FMI3);
    for (int c = 0; c < QCP_N_CALLS; c++) {
        printf("%s\"%s\": [", c ? ", " : "", CALLS[c]);
        int first = 1;
        for (int s = 0; s < QCP_N_STATES; s++)
            if (qcp_allowed(c, s)) {
                printf("%s%d", first ? "" : ", ", s);
                first = 0;
            }
        printf("]");
    }
    printf("}, \"set\": [");
    int first = 1;
    for (int s = 0; s < QCP_N_STATES; s++) {
        if (!qcp_allowed(QCP_SET, s)) continue;
        for (int ca = QCP_PARAMETER; ca <= QCP_INDEPENDENT; ca++)
            for (int va = QCP_CONSTANT; va <= QCP_CONTINUOUS; va++)
                for (int in = QCP_INITIAL_NONE; in <= QCP_CALCULATED; in++)
                    for (int v3 = 0; v3 < 2; v3++) {
                        printf("%s[%d, \"%s\", %d, %d, %d, ", first ? "" : ", ", s,
                               QCP_CAUSALITY_NAMES[ca], va, in, v3);
                        name(qcp_set_violation(s, ca, va, in, v3));
                        printf("]");
                        first = 0;
                    }
    }
    printf("]}\n");
    return 0;
}
