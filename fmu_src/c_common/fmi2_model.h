/* Declarations every C model of heli-cosim provides to the shared FMI glue
 * (fmi2_glue.c).  Included at the end of each model.h, after N_VARIABLES and
 * ModelData are defined. */
#ifndef FMI2_MODEL_H
#define FMI2_MODEL_H

#include <stddef.h>

enum { CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_PARAMETER };
enum { TYPE_REAL, TYPE_INTEGER }; /* every value is stored as a double; Integers exactly */

extern const char *VARIABLE_NAMES[N_VARIABLES];
extern const double DEFAULT_VALUES[N_VARIABLES];
extern const int VARIABLE_CAUSALITY[N_VARIABLES];
extern const int VARIABLE_TYPE[N_VARIABLES];

/* Writes a message naming the first invalid parameter into msg and returns 0,
 * or returns 1 when all parameters are valid. */
int model_check_parameters(const ModelData *m, char *msg, size_t len);

/* Set the outputs from the parameters (and the start time) before the first step. */
void model_apply_initial_state(ModelData *m);

/* Advance over h [s] from m->time with the inputs held; returns 0 when the
 * state became non-finite. */
int model_step(ModelData *m, double h);

#endif
