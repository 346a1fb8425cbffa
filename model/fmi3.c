/* FMI 3.0 for any model behind the adapter contract (model_adapter.h), on the shared glue
 * (glue.h): Model Exchange and Co-Simulation (without event mode: the embedded solver
 * handles the model's events inside the step, glue_solver.c).
 *
 * Here are the FMI 3.0 calls: their arguments, the importer's logger, and get and set
 * by FMI 3.0 value reference. A value reference names a variable, a scalar or an array
 * (FMI3_VARS, generated from the model's table: the run of the glue's scalars it holds),
 * and a call's values are the elements of its variables in turn; 0 is time, and a model
 * with events has the array of its event indicators. The modes, range checks, FMU states,
 * directional derivatives and logging are the glue's, as in FMI 2.0. The adjoint v^T J
 * is made from the Jacobian's exact columns, forward-mode derivatives.
 *
 * A point outside the model's domain returns fmi3Discard and leaves the instance as it
 * was; misuse returns fmi3Error and puts the instance in the error state. Types the model
 * has no variables of, clocks, configuration mode and Scheduled Execution are refused. */
#include "fmi3Functions.h"
#include "glue.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    Instance core; /* first: an fmi3Instance is a pointer to both */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
} Fmi3Instance;

/* ---------------------------------------------------------------- the importer */

static void host_log(const Instance *c, Status status, const char *category, const char *message)
{
    const Fmi3Instance *f = (const Fmi3Instance *)c;
    if (f->logger) f->logger(f->environment, (fmi3Status)status, category, message);
}

static void *host_allocate(const Instance *c, size_t n, size_t size)
{
    (void)c;
    return calloc(n, size);
}

static void host_release(const Instance *c, void *p)
{
    (void)c;
    free(p);
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, Interface type, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger)
{
    static const Host host = {host_log, host_allocate, host_release};
    Fmi3Instance *f;
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        if (logger)
            logger(environment, fmi3Error, "logStatusError",
                   "the instantiation token does not match this FMU's modelDescription.xml");
        return NULL;
    }
    f = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (!f) return NULL;
    f->environment = environment;
    f->logger = logger;
    instance_init(&f->core, instanceName, type, host, loggingOn);
    return f;
}

/* ---------------------------------------------------------------- checks */

static int me_allowed(Instance *c, const char *function, int modes)
{
    return of_interface(c, function, INTERFACE_ME) && allowed(c, function, modes);
}

/* The variable of value reference vr, which must be of one of the kinds allowed (a bit
 * each); NULL after failing, naming the function. */
static const Fmi3Variable *variable_of(Instance *c, const char *function, fmi3ValueReference vr, int kinds)
{
    if (vr >= N_FMI3_VARS) {
        fail(c, "%s: value reference %u does not exist", function, (unsigned)vr);
        return NULL;
    }
    if (!(kinds & (1 << FMI3_VARS[vr].kind))) {
        fail(c, "%s: value reference %u is not a variable of this function's type", function, (unsigned)vr);
        return NULL;
    }
    return &FMI3_VARS[vr];
}

/* Whether the call's value references are of its kinds and nValues their elements; fails if not. */
static int values_match(Instance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, int kinds,
                        const void *values, size_t nValues)
{
    size_t k, total = 0;
    if (nvr > 0 && (!vr || !values)) return fail(c, "%s: null argument", function), 0;
    for (k = 0; k < nvr; k++) {
        const Fmi3Variable *v = variable_of(c, function, vr[k], kinds);
        if (!v) return 0;
        total += v->count;
    }
    if (total != nValues)
        return fail(c, "%s: nValues = %u, but the variables asked have %u elements", function, (unsigned)nValues,
                    (unsigned)total), 0;
    return 1;
}

#define KINDS_FLOAT64 ((1 << FMI3_TIME) | (1 << FMI3_FLOAT64) | (1 << FMI3_EVENT_INDICATORS))

/* ---------------------------------------------------------------- common */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *c = (Instance *)instance;
    (void)nCategories;
    (void)categories;
    if (!allowed(c, "fmi3SetDebugLogging", MODES_ANY)) return fmi3Error;
    c->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, INTERFACE_ME, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "eventModeUsed: this FMU handles its events inside fmi3DoStep (hasEventMode=\"false\")");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, INTERFACE_CS, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU provides Model Exchange and Co-Simulation, not Scheduled Execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Fmi3Instance *f = (Fmi3Instance *)instance;
    if (!f) return;
    instance_release(&f->core);
    free(f);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *c = (Instance *)instance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi3EnterInitializationMode", MODE_INSTANTIATED)) return fmi3Error;
    if (!isfinite(startTime))
        return (fmi3Status)fail(c, "fmi3EnterInitializationMode: startTime = %g is not finite", startTime);
    if (toleranceDefined && c->type == INTERFACE_CS && !(tolerance > 0.0 && tolerance < 1.0))
        return (fmi3Status)fail(c, "fmi3EnterInitializationMode: tolerance = %g is not allowed: the embedded "
                                   "solver's relative tolerance must be in (0, 1)", tolerance);
    c->data.time = startTime;
    c->data.tolerance_defined = toleranceDefined ? 1 : 0;
    c->data.tolerance = tolerance;
    enter_mode(c, MODE_INITIALIZATION);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3ExitInitializationMode", MODE_INITIALIZATION)) return fmi3Error;
    return (fmi3Status)exit_initialization(c);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!me_allowed(c, "fmi3EnterEventMode", MODES_RUNNING)) return fmi3Error;
    enter_mode(c, MODE_EVENT);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (c && c->data.mode == MODE_ERROR) return fmi3OK; /* an importer may terminate after an error: it stays there */
    if (!allowed(c, "fmi3Terminate", MODES_RUNNING | MODE_STEP_COMPLETE | MODE_STEP_FAILED)) return fmi3Error;
    enter_mode(c, MODE_TERMINATED);
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3Reset", MODES_ANY)) return fmi3Error;
    set_defaults(&c->data);
    forget_jacobian(c);
    return fmi3OK;
}

/* ---------------------------------------------------------------- get */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    if (!allowed(c, "fmi3GetFloat64", MODES_GET)) return fmi3Error;
    if (!values_match(c, "fmi3GetFloat64", valueReferences, nValueReferences, KINDS_FLOAT64, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++) {
        const Fmi3Variable *v = &FMI3_VARS[valueReferences[k]];
        unsigned j;
        Status s;
        if (v->kind == FMI3_TIME) {
            values[at++] = c->data.time;
            continue;
        }
        if (v->kind == FMI3_EVENT_INDICATORS) {
            if ((s = event_indicators(c, "fmi3GetFloat64", &values[at])) != GLUE_OK) return (fmi3Status)s;
            at += v->count;
            continue;
        }
        for (j = 0; j < v->count; j++) {
            const int kind = REAL_VARS[v->first + j].kind;
            if ((kind == KIND_OUTPUT || kind == KIND_DERIVATIVE) && (s = update(c)) != GLUE_OK) return (fmi3Status)s;
            values[at++] = c->data.v.r[v->first + j];
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    unsigned j;
    if (!allowed(c, "fmi3GetInt32", MODES_GET)) return fmi3Error;
    if (!values_match(c, "fmi3GetInt32", valueReferences, nValueReferences, 1 << FMI3_INT32, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            values[at++] = c->data.v.i[FMI3_VARS[valueReferences[k]].first + j];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    unsigned j;
    if (!allowed(c, "fmi3GetBoolean", MODES_GET)) return fmi3Error;
    if (!values_match(c, "fmi3GetBoolean", valueReferences, nValueReferences, 1 << FMI3_BOOLEAN, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            values[at++] = c->data.v.b[FMI3_VARS[valueReferences[k]].first + j] != 0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- set */

/* Every value of a set call is checked before any is set, so a refused call leaves
 * the instance as it was; time is the independent variable, set by fmi3SetTime. */

static int sets_computed(Instance *c, const char *function, const fmi3ValueReference vr[], size_t nvr)
{
    size_t k;
    for (k = 0; k < nvr; k++)
        if (vr[k] < N_FMI3_VARS && FMI3_VARS[vr[k]].kind != FMI3_FLOAT64 && FMI3_VARS[vr[k]].kind != FMI3_INT32 &&
            FMI3_VARS[vr[k]].kind != FMI3_BOOLEAN)
            return fail(c, "%s: value reference %u is computed by the FMU and cannot be set", function,
                        (unsigned)vr[k]), 1;
    return 0;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    unsigned j;
    Status s;
    if (!allowed(c, "fmi3SetFloat64", MODES_SET)) return fmi3Error;
    if (nValueReferences > 0 && valueReferences && sets_computed(c, "fmi3SetFloat64", valueReferences, nValueReferences))
        return fmi3Error;
    if (!values_match(c, "fmi3SetFloat64", valueReferences, nValueReferences, 1 << FMI3_FLOAT64, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++, at++)
            if ((s = check_set(c, "fmi3SetFloat64", REAL_VARS, N_REALS, FMI3_VARS[valueReferences[k]].first + j,
                               &values[at])) != GLUE_OK)
                return (fmi3Status)s;
    for (k = 0, at = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            c->data.v.r[FMI3_VARS[valueReferences[k]].first + j] = values[at++];
    point_changed(c);
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    unsigned j;
    Status s;
    if (!allowed(c, "fmi3SetInt32", MODES_SET & ~MODE_CONTINUOUS)) return fmi3Error;
    if (!values_match(c, "fmi3SetInt32", valueReferences, nValueReferences, 1 << FMI3_INT32, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++, at++) {
            double x = (double)values[at];
            if ((s = check_set(c, "fmi3SetInt32", INTEGER_VARS, N_INTEGERS, FMI3_VARS[valueReferences[k]].first + j,
                               &x)) != GLUE_OK)
                return (fmi3Status)s;
        }
    for (k = 0, at = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            c->data.v.i[FMI3_VARS[valueReferences[k]].first + j] = values[at++];
    point_changed(c);
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t k, at = 0;
    unsigned j;
    Status s;
    if (!allowed(c, "fmi3SetBoolean", MODES_SET & ~MODE_CONTINUOUS)) return fmi3Error;
    if (!values_match(c, "fmi3SetBoolean", valueReferences, nValueReferences, 1 << FMI3_BOOLEAN, values, nValues))
        return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            if ((s = check_set(c, "fmi3SetBoolean", BOOLEAN_VARS, N_BOOLEANS, FMI3_VARS[valueReferences[k]].first + j,
                               NULL)) != GLUE_OK)
                return (fmi3Status)s;
    for (k = 0; k < nValueReferences; k++)
        for (j = 0; j < FMI3_VARS[valueReferences[k]].count; j++)
            c->data.v.b[FMI3_VARS[valueReferences[k]].first + j] = values[at++] ? 1 : 0;
    point_changed(c);
    return fmi3OK;
}

/* The types the model has no variables of: a call with value references is misuse. */
static fmi3Status none_of_type(fmi3Instance instance, const char *function, int modes, size_t nValueReferences)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, function, modes)) return fmi3Error;
    if (nValueReferences > 0) return (fmi3Status)fail(c, "%s: this FMU has no variables of this type", function);
    return fmi3OK;
}

#define NO_VARIABLES(Function, Type, modes)                                                                     \
    fmi3Status Function(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        Type values[], size_t nValues)                                                          \
    {                                                                                                           \
        (void)valueReferences, (void)values, (void)nValues;                                                     \
        return none_of_type(instance, #Function, modes, nValueReferences);                                      \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32, MODES_GET)
NO_VARIABLES(fmi3GetInt8, fmi3Int8, MODES_GET)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, MODES_GET)
NO_VARIABLES(fmi3GetInt16, fmi3Int16, MODES_GET)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, MODES_GET)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, MODES_GET)
NO_VARIABLES(fmi3GetInt64, fmi3Int64, MODES_GET)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, MODES_GET)
NO_VARIABLES(fmi3GetString, fmi3String, MODES_GET)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32, MODES_SET)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8, MODES_SET)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8, MODES_SET)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16, MODES_SET)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16, MODES_SET)
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32, MODES_SET)
NO_VARIABLES(fmi3SetInt64, const fmi3Int64, MODES_SET)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64, MODES_SET)
NO_VARIABLES(fmi3SetString, const fmi3String, MODES_SET)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences, (void)valueSizes, (void)values, (void)nValues;
    return none_of_type(instance, "fmi3GetBinary", MODES_GET, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences, (void)valueSizes, (void)values, (void)nValues;
    return none_of_type(instance, "fmi3SetBinary", MODES_SET, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)valueReferences, (void)values;
    return none_of_type(instance, "fmi3GetClock", MODES_GET, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)valueReferences, (void)values;
    return none_of_type(instance, "fmi3SetClock", MODES_SET, nValueReferences);
}

/* ---------------------------------------------------------------- not provided */

static fmi3Status not_provided(fmi3Instance instance, const char *function, const char *why)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, function, MODES_ANY)) return fmi3Error;
    return (fmi3Status)fail(c, "%s: %s", function, why);
}

#define NO_CLOCKS "this FMU has no clocks"

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies",
                        "not provided: the dependencies are in modelDescription.xml's ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies",
                        "not provided: the dependencies are in modelDescription.xml's ModelStructure");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

/* The clock calls of one shape: values, or counters and resolutions, per clock. */
#define NO_CLOCK_VALUES(Function, Type)                                                                         \
    fmi3Status Function(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        Type values[])                                                                          \
    {                                                                                                           \
        (void)valueReferences, (void)nValueReferences, (void)values;                                            \
        return not_provided(instance, #Function, NO_CLOCKS);                                                    \
    }
#define NO_CLOCK_FRACTIONS(Function, Type)                                                                      \
    fmi3Status Function(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        Type counters[], Type resolutions[])                                                    \
    {                                                                                                           \
        (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;                       \
        return not_provided(instance, #Function, NO_CLOCKS);                                                    \
    }

NO_CLOCK_VALUES(fmi3GetShiftDecimal, fmi3Float64)
NO_CLOCK_VALUES(fmi3SetIntervalDecimal, const fmi3Float64)
NO_CLOCK_VALUES(fmi3SetShiftDecimal, const fmi3Float64)
NO_CLOCK_FRACTIONS(fmi3GetShiftFraction, fmi3UInt64)
NO_CLOCK_FRACTIONS(fmi3SetIntervalFraction, const fmi3UInt64)
NO_CLOCK_FRACTIONS(fmi3SetShiftFraction, const fmi3UInt64)

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EvaluateDiscreteStates", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition", "this FMU provides no Scheduled Execution");
}

/* ---------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    void *s;
    if (!allowed(c, "fmi3GetFMUState", MODES_ANY)) return fmi3Error;
    if (!FMUState) return (fmi3Status)fail(c, "fmi3GetFMUState: null argument");
    s = *FMUState;
    if (!s) {
        s = c->host.allocate(c, 1, snapshot_size());
        if (!s) return (fmi3Status)fail(c, "fmi3GetFMUState: out of memory");
    }
    snapshot_take(c, s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *c = (Instance *)instance;
    char why[512];
    if (!allowed(c, "fmi3SetFMUState", MODES_ANY)) return fmi3Error;
    if (!FMUState) return (fmi3Status)fail(c, "fmi3SetFMUState: null argument");
    if (snapshot_problem(c, FMUState, why, sizeof why)) return (fmi3Status)fail(c, "fmi3SetFMUState: %s", why);
    snapshot_restore(c, FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3FreeFMUState", MODES_ANY)) return fmi3Error;
    if (FMUState && *FMUState) {
        c->host.release(c, *FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    Instance *c = (Instance *)instance;
    (void)FMUState;
    if (!allowed(c, "fmi3SerializedFMUStateSize", MODES_ANY)) return fmi3Error;
    if (!size) return (fmi3Status)fail(c, "fmi3SerializedFMUStateSize: null argument");
    *size = snapshot_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    Instance *c = (Instance *)instance;
    char why[512];
    if (!allowed(c, "fmi3SerializeFMUState", MODES_ANY)) return fmi3Error;
    if (!FMUState) return (fmi3Status)fail(c, "fmi3SerializeFMUState: null argument");
    if (snapshot_header_problem(c, FMUState, why, sizeof why))
        return (fmi3Status)fail(c, "fmi3SerializeFMUState: %s", why);
    if (!serializedState || size < snapshot_size())
        return (fmi3Status)fail(c, "fmi3SerializeFMUState: the buffer holds %u bytes, a state %u", (unsigned)size,
                                (unsigned)snapshot_size());
    memcpy(serializedState, FMUState, snapshot_size());
    return fmi3OK;
}

/* A serialized state is untrusted data: every field is checked before it is taken. */
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    char why[512];
    if (!allowed(c, "fmi3DeserializeFMUState", MODES_ANY)) return fmi3Error;
    if (!serializedState || !FMUState) return (fmi3Status)fail(c, "fmi3DeserializeFMUState: null argument");
    if (size != snapshot_size())
        return (fmi3Status)fail(c, "fmi3DeserializeFMUState: size = %u is not allowed: a serialized state of this "
                                   "FMU has %u bytes", (unsigned)size, (unsigned)snapshot_size());
    if (serialized_problem(c, serializedState, why, sizeof why))
        return (fmi3Status)fail(c, "fmi3DeserializeFMUState: %s", why);
    if (!*FMUState) {
        *FMUState = c->host.allocate(c, 1, snapshot_size());
        if (!*FMUState) return (fmi3Status)fail(c, "fmi3DeserializeFMUState: out of memory");
    }
    memcpy(*FMUState, serializedState, snapshot_size());
    return fmi3OK;
}

/* ---------------------------------------------------------------- derivatives */

/* The Real scalars of variables (their elements in turn) into scalars; each variable a
 * Float64 that is a known (a state or an input), or with knowns_only 0, any but a
 * parameter. Fails naming the function if not. */
static int scalars_of(Instance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, int knowns_only,
                      unsigned *scalars)
{
    size_t k, at = 0;
    unsigned j;
    for (k = 0; k < nvr; k++) {
        const Fmi3Variable *v = variable_of(c, function, vr[k], 1 << FMI3_FLOAT64);
        if (!v) return 0;
        for (j = 0; j < v->count; j++) {
            const unsigned r = v->first + j;
            if (knowns_only ? !is_known(r) : REAL_VARS[r].kind == KIND_PARAMETER)
                return fail(c, "%s: %s is %s", function, REAL_VARS[r].name,
                            knowns_only ? "not a state or an input" : "a parameter, not an unknown"), 0;
            scalars[at++] = r;
        }
    }
    return 1;
}

/* Elements of the variables asked: the length their seeds or sensitivities must have. */
static size_t elements(const fmi3ValueReference vr[], size_t nvr)
{
    size_t k, total = 0;
    for (k = 0; k < nvr; k++) total += vr[k] < N_FMI3_VARS ? FMI3_VARS[vr[k]].count : 0;
    return total;
}

/* What both derivative functions check first: the mode, the interface, the arguments, and
 * that the seed and the sensitivity have the elements of the knowns and the unknowns (the
 * other way round for the adjoint); the unknowns' and knowns' scalars into newly allocated
 * arrays (freed by the caller). */
static fmi3Status derivative_arguments(Instance *c, const char *function, int adjoint,
                                       const fmi3ValueReference unknowns[], size_t nUnknowns,
                                       const fmi3ValueReference knowns[], size_t nKnowns, const void *seed,
                                       size_t nSeed, const void *sensitivity, size_t nSensitivity,
                                       unsigned **unknown, size_t *nu, unsigned **known, size_t *nk)
{
    size_t n_seeded, n_sensed;
    if (!allowed(c, function, MODES_GET)) return fmi3Error;
    if (c->type == INTERFACE_CS)
        return (fmi3Status)fail(c, "%s: not provided in Co-Simulation (providesDirectionalDerivatives and "
                                   "providesAdjointDerivatives are \"false\" there)", function);
    if ((nKnowns > 0 && !knowns) || (nUnknowns > 0 && !unknowns) || !seed || !sensitivity)
        return (fmi3Status)fail(c, "%s: null argument", function);
    *nu = elements(unknowns, nUnknowns);
    *nk = elements(knowns, nKnowns);
    *unknown = (unsigned *)calloc(*nu + 1, sizeof(unsigned));
    *known = (unsigned *)calloc(*nk + 1, sizeof(unsigned));
    if (!*unknown || !*known) return (fmi3Status)fail(c, "%s: out of memory", function);
    if (!scalars_of(c, function, unknowns, nUnknowns, 0, *unknown) ||
        !scalars_of(c, function, knowns, nKnowns, 1, *known))
        return fmi3Error;
    n_seeded = adjoint ? *nu : *nk;
    n_sensed = adjoint ? *nk : *nu;
    if (nSeed != n_seeded || nSensitivity != n_sensed)
        return (fmi3Status)fail(c, "%s: nSeed = %u and nSensitivity = %u, but the %s have %u elements and the %s %u",
                                function, (unsigned)nSeed, (unsigned)nSensitivity, adjoint ? "unknowns" : "knowns",
                                (unsigned)n_seeded, adjoint ? "knowns" : "unknowns", (unsigned)n_sensed);
    return fmi3OK;
}

/* The seed on one known, 1 there and 0 elsewhere: a column of the Jacobian, as an importer
 * that builds it column by column asks; its index among the knowns, or -1. */
static int unit_seed(const unsigned known[], size_t nk, const fmi3Float64 seed[])
{
    size_t k;
    int column = -1;
    for (k = 0; k < nk; k++) {
        if (seed[k] == 0.0) continue;
        if (seed[k] != 1.0 || column >= 0) return -1;
        column = known_index(known[k]);
    }
    return column;
}

/* J v for the seed v on the knowns' elements: the unknowns' sensitivities. */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    static const char function[] = "fmi3GetDirectionalDerivative";
    Instance *c = (Instance *)instance;
    unsigned *unknown = NULL, *known = NULL;
    size_t nu = 0, nk = 0, k;
    double dense[N_KNOWNS] = {0};
    fmi3Status s = derivative_arguments(c, function, 0, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
                                        sensitivity, nSensitivity, &unknown, &nu, &known, &nk);
    if (s == fmi3OK) {
        for (k = 0; k < nk; k++) dense[known_index(known[k])] += seed[k];
        s = (fmi3Status)directional_derivative(c, function, dense, unit_seed(known, nk, seed), unknown, nu,
                                               sensitivity);
    }
    free(unknown);
    free(known);
    return s;
}

/* v^T J for the seed v on the unknowns' elements: the knowns' sensitivities, from the
 * Jacobian's exact entries (forward-mode columns), summed over the unknowns in order. */
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    static const char function[] = "fmi3GetAdjointDerivative";
    Instance *c = (Instance *)instance;
    unsigned *unknown = NULL, *known = NULL;
    double *J = NULL;
    size_t nu = 0, nk = 0, i, k;
    fmi3Status s = derivative_arguments(c, function, 1, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
                                        sensitivity, nSensitivity, &unknown, &nu, &known, &nk);
    if (s == fmi3OK && !(J = (double *)calloc(nu * nk + 1, sizeof(double))))
        s = (fmi3Status)fail(c, "%s: out of memory", function);
    if (s == fmi3OK) s = (fmi3Status)jacobian_entries(c, function, unknown, nu, known, nk, J);
    if (s == fmi3OK)
        for (k = 0; k < nk; k++) {
            double sum = 0.0;
            for (i = 0; i < nu; i++) sum += seed[i] * J[i * nk + k];
            if (!isfinite(sum)) {
                s = (fmi3Status)discard(c, "%s: the adjoint derivative by %s = %g is not finite", function,
                                        REAL_VARS[known[k]].name, sum);
                break;
            }
            sensitivity[k] = sum;
        }
    free(J);
    free(unknown);
    free(known);
    return s;
}

/* ---------------------------------------------------------------- model exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    Instance *c = (Instance *)instance;
    int states_changed = 0;
    Status s;
    if (!me_allowed(c, "fmi3UpdateDiscreteStates", MODE_EVENT)) return fmi3Error;
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return (fmi3Status)fail(c, "fmi3UpdateDiscreteStates: null argument");
    if ((s = event_update(c, &states_changed)) != GLUE_OK) return (fmi3Status)s;
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = states_changed ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!me_allowed(c, "fmi3EnterContinuousTimeMode", MODE_EVENT)) return fmi3Error;
    enter_mode(c, MODE_CONTINUOUS);
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    Instance *c = (Instance *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!me_allowed(c, "fmi3CompletedIntegratorStep", MODE_CONTINUOUS)) return fmi3Error;
    if (!enterEventMode || !terminateSimulation)
        return (fmi3Status)fail(c, "fmi3CompletedIntegratorStep: null argument");
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    Instance *c = (Instance *)instance;
    if (!me_allowed(c, "fmi3SetTime", MODES_RUNNING)) return fmi3Error;
    if (!isfinite(time)) return (fmi3Status)fail(c, "fmi3SetTime: time = %g is not finite", time);
    if (time != c->data.time) point_changed(c); /* the adapter may depend on time */
    c->data.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    Instance *c = (Instance *)instance;
    size_t k;
    Status s;
    if (!me_allowed(c, "fmi3SetContinuousStates", MODE_CONTINUOUS)) return fmi3Error;
    if (nContinuousStates != NX || !continuousStates)
        return (fmi3Status)fail(c, "fmi3SetContinuousStates: expected %d states, got %u", NX,
                                (unsigned)nContinuousStates);
    for (k = 0; k < nContinuousStates; k++)
        if ((s = check_value(c, &REAL_VARS[VR_STATES + k], continuousStates[k])) != GLUE_OK) return (fmi3Status)s;
    memcpy(&c->data.v.r[VR_STATES], continuousStates, sizeof(double) * NX);
    point_changed(c);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    Instance *c = (Instance *)instance;
    Status s;
    if (!me_allowed(c, "fmi3GetContinuousStateDerivatives", MODES_RUNNING | MODE_TERMINATED | MODE_ERROR))
        return fmi3Error;
    if (nContinuousStates != NX || !derivatives)
        return (fmi3Status)fail(c, "fmi3GetContinuousStateDerivatives: expected %d derivatives, got %u", NX,
                                (unsigned)nContinuousStates);
    if ((s = update(c)) != GLUE_OK) return (fmi3Status)s;
    memcpy(derivatives, &c->data.v.r[VR_DERIVATIVES], sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    Instance *c = (Instance *)instance;
    if (!me_allowed(c, "fmi3GetEventIndicators", MODES_GET)) return fmi3Error;
    if (nEventIndicators != N_EVENT_INDICATORS)
        return (fmi3Status)fail(c, "fmi3GetEventIndicators: this FMU has %d event indicators, not %u",
                                N_EVENT_INDICATORS, (unsigned)nEventIndicators);
    return (fmi3Status)event_indicators(c, "fmi3GetEventIndicators", eventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Instance *c = (Instance *)instance;
    if (!me_allowed(c, "fmi3GetContinuousStates", MODES_GET)) return fmi3Error;
    if (nContinuousStates != NX || !continuousStates)
        return (fmi3Status)fail(c, "fmi3GetContinuousStates: expected %d states, got %u", NX,
                                (unsigned)nContinuousStates);
    memcpy(continuousStates, &c->data.v.r[VR_STATES], sizeof(double) * NX);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    Instance *c = (Instance *)instance;
    size_t k;
    if (!me_allowed(c, "fmi3GetNominalsOfContinuousStates", MODES_ANY & ~MODE_INITIALIZATION)) return fmi3Error;
    if (nContinuousStates != NX || !nominals)
        return (fmi3Status)fail(c, "fmi3GetNominalsOfContinuousStates: expected %d states", NX);
    for (k = 0; k < nContinuousStates; k++) nominals[k] = REAL_VARS[VR_STATES + k].nominal;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3GetNumberOfEventIndicators", MODES_ANY)) return fmi3Error;
    if (!nEventIndicators) return (fmi3Status)fail(c, "fmi3GetNumberOfEventIndicators: null argument");
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3GetNumberOfContinuousStates", MODES_ANY)) return fmi3Error;
    if (!nContinuousStates) return (fmi3Status)fail(c, "fmi3GetNumberOfContinuousStates: null argument");
    *nContinuousStates = NX;
    return fmi3OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return not_provided(instance, "fmi3EnterStepMode",
                        "this FMU has no event mode in Co-Simulation (hasEventMode=\"false\"): it is in step mode "
                        "after initialization");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    Instance *c = (Instance *)instance;
    (void)valueReferences, (void)orders, (void)values, (void)nValues;
    if (!of_interface(c, "fmi3GetOutputDerivatives", INTERFACE_CS) ||
        !allowed(c, "fmi3GetOutputDerivatives", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR))
        return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    return (fmi3Status)fail(c, "fmi3GetOutputDerivatives: this FMU provides no output derivatives "
                               "(maxOutputDerivativeOrder=\"0\")");
}

/* The step with its events handled inside: never an event for the importer to handle,
 * never an early return; a step stopped short says where in lastSuccessfulTime. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *c = (Instance *)instance;
    Status s;
    (void)noSetFMUStatePriorToCurrentPoint; /* the instance keeps no history to free */
    if (c && (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime))
        return (fmi3Status)fail(c, "fmi3DoStep: null argument");
    s = cosimulation_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (s == GLUE_OK || s == GLUE_DISCARD) {
        *eventHandlingNeeded = fmi3False;
        *terminateSimulation = fmi3False;
        *earlyReturn = fmi3False;
        *lastSuccessfulTime = c->data.last_successful_time;
    }
    return (fmi3Status)s;
}
