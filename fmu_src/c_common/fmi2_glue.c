/* FMI 2.0 Co-Simulation glue shared by the C FMUs; each FMU's model.h describes
 * its variables and physics hooks (see fmu_src/plant/sources/model.h).
 *
 * Defensive: every call checks its instance pointer, its arguments and that
 * it is legal in the current state (the state machine of FMI 2.0, section
 * 4.2.4); an illegal call returns fmi2Error with a logged message instead of
 * touching memory.  Several instances per process are independent: there is
 * no global mutable state. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* The variable arrays, from the model's table (fmi2_model.h). */
#define NAME_OF(name, causality, type, start, unit, min, max, deps, description) #name,
#define START_OF(name, causality, type, start, unit, min, max, deps, description) (double)(start),
#define CAUSALITY_OF(name, causality, type, start, unit, min, max, deps, description) CAUSALITY_##causality,
#define TYPE_OF(name, causality, type, start, unit, min, max, deps, description) TYPE_##type,
const char *const VARIABLE_NAMES[N_VARIABLES] = {MODEL_VARIABLES(NAME_OF)};
const double DEFAULT_VALUES[N_VARIABLES] = {MODEL_VARIABLES(START_OF)};
const int VARIABLE_CAUSALITY[N_VARIABLES] = {MODEL_VARIABLES(CAUSALITY_OF)};
const int VARIABLE_TYPE[N_VARIABLES] = {MODEL_VARIABLES(TYPE_OF)};

/* The FMI 2.0 Co-Simulation states (section 4.2.4).  A refused call leaves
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
#define STATE_MAGIC MODEL_STATE_MAGIC
#define STATE_VERSION 2u

/* What the glue itself keeps of an instance: time and the state machine. */
typedef struct {
    double time;           /* current communication point [s] */
    double stop_time;      /* [s], meaningful when stop_time_defined */
    int stop_time_defined;
    int mode;              /* ModelMode */
} GlueState;

/* An FMU state (fmi2GetFMUstate): the model's data and the glue's, by value. */
typedef struct {
    ModelData data;
    GlueState glue;
} FullState;

typedef struct {
    ModelData data;
    GlueState glue;
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
} Instance;

typedef struct {
    unsigned int magic;
    unsigned int version;
    unsigned int size;
    unsigned int n_variables;
    FullState state;
} SerializedState;

static const char *status_category(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static void log_message(Instance *inst, fmi2Status status, const char *fmt, ...) {
    char buf[512];
    va_list args;
    if (!inst || !inst->logger) return;
    /* Errors are always reported; other messages only with logging on. */
    if (status == fmi2OK && !inst->logging_on) return;
    va_start(args, fmt);
    vsnprintf(buf, sizeof(buf), fmt, args);
    va_end(args);
    inst->logger(inst->env, inst->instance_name, status, status_category(status), "%s", buf);
}

/* Checks the pointer and the call sequence; logs and returns 0 when illegal. */
static int allowed(fmi2Component c, const char *fn, int modes) {
    Instance *inst = (Instance *)c;
    if (!inst) return 0;
    if (!(inst->glue.mode & modes)) {
        log_message(inst, fmi2Error, "%s: illegal call sequence (not allowed in the current state)", fn);
        return 0;
    }
    return 1;
}

static int null_arg(Instance *inst, const char *fn, const void *p, const char *name) {
    if (p == NULL) {
        log_message(inst, fmi2Error, "%s: argument %s is NULL", fn, name);
        return 1;
    }
    return 0;
}

static void set_defaults(Instance *inst) {
    memset(&inst->data, 0, sizeof(inst->data));
    memcpy(inst->data.v, DEFAULT_VALUES, sizeof(DEFAULT_VALUES));
    inst->glue.time = 0.0;
    inst->glue.stop_time = 0.0;
    inst->glue.stop_time_defined = 0;
    inst->glue.mode = MODE_INSTANTIATED;
    model_apply_initial_state(&inst->data, inst->glue.time);
}

/* ---- Inquire version numbers, logging --------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    (void)categories;
    if (!allowed(c, "fmi2SetDebugLogging", ANY_MODE)) return fmi2Error;
    if (nCategories > 0 && null_arg(inst, "fmi2SetDebugLogging", categories, "categories")) return fmi2Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* ---- Creation and destruction ------------------------------------------ */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    if (!instanceName || !instanceName[0]) {
        functions->logger(functions->componentEnvironment, MODEL_NAME, fmi2Error, "logStatusError",
                          "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: " MODEL_NAME " supports Co-Simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: GUID %s does not match %s", fmuGUID ? fmuGUID : "(null)",
                          MODEL_GUID);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->instance_name = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->instance_name) {
        free(inst);
        return NULL;
    }
    strcpy(inst->instance_name, instanceName);
    inst->logger = functions->logger;
    inst->env = functions->componentEnvironment;
    inst->logging_on = loggingOn ? 1 : 0;
    set_defaults(inst);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    free(inst->instance_name);
    free(inst);
}

/* ---- Initialisation, termination, reset -------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(c, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        log_message(inst, fmi2Error, "fmi2SetupExperiment: invalid start %g / stop %g time", startTime,
                    stopTime);
        return fmi2Error;
    }
    inst->glue.time = startTime;
    inst->glue.stop_time = stopTime;
    inst->glue.stop_time_defined = stopTimeDefined ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    inst->glue.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    char msg[256];
    if (!allowed(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    if (!model_check_parameters(&inst->data, msg, sizeof(msg))) {
        log_message(inst, fmi2Error, "fmi2ExitInitializationMode: %s", msg);
        return fmi2Error; /* stays in initialization mode: the parameter can be corrected */
    }
    model_apply_initial_state(&inst->data, inst->glue.time);
    inst->glue.mode = MODE_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2Terminate", MODE_STEP_COMPLETE | MODE_STEP_FAILED)) return fmi2Error;
    inst->glue.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2Reset", ANY_MODE)) return fmi2Error;
    set_defaults(inst);
    return fmi2OK;
}

/* ---- Getting and setting values ----------------------------------------- */

/* Shared by the typed getters: checks, then copies each value (all values are
 * stored as doubles, Integers exactly). */
static fmi2Status get_values(fmi2Component c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                             int type, const void *out) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (!allowed(c, fn, ANY_MODE)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (null_arg(inst, fn, vr, "vr") || null_arg(inst, fn, out, "value")) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARIABLES || VARIABLE_TYPE[vr[i]] != type) {
            log_message(inst, fmi2Error, "%s: value reference %u is not a variable of this type", fn, vr[i]);
            return fmi2Error;
        }
    }
    /* Before the first step the outputs are calculated from the parameters. */
    if (inst->glue.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) model_apply_initial_state(&inst->data, inst->glue.time);
    for (i = 0; i < nvr; i++) {
        if (type == TYPE_REAL) ((fmi2Real *)out)[i] = inst->data.v[vr[i]];
        else ((fmi2Integer *)out)[i] = (fmi2Integer)inst->data.v[vr[i]];
    }
    return fmi2OK;
}

/* Shared by the typed setters.  The whole call is validated first, so that a
 * refused call changes nothing. */
static fmi2Status set_values(fmi2Component c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                             int type, const double *values) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (!allowed(c, fn, MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (null_arg(inst, fn, vr, "vr") || null_arg(inst, fn, values, "value")) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARIABLES || VARIABLE_TYPE[vr[i]] != type) {
            log_message(inst, fmi2Error, "%s: value reference %u is not a variable of this type", fn, vr[i]);
            return fmi2Error;
        }
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_OUTPUT) {
            log_message(inst, fmi2Error, "%s: %s is an output and cannot be set", fn, VARIABLE_NAMES[vr[i]]);
            return fmi2Error;
        }
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_PARAMETER
            && !(inst->glue.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION))) {
            log_message(inst, fmi2Error, "%s: parameter %s is fixed after initialization", fn,
                        VARIABLE_NAMES[vr[i]]);
            return fmi2Error;
        }
        if (VARIABLE_CAUSALITY[vr[i]] == CAUSALITY_INPUT && !isfinite(values[i])) {
            log_message(inst, fmi2Error, "%s: input %s = %g is not finite", fn, VARIABLE_NAMES[vr[i]],
                        values[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) inst->data.v[vr[i]] = values[i];
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", vr, nvr, TYPE_INTEGER, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    double buf[N_VARIABLES];
    size_t i;
    if (nvr > N_VARIABLES) {
        log_message((Instance *)c, fmi2Error, "fmi2SetInteger: %zu values for %d variables", nvr, N_VARIABLES);
        return fmi2Error;
    }
    if (nvr > 0 && value == NULL) return set_values(c, "fmi2SetInteger", vr, nvr, TYPE_INTEGER, NULL);
    for (i = 0; i < nvr; i++) buf[i] = (double)value[i];
    return set_values(c, "fmi2SetInteger", vr, nvr, TYPE_INTEGER, buf);
}

static fmi2Status no_variables(fmi2Component c, const char *fn, size_t nvr) {
    if (!allowed(c, fn, ANY_MODE)) return fmi2Error;
    if (nvr > 0) {
        log_message((Instance *)c, fmi2Error, "%s: this FMU has no variables of this type", fn);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetString", nvr);
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    FullState *copy;
    if (!allowed(c, "fmi2GetFMUstate", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2GetFMUstate", FMUstate, "FMUstate")) return fmi2Error;
    copy = (FullState *)(*FMUstate ? *FMUstate : malloc(sizeof(FullState)));
    if (!copy) {
        log_message(inst, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    copy->data = inst->data;
    copy->glue = inst->glue;
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2SetFMUstate", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2SetFMUstate", FMUstate, "FMUstate")) return fmi2Error;
    inst->data = ((FullState *)FMUstate)->data;
    inst->glue = ((FullState *)FMUstate)->glue;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2FreeFMUstate", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2FreeFMUstate", FMUstate, "FMUstate")) return fmi2Error;
    free(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2SerializedFMUstateSize", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2SerializedFMUstateSize", FMUstate, "FMUstate")
        || null_arg(inst, "fmi2SerializedFMUstateSize", size, "size"))
        return fmi2Error;
    *size = sizeof(SerializedState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    Instance *inst = (Instance *)c;
    SerializedState s;
    if (!allowed(c, "fmi2SerializeFMUstate", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2SerializeFMUstate", FMUstate, "FMUstate")
        || null_arg(inst, "fmi2SerializeFMUstate", serializedState, "serializedState"))
        return fmi2Error;
    if (size < sizeof(SerializedState)) {
        log_message(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size,
                    sizeof(SerializedState));
        return fmi2Error;
    }
    memset(&s, 0, sizeof(s));
    s.magic = STATE_MAGIC;
    s.version = STATE_VERSION;
    s.size = (unsigned int)sizeof(SerializedState);
    s.n_variables = N_VARIABLES;
    s.state = *(FullState *)FMUstate;
    memcpy(serializedState, &s, sizeof(s));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    SerializedState s;
    FullState *copy;
    if (!allowed(c, "fmi2DeSerializeFMUstate", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2DeSerializeFMUstate", serializedState, "serializedState")
        || null_arg(inst, "fmi2DeSerializeFMUstate", FMUstate, "FMUstate"))
        return fmi2Error;
    if (size != sizeof(SerializedState)) {
        log_message(inst, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes given, %zu expected", size,
                    sizeof(SerializedState));
        return fmi2Error;
    }
    memcpy(&s, serializedState, sizeof(s));
    if (s.magic != STATE_MAGIC || s.version != STATE_VERSION || s.n_variables != N_VARIABLES) {
        log_message(inst, fmi2Error, "fmi2DeSerializeFMUstate: not a " MODEL_NAME " state of this version");
        return fmi2Error;
    }
    copy = (FullState *)(*FMUstate ? *FMUstate : malloc(sizeof(FullState)));
    if (!copy) {
        log_message(inst, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    *copy = s.state;
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (!allowed(c, "fmi2GetDirectionalDerivative", ANY_MODE)) return fmi2Error;
    log_message((Instance *)c, fmi2Error, "fmi2GetDirectionalDerivative: not provided "
                "(providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ---- Co-Simulation ---------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!allowed(c, "fmi2SetRealInputDerivatives", ANY_MODE)) return fmi2Error;
    log_message((Instance *)c, fmi2Error, "fmi2SetRealInputDerivatives: inputs are held constant "
                "(canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!allowed(c, "fmi2GetRealOutputDerivatives", ANY_MODE)) return fmi2Error;
    log_message((Instance *)c, fmi2Error, "fmi2GetRealOutputDerivatives: not provided "
                "(maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    GlueState *m;
    double end, tol, substeps;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi2DoStep", MODE_STEP_COMPLETE)) return fmi2Error;
    m = &inst->glue;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        log_message(inst, fmi2Error, "fmi2DoStep: communication step size %g must be > 0",
                    communicationStepSize);
        return fmi2Error;
    }
    tol = 1e-9 * (fabs(m->time) > 1.0 ? fabs(m->time) : 1.0);
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - m->time) > tol) {
        log_message(inst, fmi2Error, "fmi2DoStep: communication point %.17g does not match the "
                    "instance time %.17g", currentCommunicationPoint, m->time);
        return fmi2Error;
    }
    end = currentCommunicationPoint + communicationStepSize;
    if (m->stop_time_defined && end > m->stop_time + tol) {
        log_message(inst, fmi2Error, "fmi2DoStep: step to %.17g s would pass the stop time %.17g s",
                    end, m->stop_time);
        return fmi2Error;
    }
    substeps = model_substeps(&inst->data, communicationStepSize);
    if (!(substeps <= MODEL_MAX_SUBSTEPS)) {
        log_message(inst, fmi2Error, "fmi2DoStep: a step of %g s needs %.3g internal substeps, more than the "
                    "%.0e one call may take; use shorter communication steps", communicationStepSize, substeps,
                    MODEL_MAX_SUBSTEPS);
        return fmi2Error;
    }
    if (!model_step(&inst->data, m->time, communicationStepSize)) {
        log_message(inst, fmi2Error, "fmi2DoStep: state became non-finite in [%.17g, %.17g] s",
                    currentCommunicationPoint, end);
        m->mode = MODE_STEP_FAILED;
        return fmi2Error;
    }
    /* The master's communication point, not an accumulated sum, is the time base. */
    m->time = end;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (!allowed(c, "fmi2CancelStep", MODE_STEP_COMPLETE)) return fmi2Error;
    log_message((Instance *)c, fmi2Error, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    if (!allowed(c, "fmi2GetStatus", ANY_MODE)) return fmi2Error;
    log_message((Instance *)c, fmi2Discard, "fmi2GetStatus: no asynchronous status");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2GetRealStatus", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2GetRealStatus", value, "value")) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = inst->glue.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    if (!allowed(c, "fmi2GetIntegerStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (!allowed(c, "fmi2GetBooleanStatus", ANY_MODE)) return fmi2Error;
    if (null_arg(inst, "fmi2GetBooleanStatus", value, "value")) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    if (!allowed(c, "fmi2GetStringStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}
