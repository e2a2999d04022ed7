/* What every C model of heli-cosim provides to the shared FMI glue, and what
 * the glue derives from it.  The glue is version-independent in glue_core.c;
 * fmi2_glue.c and fmi3_glue.c are the FMI 2.0 and FMI 3.0 APIs over it, so
 * one model.h serves both FMI versions.
 *
 * A model's model.h defines MODEL_NAME, MODEL_GUID (the FMI 2.0 guid and the
 * FMI 3.0 instantiationToken), MODEL_DESCRIPTION, MODEL_SOURCE_FILES (the
 * model's own C files; the build adds the glue of each FMI version),
 * MODEL_STATE_MAGIC and its variable table MODEL_VARIABLES(X), one row per
 * variable in value-reference order:
 *
 *     X(name, causality, type, start, unit, min, max, initial_dependencies, description)
 *
 * causality: INPUT, OUTPUT or PARAMETER; type: REAL, INTEGER or BOOLEAN (FMI 2.0
 * Real / Integer / Boolean, FMI 3.0 Float64 / Int32 / Boolean; scalars only); start: a C
 * constant expression; unit, min, max: string literals ("" for none);
 * initial_dependencies: the names of the parameters an output's initial
 * value depends on, space-separated.  From this one table come the
 * value-reference enum (VR_<name>), the glue's name / default / causality /
 * type arrays, and the modelDescription.xml (heli_cosim.c_model generates it
 * through the C preprocessor), so the three cannot disagree.
 *
 * Optional, before this header: MODEL_OUTPUT_INITIAL, "calculated" (the
 * default: outputs are calculated from the parameters before the first step,
 * and the modelDescription lists them as initial unknowns) or "exact" (they
 * start at the table's start value); MODEL_REFUSES_PARAMETERS_AT_STEP 1: an
 * invalid parameter does not fail fmi*ExitInitializationMode but is logged
 * there as an error, and every step is then refused with Discard (what a
 * pythonfmu controller does; its C twin does the same).
 *
 * Then the model defines struct ModelData (its physics state; the glue keeps
 * time and the FMI state machine itself) and includes this header last. */
#ifndef MODEL_API_H
#define MODEL_API_H

#include <stddef.h>

enum { CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_PARAMETER };
enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN }; /* every value is stored as a double; Integers exactly, Booleans 0 / 1 */

#ifndef MODEL_OUTPUT_INITIAL
#define MODEL_OUTPUT_INITIAL "calculated"
#endif
#ifndef MODEL_REFUSES_PARAMETERS_AT_STEP
#define MODEL_REFUSES_PARAMETERS_AT_STEP 0
#endif
/* The longest message a model writes (model_check_parameters, model_refuse_step), with its end. */
#define MODEL_MESSAGE_LEN 2048

#define MODEL_API_VR(name, causality, type, start, unit, min, max, deps, description) VR_##name,
typedef enum { MODEL_VARIABLES(MODEL_API_VR) N_VARIABLES } ValueReference;
#undef MODEL_API_VR

typedef struct ModelData ModelData;

/* Defined by the glue from MODEL_VARIABLES, indexed by value reference. */
extern const char *const VARIABLE_NAMES[N_VARIABLES];
extern const double DEFAULT_VALUES[N_VARIABLES];
extern const int VARIABLE_CAUSALITY[N_VARIABLES];
extern const int VARIABLE_TYPE[N_VARIABLES];

/* The most internal substeps one doStep call may take (see model_substeps). */
#define MODEL_MAX_SUBSTEPS 1e6

/* Writes a message naming the invalid parameters into msg and returns 0, or
 * returns 1 when all parameters are valid.  msg has MODEL_MESSAGE_LEN bytes. */
int model_check_parameters(const ModelData *m, char *msg, size_t len);

/* Set the outputs from the parameters before the first step; ``time`` is the
 * start time [s]. */
void model_apply_initial_state(ModelData *m, double time);

/* Advance over [time, time + h] [s] with the inputs held; returns 0 when the
 * state became non-finite. */
int model_step(ModelData *m, double time, double h);

/* Writes why a step from ``time`` over h [s] with the current inputs is
 * refused into msg and returns 1 (the glue returns Discard, state unchanged),
 * or returns 0.  Called after the glue's own checks of the call. */
int model_refuse_step(const ModelData *m, double time, double h, char *msg, size_t len);

/* The largest number of internal substeps one call of model_step may take
 * for a step of h [s] with the current parameters, or 0 when the model has
 * no substeps.  The glue refuses a step that would need more than
 * MODEL_MAX_SUBSTEPS, so that one call's work stays bounded. */
double model_substeps(const ModelData *m, double h);

#endif
