/* FMI 2.0 Co-Simulation API of the C FMUs, over the version-independent
 * glue_core.c; each FMU's model.h describes its variables and physics hooks
 * (see fmu_src/plant/sources/model.h).
 *
 * Defensive: every call checks its instance pointer, its arguments and that
 * it is legal in the current state (the state machine of FMI 2.0, section
 * 4.2.4); an illegal call returns fmi2Error with a logged message instead of
 * touching memory.  Several instances per process are independent: there is
 * no global mutable state. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "glue_core.h"

/* The core's instance, and the FMI 2.0 logger it reports to. */
typedef struct {
    Instance core; /* first: the fmi2Component points at both */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
} Fmi2Instance;

typedef char fmi2_types_match[(sizeof(fmi2ValueReference) == sizeof(unsigned int) && sizeof(fmi2Integer) == sizeof(int)
                               && sizeof(fmi2Boolean) == sizeof(int)
                               && sizeof(fmi2Real) == sizeof(double)) ? 1 : -1];

#define CORE(c) ((Instance *)(c))

static void emit(const Instance *inst, GlueStatus status, const char *category, const char *message) {
    const Fmi2Instance *self = (const Fmi2Instance *)inst;
    self->logger(self->env, inst->instance_name, (fmi2Status)status, category, "%s", message);
}

/* ---- Inquire version numbers, logging --------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    if (!glue_allowed(CORE(c), "fmi2SetDebugLogging", ANY_MODE)) return fmi2Error;
    if (nCategories > 0 && glue_null_arg(CORE(c), "fmi2SetDebugLogging", categories, "categories")) return fmi2Error;
    CORE(c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* ---- Creation and destruction ------------------------------------------ */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *inst;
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
    inst = (Fmi2Instance *)calloc(1, sizeof(Fmi2Instance));
    if (!inst) return NULL;
    inst->logger = functions->logger;
    inst->env = functions->componentEnvironment;
    if (!glue_init(&inst->core, instanceName, loggingOn, emit)) {
        free(inst);
        return NULL;
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    glue_release(CORE(c));
    free(c);
}

/* ---- Initialisation, termination, reset -------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    if (!glue_allowed(CORE(c), "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)glue_setup_experiment(CORE(c), "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!glue_allowed(CORE(c), "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    CORE(c)->glue.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (!glue_allowed(CORE(c), "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    return (fmi2Status)glue_exit_initialization(CORE(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!glue_allowed(CORE(c), "fmi2Terminate", MODE_STEP_COMPLETE | MODE_STEP_FAILED)) return fmi2Error;
    CORE(c)->glue.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!glue_allowed(CORE(c), "fmi2Reset", ANY_MODE)) return fmi2Error;
    glue_set_defaults(CORE(c));
    return fmi2OK;
}

/* ---- Getting and setting values ----------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)glue_get_values(CORE(c), "fmi2GetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return (fmi2Status)glue_get_values(CORE(c), "fmi2GetInteger", vr, nvr, TYPE_INTEGER, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)glue_set_values(CORE(c), "fmi2SetReal", vr, nvr, TYPE_REAL, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return (fmi2Status)glue_set_integers(CORE(c), "fmi2SetInteger", vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return (fmi2Status)glue_get_values(CORE(c), "fmi2GetBoolean", vr, nvr, TYPE_BOOLEAN, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return (fmi2Status)glue_no_variables(CORE(c), "fmi2GetString", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return (fmi2Status)glue_set_booleans(CORE(c), "fmi2SetBoolean", vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return (fmi2Status)glue_no_variables(CORE(c), "fmi2SetString", nvr);
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)glue_get_state(CORE(c), "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return (fmi2Status)glue_set_state(CORE(c), "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)glue_free_state(CORE(c), "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return (fmi2Status)glue_serialized_size(CORE(c), "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    return (fmi2Status)glue_serialize(CORE(c), "fmi2SerializeFMUstate", FMUstate,
                                      (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return (fmi2Status)glue_deserialize(CORE(c), "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState,
                                        size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)glue_not_provided(CORE(c), "fmi2GetDirectionalDerivative",
                                         "not provided (providesDirectionalDerivative=false)");
}

/* ---- Co-Simulation ---------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)glue_not_provided(CORE(c), "fmi2SetRealInputDerivatives",
                                         "inputs are held constant (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)glue_not_provided(CORE(c), "fmi2GetRealOutputDerivatives",
                                         "not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)glue_do_step(CORE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (!glue_allowed(CORE(c), "fmi2CancelStep", MODE_STEP_COMPLETE)) return fmi2Error;
    glue_log(CORE(c), GLUE_ERROR, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    if (!glue_allowed(CORE(c), "fmi2GetStatus", ANY_MODE)) return fmi2Error;
    glue_log(CORE(c), GLUE_DISCARD, "fmi2GetStatus: no asynchronous status");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!glue_allowed(CORE(c), "fmi2GetRealStatus", ANY_MODE)) return fmi2Error;
    if (glue_null_arg(CORE(c), "fmi2GetRealStatus", value, "value")) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = CORE(c)->glue.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    if (!glue_allowed(CORE(c), "fmi2GetIntegerStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!glue_allowed(CORE(c), "fmi2GetBooleanStatus", ANY_MODE)) return fmi2Error;
    if (glue_null_arg(CORE(c), "fmi2GetBooleanStatus", value, "value")) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    if (!glue_allowed(CORE(c), "fmi2GetStringStatus", ANY_MODE)) return fmi2Error;
    return fmi2Discard;
}
