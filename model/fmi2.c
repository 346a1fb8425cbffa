/* FMI 2.0 for any model behind the adapter contract (model_adapter.h), on the shared
 * glue (glue.h): what Model Exchange and Co-Simulation share, and Model Exchange
 * (Co-Simulation is in fmi2_cosim.c).
 *
 * Here are the FMI 2.0 calls: their arguments, get and set of each type by value
 * reference (FMI 2.0's: one per scalar, counted per type, as the glue keeps its values),
 * the importer's callbacks. The modes, range checks, FMU states, directional derivatives
 * and logging are the glue's; what the model computes comes from its adapter. The
 * variables, their value references and ranges come from the generated
 * towcable_variables.h (made from the model's variables.toml by fmu_build). A point
 * outside the model's domain returns fmi2Discard and leaves the instance as it was;
 * misuse returns fmi2Error and puts the instance in the error state. */
#include "fmi2_front.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---------------------------------------------------------------- the importer */

static void host_log(const Instance *c, Status status, const char *category, const char *message)
{
    const Fmi2Instance *f = (const Fmi2Instance *)c;
    if (f->cb.logger) f->cb.logger(f->cb.componentEnvironment, c->name, (fmi2Status)status, category, "%s", message);
}

static void *host_allocate(const Instance *c, size_t n, size_t size)
{
    return ((const Fmi2Instance *)c)->cb.allocateMemory(n, size);
}

static void host_release(const Instance *c, void *p) { ((const Fmi2Instance *)c)->cb.freeMemory(p); }

/* A Model-Exchange function's checks: the instance's interface, then its mode. */
static int me_allowed(Instance *c, const char *function, int modes)
{
    return of_interface(c, function, INTERFACE_ME) && allowed(c, function, modes);
}

/* ---------------------------------------------------------------- common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = (Instance *)comp;
    (void)nCategories;
    (void)categories;
    if (!allowed(c, "fmi2SetDebugLogging", MODES_ANY)) return fmi2Error;
    c->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    static const Host host = {host_log, host_allocate, host_release};
    Fmi2Instance *f;
    (void)resourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if ((fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) || !fmuGUID ||
        strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                              "logStatusError",
                              fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation
                                  ? "fmuType must be fmi2ModelExchange or fmi2CoSimulation"
                                  : "the GUID does not match this FMU's modelDescription.xml");
        return NULL;
    }
    f = (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance));
    if (!f) return NULL;
    f->cb = *functions;
    instance_init(&f->core, instanceName, fmuType == fmi2ModelExchange ? INTERFACE_ME : INTERFACE_CS, host,
                  loggingOn);
    return f;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Fmi2Instance *f = (Fmi2Instance *)comp;
    if (!f) return;
    instance_release(&f->core);
    f->cb.freeMemory(f);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) return (fmi2Status)fail(c, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    if (toleranceDefined && c->type == INTERFACE_CS && !(tolerance > 0.0 && tolerance < 1.0))
        return (fmi2Status)fail(c, "fmi2SetupExperiment: tolerance = %g is not allowed: the embedded solver's "
                                   "relative tolerance must be in (0, 1)", tolerance);
    c->data.time = startTime;
    c->data.tolerance_defined = toleranceDefined != fmi2False;
    c->data.tolerance = tolerance;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    enter_mode(c, MODE_INITIALIZATION);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    return (fmi2Status)exit_initialization(c);
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (c && c->data.mode == MODE_ERROR) return fmi2OK; /* an importer may terminate after an error: it stays there */
    if (!allowed(c, "fmi2Terminate", MODES_RUNNING | MODE_STEP_COMPLETE | MODE_STEP_FAILED)) return fmi2Error;
    enter_mode(c, MODE_TERMINATED);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Reset", MODES_ANY)) return fmi2Error;
    set_defaults(&c->data);
    forget_jacobian(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------- get */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetReal", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2GetReal: null argument");
    for (k = 0; k < nvr; k++) {
        int kind;
        Status s;
        if (bad_vr(c, "fmi2GetReal", vr[k], N_REALS)) return fmi2Error;
        kind = REAL_VARS[vr[k]].kind;
        if ((kind == KIND_OUTPUT || kind == KIND_DERIVATIVE) && (s = update(c)) != GLUE_OK) return (fmi2Status)s;
        value[k] = c->data.v.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetInteger", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2GetInteger: null argument");
    for (k = 0; k < nvr; k++) {
        if (bad_vr(c, "fmi2GetInteger", vr[k], N_INTEGERS)) return fmi2Error;
        value[k] = c->data.v.i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetBoolean", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2GetBoolean: null argument");
    for (k = 0; k < nvr; k++) {
        if (bad_vr(c, "fmi2GetBoolean", vr[k], N_BOOLEANS)) return fmi2Error;
        value[k] = c->data.v.b[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2GetString", MODES_GET)) return fmi2Error;
    if (nvr > 0) return (fmi2Status)fail(c, "fmi2GetString: this FMU has no String variables");
    return fmi2OK;
}

/* ---------------------------------------------------------------- set */

/* Every value of a set call is checked before any is set, so a refused call leaves
 * the instance as it was. */

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    Status s;
    if (!allowed(c, "fmi2SetReal", MODES_SET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2SetReal: null argument");
    for (k = 0; k < nvr; k++)
        if ((s = check_set(c, "fmi2SetReal", REAL_VARS, N_REALS, vr[k], &value[k])) != GLUE_OK) return (fmi2Status)s;
    for (k = 0; k < nvr; k++) c->data.v.r[vr[k]] = value[k];
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    Status s;
    if (!allowed(c, "fmi2SetInteger", MODES_SET & ~MODE_CONTINUOUS)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2SetInteger: null argument");
    for (k = 0; k < nvr; k++) {
        double x = (double)value[k];
        if ((s = check_set(c, "fmi2SetInteger", INTEGER_VARS, N_INTEGERS, vr[k], &x)) != GLUE_OK)
            return (fmi2Status)s;
    }
    for (k = 0; k < nvr; k++) c->data.v.i[vr[k]] = value[k];
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    Status s;
    if (!allowed(c, "fmi2SetBoolean", MODES_SET & ~MODE_CONTINUOUS)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)fail(c, "fmi2SetBoolean: null argument");
    for (k = 0; k < nvr; k++)
        if ((s = check_set(c, "fmi2SetBoolean", BOOLEAN_VARS, N_BOOLEANS, vr[k], NULL)) != GLUE_OK)
            return (fmi2Status)s;
    for (k = 0; k < nvr; k++) c->data.v.b[vr[k]] = value[k] != fmi2False;
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2SetString", MODES_SET & ~MODE_CONTINUOUS)) return fmi2Error;
    if (nvr > 0) return (fmi2Status)fail(c, "fmi2SetString: this FMU has no String variables");
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    void *s;
    if (!allowed(c, "fmi2GetFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return (fmi2Status)fail(c, "fmi2GetFMUstate: null argument");
    s = *FMUstate;
    if (!s) {
        s = c->host.allocate(c, 1, snapshot_size());
        if (!s) return (fmi2Status)fail(c, "fmi2GetFMUstate: out of memory");
    }
    snapshot_take(c, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    char why[512];
    if (!allowed(c, "fmi2SetFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return (fmi2Status)fail(c, "fmi2SetFMUstate: null argument");
    if (snapshot_problem(c, FMUstate, why, sizeof why)) return (fmi2Status)fail(c, "fmi2SetFMUstate: %s", why);
    snapshot_restore(c, FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2FreeFMUstate", MODES_ANY)) return fmi2Error;
    if (FMUstate && *FMUstate) {
        c->host.release(c, *FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *c = (Instance *)comp;
    (void)FMUstate;
    if (!allowed(c, "fmi2SerializedFMUstateSize", MODES_ANY)) return fmi2Error;
    if (!size) return (fmi2Status)fail(c, "fmi2SerializedFMUstateSize: null argument");
    *size = snapshot_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)comp;
    char why[512];
    if (!allowed(c, "fmi2SerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return (fmi2Status)fail(c, "fmi2SerializeFMUstate: null argument");
    if (snapshot_header_problem(c, FMUstate, why, sizeof why))
        return (fmi2Status)fail(c, "fmi2SerializeFMUstate: %s", why);
    if (!serializedState || size < snapshot_size())
        return (fmi2Status)fail(c, "fmi2SerializeFMUstate: the buffer holds %u bytes, a state %u", (unsigned)size,
                                (unsigned)snapshot_size());
    memcpy(serializedState, FMUstate, snapshot_size());
    return fmi2OK;
}

/* A serialized state is untrusted data: every field is checked before it is taken. */
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    char why[512];
    if (!allowed(c, "fmi2DeSerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!serializedState || !FMUstate) return (fmi2Status)fail(c, "fmi2DeSerializeFMUstate: null argument");
    if (size != snapshot_size())
        return (fmi2Status)fail(c, "fmi2DeSerializeFMUstate: size = %u is not allowed: a serialized state of this "
                                   "FMU has %u bytes", (unsigned)size, (unsigned)snapshot_size());
    if (serialized_problem(c, serializedState, why, sizeof why))
        return (fmi2Status)fail(c, "fmi2DeSerializeFMUstate: %s", why);
    if (!*FMUstate) {
        *FMUstate = c->host.allocate(c, 1, snapshot_size());
        if (!*FMUstate) return (fmi2Status)fail(c, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, serializedState, snapshot_size());
    return fmi2OK;
}

/* ---------------------------------------------------------------- derivatives */

/* Whether vr cannot be an unknown of a directional derivative (then the instance says
 * why and is in the error state). */
static int bad_unknown(Instance *c, fmi2ValueReference vr)
{
    if (bad_vr(c, "fmi2GetDirectionalDerivative", vr, N_REALS)) return 1;
    if (REAL_VARS[vr].kind != KIND_PARAMETER) return 0;
    fail(c, "fmi2GetDirectionalDerivative: %s is a parameter, not an unknown", REAL_VARS[vr].name);
    return 1;
}

/* A unit seed on one known: a column, as an importer that builds the Jacobian column by
 * column asks for; the other columns will follow at this point. */
static int asks_a_column(size_t nKnown, const fmi2Real dvKnown[])
{
    return nKnown == 1 && dvKnown[0] == 1.0;
}

/* An unknown that is a state or an input is its seed (see directional_derivative). */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    double seed[N_KNOWNS] = {0};
    size_t k;
    if (!allowed(c, "fmi2GetDirectionalDerivative", MODES_GET)) return fmi2Error;
    if (c->type == INTERFACE_CS)
        return (fmi2Status)fail(c, "fmi2GetDirectionalDerivative: not provided in Co-Simulation "
                                   "(providesDirectionalDerivative=\"false\" there)");
    if (!PROVIDES_DIRECTIONAL_DERIVATIVE)
        return (fmi2Status)fail(c, "fmi2GetDirectionalDerivative: this FMU does not provide directional derivatives "
                                   "(providesDirectionalDerivative=\"false\"); approximate them by finite differences");
    if ((nKnown > 0 && (!vKnown_ref || !dvKnown)) || (nUnknown > 0 && (!vUnknown_ref || !dvUnknown)))
        return (fmi2Status)fail(c, "fmi2GetDirectionalDerivative: null argument");
    for (k = 0; k < nKnown; k++) {
        fmi2ValueReference v = vKnown_ref[k];
        if (bad_vr(c, "fmi2GetDirectionalDerivative", v, N_REALS)) return fmi2Error;
        if (!is_known(v))
            return (fmi2Status)fail(c, "fmi2GetDirectionalDerivative: %s is not a state or an input",
                                    REAL_VARS[v].name);
        seed[known_index(v)] += dvKnown[k];
    }
    for (k = 0; k < nUnknown; k++)
        if (bad_unknown(c, vUnknown_ref[k])) return fmi2Error;
    return (fmi2Status)directional_derivative(c, "fmi2GetDirectionalDerivative", seed,
                                              asks_a_column(nKnown, dvKnown) ? known_index(vKnown_ref[0]) : -1,
                                              vUnknown_ref, nUnknown, dvUnknown);
}

/* ---------------------------------------------------------------- model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2EnterEventMode", MODES_RUNNING)) return fmi2Error;
    enter_mode(c, MODE_EVENT);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    Instance *c = (Instance *)comp;
    int states_changed = 0;
    Status s;
    if (!me_allowed(c, "fmi2NewDiscreteStates", MODE_EVENT)) return fmi2Error;
    if (!info) return (fmi2Status)fail(c, "fmi2NewDiscreteStates: null argument");
    if ((s = event_update(c, &states_changed)) != GLUE_OK) return (fmi2Status)s;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = states_changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2EnterContinuousTimeMode", MODE_EVENT)) return fmi2Error;
    enter_mode(c, MODE_CONTINUOUS);
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!me_allowed(c, "fmi2CompletedIntegratorStep", MODE_CONTINUOUS)) return fmi2Error;
    if (!enterEventMode || !terminateSimulation)
        return (fmi2Status)fail(c, "fmi2CompletedIntegratorStep: null argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2SetTime", MODES_RUNNING)) return fmi2Error;
    if (!isfinite(time)) return (fmi2Status)fail(c, "fmi2SetTime: time = %g is not finite", time);
    if (time != c->data.time) point_changed(c); /* the adapter may depend on time */
    c->data.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    Status s;
    if (!me_allowed(c, "fmi2SetContinuousStates", MODE_CONTINUOUS)) return fmi2Error;
    if (nx != NX || !x)
        return (fmi2Status)fail(c, "fmi2SetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    for (k = 0; k < nx; k++)
        if ((s = check_value(c, &REAL_VARS[VR_STATES + k], x[k])) != GLUE_OK) return (fmi2Status)s;
    memcpy(&c->data.v.r[VR_STATES], x, sizeof(double) * NX);
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)comp;
    Status s;
    if (!me_allowed(c, "fmi2GetDerivatives", MODES_RUNNING | MODE_TERMINATED | MODE_ERROR)) return fmi2Error;
    if (nx != NX || !derivatives)
        return (fmi2Status)fail(c, "fmi2GetDerivatives: expected %d derivatives, got %u", NX, (unsigned)nx);
    if ((s = update(c)) != GLUE_OK) return (fmi2Status)s;
    memcpy(derivatives, &c->data.v.r[VR_DERIVATIVES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2GetEventIndicators", MODES_GET)) return fmi2Error;
    if (ni != N_EVENT_INDICATORS)
        return (fmi2Status)fail(c, "fmi2GetEventIndicators: this FMU has %d event indicators, not %u",
                                N_EVENT_INDICATORS, (unsigned)ni);
    return (fmi2Status)event_indicators(c, "fmi2GetEventIndicators", eventIndicators);
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2GetContinuousStates", MODES_GET)) return fmi2Error;
    if (nx != NX || !x)
        return (fmi2Status)fail(c, "fmi2GetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    memcpy(x, &c->data.v.r[VR_STATES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!me_allowed(c, "fmi2GetNominalsOfContinuousStates", MODES_ANY & ~MODE_INITIALIZATION)) return fmi2Error;
    if (nx != NX || !x_nominal)
        return (fmi2Status)fail(c, "fmi2GetNominalsOfContinuousStates: expected %d states", NX);
    for (k = 0; k < nx; k++) x_nominal[k] = REAL_VARS[VR_STATES + k].nominal;
    return fmi2OK;
}
