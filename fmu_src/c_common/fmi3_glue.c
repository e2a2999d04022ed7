/* FMI 3.0 Co-Simulation API of the C FMUs, over the same version-independent
 * glue_core.c as fmi2_glue.c: the same model, the same checks, the same
 * messages (named after the FMI 3.0 function), the same FMU state bytes.
 *
 * Scalars only: every variable of the table is a Float64 (REAL), an Int32
 * (INTEGER) or a Boolean (BOOLEAN), so nValues must equal nValueReferences.  FMI 3.0 requires an
 * independent variable: ``time`` [s], the Float64 after the table
 * (VR_TIME = N_VARIABLES), read-only, the instance's communication point.  No event mode, no
 * clocks, no intermediate update, no early return, no Model Exchange: the
 * functions of those are exported (an importer may look every one up) and
 * refuse with a logged fmi3Error.  After fmi3ExitInitializationMode the
 * instance is in Step Mode.  Every call checks its instance pointer, its
 * arguments and the state machine; a NULL logMessage is allowed (FMI 3.0) and
 * silences the instance. */
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "glue_core.h"

/* The core's instance, and the FMI 3.0 callback it reports to. */
typedef struct {
    Instance core; /* first: the fmi3Instance points at both */
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
} Fmi3Instance;

typedef char fmi3_types_match[(sizeof(fmi3ValueReference) == sizeof(unsigned int) && sizeof(fmi3Int32) == sizeof(int)
                               && sizeof(fmi3Float64) == sizeof(double)) ? 1 : -1];

#define CORE(c) ((Instance *)(c))

/* The independent variable, after the table's (heli_cosim.c_model declares it so). */
#define VR_TIME ((fmi3ValueReference)N_VARIABLES)

static void emit(const Instance *inst, GlueStatus status, const char *category, const char *message) {
    const Fmi3Instance *self = (const Fmi3Instance *)inst;
    if (self->log_message) self->log_message(self->env, (fmi3Status)status, category, message);
}

static void log_before_instance(fmi3LogMessageCallback log_message, fmi3InstanceEnvironment env, const char *message) {
    if (log_message) log_message(env, fmi3Error, "logStatusError", message);
}

/* Scalars only: one value per value reference. */
static int scalar_counts(Instance *inst, const char *fn, size_t nvr, size_t nValues) {
    if (nValues != nvr) {
        glue_log(inst, GLUE_ERROR, "%s: nValues = %zu, expected %zu (every variable is a scalar)", fn, nValues, nvr);
        return 0;
    }
    return 1;
}

/* ---- Inquire version number, logging --------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    if (!glue_allowed(CORE(c), "fmi3SetDebugLogging", ANY_MODE)) return fmi3Error;
    if (nCategories > 0 && glue_null_arg(CORE(c), "fmi3SetDebugLogging", categories, "categories")) return fmi3Error;
    CORE(c)->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

/* ---- Creation and destruction ----------------------------------------------- */

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    log_before_instance(logMessage, instanceEnvironment,
                        "fmi3InstantiateModelExchange: " MODEL_NAME " supports Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Fmi3Instance *inst;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* never called: providesIntermediateUpdate = false */
    if (!instanceName || !instanceName[0]) {
        log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: missing instance name");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        log_before_instance(logMessage, instanceEnvironment,
                            "fmi3InstantiateCoSimulation: the instantiationToken does not match " MODEL_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        log_before_instance(logMessage, instanceEnvironment,
                            "fmi3InstantiateCoSimulation: " MODEL_NAME " has no event mode (hasEventMode=false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_before_instance(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: " MODEL_NAME
                            " provides no intermediate update (providesIntermediateUpdate=false)");
        return NULL;
    }
    inst = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (!inst) return NULL;
    inst->log_message = logMessage;
    inst->env = instanceEnvironment;
    if (!glue_init(&inst->core, instanceName, loggingOn, emit)) {
        free(inst);
        return NULL;
    }
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    log_before_instance(logMessage, instanceEnvironment,
                        "fmi3InstantiateScheduledExecution: " MODEL_NAME " supports Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (!c) return;
    glue_release(CORE(c));
    free(c);
}

/* ---- Initialisation, termination, reset -------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GlueStatus s;
    (void)toleranceDefined;
    (void)tolerance;
    if (!glue_allowed(CORE(c), "fmi3EnterInitializationMode", MODE_INSTANTIATED)) return fmi3Error;
    /* FMI 3.0 has no setupExperiment: the times come here. */
    s = glue_setup_experiment(CORE(c), "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime);
    if (s == GLUE_OK) CORE(c)->glue.mode = MODE_INITIALIZATION;
    return (fmi3Status)s;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    if (!glue_allowed(CORE(c), "fmi3ExitInitializationMode", MODE_INITIALIZATION)) return fmi3Error;
    return (fmi3Status)glue_exit_initialization(CORE(c), "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3EnterEventMode", "no event mode (hasEventMode=false)");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    if (!glue_allowed(CORE(c), "fmi3Terminate", MODE_STEP_COMPLETE | MODE_STEP_FAILED)) return fmi3Error;
    CORE(c)->glue.mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    if (!glue_allowed(CORE(c), "fmi3Reset", ANY_MODE)) return fmi3Error;
    glue_set_defaults(CORE(c));
    return fmi3OK;
}

/* ---- Getting and setting values ------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    if (!glue_allowed(CORE(c), "fmi3GetFloat64", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3GetFloat64", nvr, nValues)) return fmi3Error;
    if (nvr > 0 && (glue_null_arg(CORE(c), "fmi3GetFloat64", vr, "vr")
                    || glue_null_arg(CORE(c), "fmi3GetFloat64", values, "value")))
        return fmi3Error;
    for (i = 0; i < nvr && vr[i] != VR_TIME; i++) {}
    if (i == nvr) return (fmi3Status)glue_get_values(CORE(c), "fmi3GetFloat64", vr, nvr, TYPE_REAL, values);
    /* time among them (rare): one by one */
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            values[i] = CORE(c)->glue.time;
        } else {
            GlueStatus s = glue_get_values(CORE(c), "fmi3GetFloat64", &vr[i], 1, TYPE_REAL, &values[i]);
            if (s != GLUE_OK) return (fmi3Status)s;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    if (!glue_allowed(CORE(c), "fmi3GetInt32", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3GetInt32", nvr, nValues)) return fmi3Error;
    return (fmi3Status)glue_get_values(CORE(c), "fmi3GetInt32", vr, nvr, TYPE_INTEGER, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    if (!glue_allowed(CORE(c), "fmi3SetFloat64", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3SetFloat64", nvr, nValues)) return fmi3Error;
    return (fmi3Status)glue_set_values(CORE(c), "fmi3SetFloat64", vr, nvr, TYPE_REAL, values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    if (!glue_allowed(CORE(c), "fmi3SetInt32", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3SetInt32", nvr, nValues)) return fmi3Error;
    return (fmi3Status)glue_set_integers(CORE(c), "fmi3SetInt32", vr, nvr, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    size_t i;
    if (!glue_allowed(CORE(c), "fmi3GetBoolean", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3GetBoolean", nvr, nValues)) return fmi3Error;
    if (nvr > 0 && (glue_null_arg(CORE(c), "fmi3GetBoolean", vr, "vr")
                    || glue_null_arg(CORE(c), "fmi3GetBoolean", values, "value")))
        return fmi3Error;
    for (i = 0; i < nvr; i++) { /* fmi3Boolean is a bool: one at a time through the core's int */
        int flag = 0;
        GlueStatus s = glue_get_values(CORE(c), "fmi3GetBoolean", &vr[i], 1, TYPE_BOOLEAN, &flag);
        if (s != GLUE_OK) return (fmi3Status)s;
        values[i] = flag ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    int flags[N_VARIABLES];
    size_t i;
    if (!glue_allowed(CORE(c), "fmi3SetBoolean", ANY_MODE)) return fmi3Error;
    if (!scalar_counts(CORE(c), "fmi3SetBoolean", nvr, nValues)) return fmi3Error;
    if (nvr > N_VARIABLES) return (fmi3Status)glue_set_booleans(CORE(c), "fmi3SetBoolean", vr, nvr, NULL);
    if (nvr > 0 && glue_null_arg(CORE(c), "fmi3SetBoolean", values, "value")) return fmi3Error;
    for (i = 0; i < nvr; i++) flags[i] = values[i] ? 1 : 0;
    return (fmi3Status)glue_set_booleans(CORE(c), "fmi3SetBoolean", vr, nvr, flags);
}

/* The types the tables have none of. */
#define NO_VARIABLES_GETTER(T, type)                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, type values[],         \
                          size_t nValues) {                                                                  \
        (void)vr; (void)values; (void)nValues;                                                               \
        return (fmi3Status)glue_no_variables(CORE(c), "fmi3Get" #T, nvr);                                    \
    }
#define NO_VARIABLES_SETTER(T, type)                                                                         \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const type values[],   \
                          size_t nValues) {                                                                  \
        (void)vr; (void)values; (void)nValues;                                                               \
        return (fmi3Status)glue_no_variables(CORE(c), "fmi3Set" #T, nvr);                                    \
    }
#define NO_VARIABLES(T, type) NO_VARIABLES_GETTER(T, type) NO_VARIABLES_SETTER(T, type)
NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)glue_no_variables(CORE(c), "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)glue_no_variables(CORE(c), "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return (fmi3Status)glue_no_variables(CORE(c), "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return (fmi3Status)glue_no_variables(CORE(c), "fmi3SetClock", nvr);
}

/* ---- Variable dependencies, derivatives, configuration ----------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetNumberOfVariableDependencies",
                                         "not provided (the modelDescription's ModelStructure lists them)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetVariableDependencies",
                                         "not provided (the modelDescription's ModelStructure lists them)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetDirectionalDerivative",
                                         "not provided (providesDirectionalDerivatives=false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetAdjointDerivative",
                                         "not provided (providesAdjointDerivatives=false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3ExitConfigurationMode", "no structural parameters");
}

/* ---- Clocks (none) ----------------------------------------------------------------- */

#define NO_CLOCKS(fn, ...)                                                                                    \
    fmi3Status fn(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__) {                  \
        (void)vr;                                                                                             \
        return (fmi3Status)glue_no_variables(CORE(c), #fn, nvr);                                              \
    }
NO_CLOCKS(fmi3GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetShiftDecimal, fmi3Float64 shifts[])
NO_CLOCKS(fmi3GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetIntervalDecimal, const fmi3Float64 intervals[])
NO_CLOCKS(fmi3SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetShiftDecimal, const fmi3Float64 shifts[])
NO_CLOCKS(fmi3SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3EvaluateDiscreteStates",
                                         "not provided (providesEvaluateDiscreteStates=false)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3UpdateDiscreteStates", "no event mode (hasEventMode=false)");
}

/* ---- FMU state -------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return (fmi3Status)glue_get_state(CORE(c), "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    return (fmi3Status)glue_set_state(CORE(c), "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return (fmi3Status)glue_free_state(CORE(c), "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    return (fmi3Status)glue_serialized_size(CORE(c), "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    return (fmi3Status)glue_serialize(CORE(c), "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)glue_deserialize(CORE(c), "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- Model Exchange (not supported: an instance is always Co-Simulation) ------------ */

#define MODEL_EXCHANGE_ONLY "a Model Exchange function; " MODEL_NAME " is Co-Simulation only"

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3EnterContinuousTimeMode", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3CompletedIntegratorStep", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3SetTime", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3SetContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetContinuousStateDerivatives", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetEventIndicators", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetNominalsOfContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetNumberOfEventIndicators", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetNumberOfContinuousStates", MODEL_EXCHANGE_ONLY);
}

/* ---- Co-Simulation ------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3EnterStepMode",
                                         "no event mode: fmi3ExitInitializationMode leads to Step Mode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3GetOutputDerivatives",
                                         "not provided (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    GlueStatus s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!glue_allowed(CORE(c), "fmi3DoStep", MODE_STEP_COMPLETE)) return fmi3Error;
    if (glue_null_arg(CORE(c), "fmi3DoStep", eventHandlingNeeded, "eventHandlingNeeded")
        || glue_null_arg(CORE(c), "fmi3DoStep", terminateSimulation, "terminateSimulation")
        || glue_null_arg(CORE(c), "fmi3DoStep", earlyReturn, "earlyReturn")
        || glue_null_arg(CORE(c), "fmi3DoStep", lastSuccessfulTime, "lastSuccessfulTime"))
        return fmi3Error;
    s = glue_do_step(CORE(c), "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = CORE(c)->glue.time; /* the step's end, or where a refused step left it */
    return (fmi3Status)s;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return (fmi3Status)glue_not_provided(CORE(c), "fmi3ActivateModelPartition",
                                         "a Scheduled Execution function; " MODEL_NAME " is Co-Simulation only");
}
