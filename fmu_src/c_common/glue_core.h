/* The FMI-version-independent half of the C FMUs' glue: one instance's
 * values, time and state machine, the checks of every call, the FMU state.
 *
 * fmi2_glue.c and fmi3_glue.c are the FMI 2.0 and FMI 3.0 APIs over it: they
 * convert their arguments, name the function in every message and map the
 * GlueStatus (numerically fmi2Status and fmi3Status) back.  So the two twins
 * of a model refuse exactly the same calls with the same messages, and step
 * the same model code (model_api.h).  Nothing here is FMI-version specific and
 * nothing is global and mutable: instances are independent.
 *
 * Every function taking ``fn`` uses it as the FMI function's name in the
 * messages it logs. */
#ifndef GLUE_CORE_H
#define GLUE_CORE_H

#include <stddef.h>

#include "model.h"

/* The statuses of both FMI versions, with their values (OK .. Fatal). */
typedef enum { GLUE_OK = 0, GLUE_WARNING = 1, GLUE_DISCARD = 2, GLUE_ERROR = 3, GLUE_FATAL = 4 } GlueStatus;

/* The Co-Simulation states (FMI 2.0 section 4.2.4; FMI 3.0 section 4.2 without
 * event mode, where MODE_STEP_COMPLETE is Step Mode).  A refused call leaves
 * the state as it was; a step whose state became non-finite ends in
 * MODE_STEP_FAILED, from which only terminate, reset, free and the getters
 * lead on. */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_STEP_FAILED = 1 << 3,
    MODE_TERMINATED = 1 << 4,
} ModelMode;

#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_STEP_FAILED \
                  | MODE_TERMINATED)

/* What the glue itself keeps of an instance: time and the state machine. */
typedef struct {
    double time;           /* current communication point [s] */
    double stop_time;      /* [s], meaningful when stop_time_defined */
    int stop_time_defined;
    int mode;              /* ModelMode */
    /* Why every step is refused (MODEL_REFUSES_PARAMETERS_AT_STEP: the invalid
     * parameters found at initialisation), or "" */
    char refusal[MODEL_MESSAGE_LEN];
} GlueState;

typedef struct Instance Instance;

/* Hands one formatted message to the host's logger (each FMI version's
 * callback has its own signature; the version's glue provides this). */
typedef void (*GlueEmit)(const Instance *inst, GlueStatus status, const char *category, const char *message);

/* One instance.  A version's glue embeds it as the first member of its own
 * instance struct (which adds the host's callback), so the FMI handle points
 * at both. */
struct Instance {
    ModelData data;
    GlueState glue;
    char *instance_name;
    int logging_on;
    GlueEmit emit;
};

/* Sets up ``inst`` (name copied, defaults applied); returns 0 when out of memory. */
int glue_init(Instance *inst, const char *instance_name, int logging_on, GlueEmit emit);
/* Releases what glue_init allocated (not ``inst`` itself). */
void glue_release(Instance *inst);

/* The category name of a status ("logStatusError", ...; "logAll" for OK). */
const char *glue_category(GlueStatus status);
/* Logs a message: errors always, other statuses only with logging on. */
void glue_log(const Instance *inst, GlueStatus status, const char *fmt, ...);

/* 1 when ``inst`` is not NULL and its mode is in ``modes``; else logs an
 * illegal call sequence (when it can) and returns 0. */
int glue_allowed(Instance *inst, const char *fn, int modes);
/* 1 (after logging) when ``p`` is NULL. */
int glue_null_arg(const Instance *inst, const char *fn, const void *p, const char *name);

/* Everything back to the table's defaults, time 0, MODE_INSTANTIATED. */
void glue_set_defaults(Instance *inst);

/* The two below expect the caller to have checked the call sequence (the
 * FMI versions differ in where they are allowed). */
/* The experiment's start and optional stop time [s], checked. */
GlueStatus glue_setup_experiment(Instance *inst, const char *fn, double start_time, int stop_time_defined,
                                 double stop_time);
/* Checks the parameters; MODE_STEP_COMPLETE when they are valid. */
GlueStatus glue_exit_initialization(Instance *inst, const char *fn);

/* Getters and setters of one table type (TYPE_REAL: values are double; TYPE_INTEGER
 * and TYPE_BOOLEAN: int, a Boolean 0 or 1).  A refused call changes nothing: the whole
 * call is validated first. */
GlueStatus glue_get_values(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, int type,
                           void *out);
GlueStatus glue_set_values(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, int type,
                           const double *values);
/* Setters of integers, converted to the table's double storage. */
GlueStatus glue_set_integers(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                             const int *values);
/* Setters of Booleans (any non-zero is true), stored as 0 / 1. */
GlueStatus glue_set_booleans(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                             const int *values);
/* A getter or setter of a type the table has none of: OK for nvr = 0. */
GlueStatus glue_no_variables(Instance *inst, const char *fn, size_t nvr);
/* An optional function this FMU does not provide: logs why, returns GLUE_ERROR. */
GlueStatus glue_not_provided(Instance *inst, const char *fn, const char *why);

/* One communication step from ``t`` over ``h`` [s]: refused when h <= 0 or not
 * finite, when t is off the instance's time, when it would pass the stop time
 * or need more than MODEL_MAX_SUBSTEPS internal substeps (Error); refused with
 * Discard, state unchanged, when initialisation found invalid parameters
 * (MODEL_REFUSES_PARAMETERS_AT_STEP) or the model refuses it (model_refuse_step). */
GlueStatus glue_do_step(Instance *inst, const char *fn, double t, double h);

/* FMU state: a by-value copy of the model's and the glue's data. */
GlueStatus glue_get_state(Instance *inst, const char *fn, void **state);
GlueStatus glue_set_state(Instance *inst, const char *fn, const void *state);
GlueStatus glue_free_state(Instance *inst, const char *fn, void **state);
GlueStatus glue_serialized_size(Instance *inst, const char *fn, const void *state, size_t *size);
GlueStatus glue_serialize(Instance *inst, const char *fn, const void *state, unsigned char *bytes, size_t size);
GlueStatus glue_deserialize(Instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                            void **state);

#endif
