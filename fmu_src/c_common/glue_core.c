/* The version-independent half of the C FMUs' glue (see glue_core.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "glue_core.h"

/* The variable arrays, from the model's table (model_api.h). */
#define NAME_OF(name, causality, type, start, unit, min, max, deps, description) #name,
#define START_OF(name, causality, type, start, unit, min, max, deps, description) (double)(start),
#define CAUSALITY_OF(name, causality, type, start, unit, min, max, deps, description) CAUSALITY_##causality,
#define TYPE_OF(name, causality, type, start, unit, min, max, deps, description) TYPE_##type,
const char *const VARIABLE_NAMES[N_VARIABLES] = {MODEL_VARIABLES(NAME_OF)};
const double DEFAULT_VALUES[N_VARIABLES] = {MODEL_VARIABLES(START_OF)};
const int VARIABLE_CAUSALITY[N_VARIABLES] = {MODEL_VARIABLES(CAUSALITY_OF)};
const int VARIABLE_TYPE[N_VARIABLES] = {MODEL_VARIABLES(TYPE_OF)};

#define STATE_MAGIC MODEL_STATE_MAGIC
#define STATE_VERSION 3u

/* An FMU state: the model's data and the glue's, by value. */
typedef struct {
    ModelData data;
    GlueState glue;
} FullState;

/* A serialized FMU state (the same bytes for both FMI versions). */
typedef struct {
    unsigned int magic;
    unsigned int version;
    unsigned int size;
    unsigned int n_variables;
    FullState state;
} SerializedState;

const char *glue_category(GlueStatus status) {
    switch (status) {
    case GLUE_WARNING: return "logStatusWarning";
    case GLUE_DISCARD: return "logStatusDiscard";
    case GLUE_ERROR: return "logStatusError";
    case GLUE_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

void glue_log(const Instance *inst, GlueStatus status, const char *fmt, ...) {
    char buf[MODEL_MESSAGE_LEN + 512];
    va_list args;
    if (!inst || !inst->emit) return;
    /* Errors are always reported; other messages only with logging on. */
    if (status == GLUE_OK && !inst->logging_on) return;
    va_start(args, fmt);
    vsnprintf(buf, sizeof(buf), fmt, args);
    va_end(args);
    inst->emit(inst, status, glue_category(status), buf);
}

int glue_allowed(Instance *inst, const char *fn, int modes) {
    if (!inst) return 0;
    if (!(inst->glue.mode & modes)) {
        glue_log(inst, GLUE_ERROR, "%s: illegal call sequence (not allowed in the current state)", fn);
        return 0;
    }
    return 1;
}

int glue_null_arg(const Instance *inst, const char *fn, const void *p, const char *name) {
    if (p == NULL) {
        glue_log(inst, GLUE_ERROR, "%s: argument %s is NULL", fn, name);
        return 1;
    }
    return 0;
}

void glue_set_defaults(Instance *inst) {
    memset(&inst->data, 0, sizeof(inst->data));
    memcpy(inst->data.v, DEFAULT_VALUES, sizeof(DEFAULT_VALUES));
    inst->glue.time = 0.0;
    inst->glue.stop_time = 0.0;
    inst->glue.stop_time_defined = 0;
    inst->glue.mode = MODE_INSTANTIATED;
    inst->glue.refusal[0] = '\0';
    model_apply_initial_state(&inst->data, inst->glue.time);
}

int glue_init(Instance *inst, const char *instance_name, int logging_on, GlueEmit emit) {
    inst->instance_name = (char *)malloc(strlen(instance_name) + 1);
    if (!inst->instance_name) return 0;
    strcpy(inst->instance_name, instance_name);
    inst->logging_on = logging_on ? 1 : 0;
    inst->emit = emit;
    glue_set_defaults(inst);
    return 1;
}

void glue_release(Instance *inst) {
    free(inst->instance_name);
    inst->instance_name = NULL;
}

/* ---- Initialisation ------------------------------------------------------- */

GlueStatus glue_setup_experiment(Instance *inst, const char *fn, double start_time, int stop_time_defined,
                                 double stop_time) {
    if (!isfinite(start_time) || (stop_time_defined && !(stop_time >= start_time))) {
        glue_log(inst, GLUE_ERROR, "%s: invalid start %g / stop %g time", fn, start_time, stop_time);
        return GLUE_ERROR;
    }
    inst->glue.time = start_time;
    inst->glue.stop_time = stop_time;
    inst->glue.stop_time_defined = stop_time_defined ? 1 : 0;
    return GLUE_OK;
}

GlueStatus glue_exit_initialization(Instance *inst, const char *fn) {
    char msg[MODEL_MESSAGE_LEN];
    inst->glue.refusal[0] = '\0';
    if (!model_check_parameters(&inst->data, msg, sizeof(msg))) {
#if MODEL_REFUSES_PARAMETERS_AT_STEP
        /* as a pythonfmu controller: initialisation ends, every step is refused */
        glue_log(inst, GLUE_ERROR, "%s", msg);
        memcpy(inst->glue.refusal, msg, sizeof(msg));
        inst->glue.mode = MODE_STEP_COMPLETE;
        return GLUE_OK;
#else
        glue_log(inst, GLUE_ERROR, "%s: %s", fn, msg);
        return GLUE_ERROR; /* stays in initialization mode: the parameter can be corrected */
#endif
    }
    model_apply_initial_state(&inst->data, inst->glue.time);
    inst->glue.mode = MODE_STEP_COMPLETE;
    return GLUE_OK;
}

/* ---- Getting and setting values -------------------------------------------- */

static int check_references(const Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, int type) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARIABLES || VARIABLE_TYPE[vr[i]] != type) {
            glue_log(inst, GLUE_ERROR, "%s: value reference %u is not a variable of this type", fn, vr[i]);
            return 0;
        }
    }
    return 1;
}

GlueStatus glue_get_values(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, int type,
                           void *out) {
    size_t i;
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (nvr == 0) return GLUE_OK;
    if (glue_null_arg(inst, fn, vr, "vr") || glue_null_arg(inst, fn, out, "value")) return GLUE_ERROR;
    if (!check_references(inst, fn, vr, nvr, type)) return GLUE_ERROR;
    /* Before the first step the outputs are calculated from the parameters. */
    if (inst->glue.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) model_apply_initial_state(&inst->data, inst->glue.time);
    for (i = 0; i < nvr; i++) {
        if (type == TYPE_REAL) ((double *)out)[i] = inst->data.v[vr[i]];
        else ((int *)out)[i] = (int)inst->data.v[vr[i]]; /* Integers and Booleans */
    }
    return GLUE_OK;
}

GlueStatus glue_set_values(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, int type,
                           const double *values) {
    size_t i;
    if (!glue_allowed(inst, fn, MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)) return GLUE_ERROR;
    if (nvr == 0) return GLUE_OK;
    if (glue_null_arg(inst, fn, vr, "vr") || glue_null_arg(inst, fn, values, "value")) return GLUE_ERROR;
    if (!check_references(inst, fn, vr, nvr, type)) return GLUE_ERROR;
    for (i = 0; i < nvr; i++) {
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_OUTPUT) {
            glue_log(inst, GLUE_ERROR, "%s: %s is an output and cannot be set", fn, VARIABLE_NAMES[vr[i]]);
            return GLUE_ERROR;
        }
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_PARAMETER
            && !(inst->glue.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION))) {
            glue_log(inst, GLUE_ERROR, "%s: parameter %s is fixed after initialization", fn, VARIABLE_NAMES[vr[i]]);
            return GLUE_ERROR;
        }
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_INPUT && !isfinite(values[i])) {
            glue_log(inst, GLUE_ERROR, "%s: input %s = %g is not finite", fn, VARIABLE_NAMES[vr[i]], values[i]);
            return GLUE_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) inst->data.v[vr[i]] = values[i];
    return GLUE_OK;
}

/* Integers or Booleans (``type``) given as ints, stored in the table's doubles (a Boolean as 0 / 1). */
static GlueStatus set_ints(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr, const int *values,
                           int type) {
    double buf[N_VARIABLES];
    size_t i;
    if (nvr > N_VARIABLES) {
        glue_log(inst, GLUE_ERROR, "%s: %zu values for %d variables", fn, nvr, N_VARIABLES);
        return GLUE_ERROR;
    }
    if (nvr > 0 && values == NULL) return glue_set_values(inst, fn, vr, nvr, type, NULL);
    for (i = 0; i < nvr; i++) buf[i] = type == TYPE_BOOLEAN ? (values[i] ? 1.0 : 0.0) : (double)values[i];
    return glue_set_values(inst, fn, vr, nvr, type, buf);
}

GlueStatus glue_set_integers(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                             const int *values) {
    return set_ints(inst, fn, vr, nvr, values, TYPE_INTEGER);
}

GlueStatus glue_set_booleans(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                             const int *values) {
    return set_ints(inst, fn, vr, nvr, values, TYPE_BOOLEAN);
}

GlueStatus glue_no_variables(Instance *inst, const char *fn, size_t nvr) {
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (nvr > 0) {
        glue_log(inst, GLUE_ERROR, "%s: this FMU has no variables of this type", fn);
        return GLUE_ERROR;
    }
    return GLUE_OK;
}

GlueStatus glue_not_provided(Instance *inst, const char *fn, const char *why) {
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    glue_log(inst, GLUE_ERROR, "%s: %s", fn, why);
    return GLUE_ERROR;
}

/* ---- Stepping -------------------------------------------------------------- */

GlueStatus glue_do_step(Instance *inst, const char *fn, double t, double h) {
    GlueState *m;
    double end, tol, substeps;
    char msg[MODEL_MESSAGE_LEN];
    if (!glue_allowed(inst, fn, MODE_STEP_COMPLETE)) return GLUE_ERROR;
    m = &inst->glue;
    if (m->refusal[0]) {
        glue_log(inst, GLUE_ERROR, "%s; state unchanged", m->refusal);
        return GLUE_DISCARD;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        glue_log(inst, GLUE_ERROR, "%s: communication step size %g must be > 0", fn, h);
        return GLUE_ERROR;
    }
    tol = 1e-9 * (fabs(m->time) > 1.0 ? fabs(m->time) : 1.0);
    if (!isfinite(t) || fabs(t - m->time) > tol) {
        glue_log(inst, GLUE_ERROR, "%s: communication point %.17g does not match the instance time %.17g", fn, t,
                 m->time);
        return GLUE_ERROR;
    }
    end = t + h;
    if (m->stop_time_defined && end > m->stop_time + tol) {
        glue_log(inst, GLUE_ERROR, "%s: step to %.17g s would pass the stop time %.17g s", fn, end, m->stop_time);
        return GLUE_ERROR;
    }
    substeps = model_substeps(&inst->data, h);
    if (!(substeps <= MODEL_MAX_SUBSTEPS)) {
        glue_log(inst, GLUE_ERROR, "%s: a step of %g s needs %.3g internal substeps, more than the %.0e one call "
                 "may take; use shorter communication steps", fn, h, substeps, MODEL_MAX_SUBSTEPS);
        return GLUE_ERROR;
    }
    if (model_refuse_step(&inst->data, m->time, h, msg, sizeof(msg))) {
        glue_log(inst, GLUE_ERROR, "%s", msg);
        return GLUE_DISCARD;
    }
    if (!model_step(&inst->data, m->time, h)) {
        glue_log(inst, GLUE_ERROR, "%s: state became non-finite in [%.17g, %.17g] s", fn, t, end);
        m->mode = MODE_STEP_FAILED;
        return GLUE_ERROR;
    }
    /* The master's communication point, not an accumulated sum, is the time base. */
    m->time = end;
    return GLUE_OK;
}

/* ---- FMU state ------------------------------------------------------------- */

GlueStatus glue_get_state(Instance *inst, const char *fn, void **state) {
    FullState *copy;
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, state, "FMUstate")) return GLUE_ERROR;
    copy = (FullState *)(*state ? *state : malloc(sizeof(FullState)));
    if (!copy) {
        glue_log(inst, GLUE_ERROR, "%s: out of memory", fn);
        return GLUE_ERROR;
    }
    copy->data = inst->data;
    copy->glue = inst->glue;
    *state = copy;
    return GLUE_OK;
}

GlueStatus glue_set_state(Instance *inst, const char *fn, const void *state) {
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, state, "FMUstate")) return GLUE_ERROR;
    inst->data = ((const FullState *)state)->data;
    inst->glue = ((const FullState *)state)->glue;
    return GLUE_OK;
}

GlueStatus glue_free_state(Instance *inst, const char *fn, void **state) {
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, state, "FMUstate")) return GLUE_ERROR;
    free(*state);
    *state = NULL;
    return GLUE_OK;
}

GlueStatus glue_serialized_size(Instance *inst, const char *fn, const void *state, size_t *size) {
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, state, "FMUstate") || glue_null_arg(inst, fn, size, "size")) return GLUE_ERROR;
    *size = sizeof(SerializedState);
    return GLUE_OK;
}

GlueStatus glue_serialize(Instance *inst, const char *fn, const void *state, unsigned char *bytes, size_t size) {
    SerializedState s;
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, state, "FMUstate") || glue_null_arg(inst, fn, bytes, "serializedState"))
        return GLUE_ERROR;
    if (size < sizeof(SerializedState)) {
        glue_log(inst, GLUE_ERROR, "%s: buffer of %zu bytes, %zu needed", fn, size, sizeof(SerializedState));
        return GLUE_ERROR;
    }
    memset(&s, 0, sizeof(s));
    s.magic = STATE_MAGIC;
    s.version = STATE_VERSION;
    s.size = (unsigned int)sizeof(SerializedState);
    s.n_variables = N_VARIABLES;
    s.state = *(const FullState *)state;
    memcpy(bytes, &s, sizeof(s));
    return GLUE_OK;
}

GlueStatus glue_deserialize(Instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                            void **state) {
    SerializedState s;
    FullState *copy;
    if (!glue_allowed(inst, fn, ANY_MODE)) return GLUE_ERROR;
    if (glue_null_arg(inst, fn, bytes, "serializedState") || glue_null_arg(inst, fn, state, "FMUstate"))
        return GLUE_ERROR;
    if (size != sizeof(SerializedState)) {
        glue_log(inst, GLUE_ERROR, "%s: %zu bytes given, %zu expected", fn, size, sizeof(SerializedState));
        return GLUE_ERROR;
    }
    memcpy(&s, bytes, sizeof(s));
    if (s.magic != STATE_MAGIC || s.version != STATE_VERSION || s.n_variables != N_VARIABLES) {
        glue_log(inst, GLUE_ERROR, "%s: not a " MODEL_NAME " state of this version", fn);
        return GLUE_ERROR;
    }
    copy = (FullState *)(*state ? *state : malloc(sizeof(FullState)));
    if (!copy) {
        glue_log(inst, GLUE_ERROR, "%s: out of memory", fn);
        return GLUE_ERROR;
    }
    *copy = s.state;
    *state = copy;
    return GLUE_OK;
}
