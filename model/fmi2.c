/* FMI 2.0 Model Exchange interface of the cable model.
 *
 * This file only adapts cable.c to the FMI calling conventions: the instance
 * state machine, value references, range checks and logging. The variables,
 * their value references and ranges come from the generated towcable_variables.h
 * (made from model/variables.toml by fmu_build). */
#include "fmi2Functions.h"
#include "towcable_variables.h"
#include "cable.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define NX CABLE_NX(TOWCABLE_N_LINKS)

typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS = 1 << 3,
    MODE_TERMINATED = 1 << 4,
    MODE_ERROR = 1 << 5
} Mode;

#define MODES_ANY (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS | MODE_TERMINATED | MODE_ERROR)
#define MODES_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS | MODE_TERMINATED | MODE_ERROR)
#define MODES_RUNNING (MODE_EVENT | MODE_CONTINUOUS)

/* Everything an FMU state snapshot has to hold. */
typedef struct {
    Mode mode;
    double time;
    double r[N_REALS];
    fmi2Integer i[N_INTEGERS];
    fmi2Boolean b[N_BOOLEANS];
    int valid;          /* outputs and derivatives in r[] are up to date */
} Data;

typedef struct {
    char name[256];
    fmi2CallbackFunctions cb;
    int logging;
    Data data;
} Instance;

#define STATE_MAGIC 0x54434631u /* "TCF1" */
typedef struct {
    unsigned magic;
    unsigned size;
    Data data;
} Snapshot;

static void log_message(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    if (!c->cb.logger) return;
    if (status == fmi2OK && !c->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", buf);
}

static fmi2Status fail(Instance *c, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_message(c, fmi2Error, "logStatusError", "%s", buf);
    c->data.mode = MODE_ERROR;
    return fmi2Error;
}

/* Checks the call is allowed in the current mode; logs and refuses if not. */
static int allowed(Instance *c, const char *function, int modes)
{
    if (!c) return 0;
    if (c->data.mode & modes) return 1;
    log_message(c, fmi2Error, "logStatusError", "%s: not allowed in the current state of the instance", function);
    c->data.mode = MODE_ERROR;
    return 0;
}

static void range_text(const VarInfo *v, char *buf, size_t len)
{
    snprintf(buf, len, "%c%g, %g%c", v->lo_open ? '(' : '[', v->lo, v->hi, v->hi_open ? ')' : ']');
}

/* Non-finite values and values outside the variable's range are refused. */
static fmi2Status check_value(Instance *c, const VarInfo *v, double value)
{
    char range[96];
    int below = v->lo_open ? !(value > v->lo) : !(value >= v->lo);
    int above = v->hi_open ? !(value < v->hi) : !(value <= v->hi);
    if (isfinite(value) && !below && !above) return fmi2OK;
    range_text(v, range, sizeof range);
    return fail(c, "%s = %g is not allowed: %s must be finite and in %s%s%s", v->name, value, v->name,
                range, v->unit[0] ? " " : "", v->unit);
}

static void load_params(const Data *d, CableParams *p)
{
    int k;
    p->n = TOWCABLE_N_LINKS;
    p->m_end = d->r[VR_m_end];
    p->d = d->r[VR_d];
    p->rho_cable = d->r[VR_rho_cable];
    p->A_end = d->r[VR_A_end];
    p->CD_end = d->r[VR_CD_end];
    p->rho_air = d->r[VR_rho_air];
    p->g = d->r[VR_g];
    p->l = d->r[VR_l];
    p->CD_f = d->r[VR_CD_f];
    p->CD_basic = d->r[VR_CD_basic];
    p->wind_speed = d->r[VR_wind_speed];
    p->wind_pulse_A = d->r[VR_wind_pulse_A];
    p->wind_pulse_x0 = d->r[VR_wind_pulse_x0];
    p->wind_pulse_x1 = d->r[VR_wind_pulse_x1];
    p->wind_table_n = d->i[VR_wind_table_n];
    for (k = 0; k < CABLE_WIND_TABLE_MAX; k++) {
        p->wind_table_x[k] = d->r[VR_wind_table_x + k];
        p->wind_table_v[k] = d->r[VR_wind_table_v + k];
    }
}

static void store_outputs(double *r, const CableOutputs *y)
{
    int j;
    memcpy(&r[VR_DERIVATIVES], y->xdot, sizeof(double) * NX);
    r[VR_x_tip] = y->x_tip;
    r[VR_h_tip] = y->h_tip;
    r[VR_vx_tip] = y->vx_tip;
    r[VR_vh_tip] = y->vh_tip;
    for (j = 0; j < TOWCABLE_N_LINKS; j++) {
        r[VR_x + j] = y->x[j];
        r[VR_h + j] = y->h[j];
        r[VR_alpha + j] = y->alpha[j];
    }
    r[VR_tension] = y->tension;
    r[VR_deflection_max] = y->deflection_max;
}

static fmi2Status eval_failed(Instance *c, CableStatus s)
{
    switch (s) {
    case CABLE_BAD_INPUT:
        return fail(c, "the model equations gave a non-finite result at t = %g (l1 = %g m)", c->data.time,
                    c->data.r[VR_l1]);
    case CABLE_SINGULAR:
        return fail(c, "the mass matrix is not positive definite at t = %g (l1 = %g m): the state has "
                    "diverged or l1 is too small", c->data.time, c->data.r[VR_l1]);
    default:
        return fail(c, "the model could not be evaluated at t = %g", c->data.time);
    }
}

/* Brings derivatives and outputs up to date with the current states and inputs. */
static fmi2Status update(Instance *c)
{
    CableParams p;
    CableOutputs y;
    CableStatus s;
    if (c->data.valid) return fmi2OK;
    load_params(&c->data, &p);
    s = cable_eval(&p, &c->data.r[VR_STATES], &c->data.r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (s != CABLE_OK) return eval_failed(c, s);
    store_outputs(c->data.r, &y);
    c->data.valid = 1;
    return fmi2OK;
}

static void set_defaults(Data *d)
{
    int k;
    memset(d, 0, sizeof *d);
    for (k = 0; k < N_REALS; k++) d->r[k] = REAL_VARS[k].start;
    for (k = 0; k < N_INTEGERS; k++) d->i[k] = (fmi2Integer)INTEGER_VARS[k].start;
    for (k = 0; k < N_BOOLEANS; k++) d->b[k] = BOOLEAN_VARS[k].start != 0.0;
    d->mode = MODE_INSTANTIATED;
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
    Instance *c;
    (void)resourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (fmuType != fmi2ModelExchange || !fmuGUID || strcmp(fmuGUID, TOWCABLE_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                              "logStatusError",
                              fmuType != fmi2ModelExchange ? "this FMU supports Model Exchange only"
                                                           : "the GUID does not match this FMU's modelDescription.xml");
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "");
    c->cb = *functions;
    c->logging = loggingOn;
    set_defaults(&c->data);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (c) c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    c->data.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED)) return fmi2Error;
    c->data.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    CableParams p;
    const char *problem;
    if (!allowed(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    load_params(&c->data, &p);
    problem = cable_params_problem(&p);
    if (problem) return fail(c, "%s", problem);
    if (c->data.b[VR_start_at_equilibrium]) {
        int iterations;
        double residual;
        const double at_rest[CABLE_NU] = {0.0, 0.0, 0.0}; /* no reel or aircraft acceleration */
        CableStatus s = cable_equilibrium(&p, &c->data.r[VR_STATES], at_rest, &iterations, &residual);
        if (s != CABLE_OK)
            return fail(c, "no towed equilibrium found (max |theta''| = %g rad/s^2 after %d Newton steps)", residual,
                        iterations);
        log_message(c, fmi2OK, "logAll", "towed equilibrium in %d Newton steps, max |theta''| = %g rad/s^2",
                    iterations, residual);
        c->data.valid = 0;
    }
    if (update(c) != fmi2OK) return fmi2Error;
    c->data.mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Terminate", MODES_RUNNING)) return fmi2Error;
    c->data.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Reset", MODES_ANY)) return fmi2Error;
    set_defaults(&c->data);
    return fmi2OK;
}

/* ---------------------------------------------------------------- get/set */

static int bad_vr(Instance *c, const char *function, fmi2ValueReference vr, size_t count)
{
    if (vr < count) return 0;
    fail(c, "%s: value reference %u does not exist", function, (unsigned)vr);
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetReal", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2GetReal: null argument");
    for (k = 0; k < nvr; k++) {
        int kind;
        if (bad_vr(c, "fmi2GetReal", vr[k], N_REALS)) return fmi2Error;
        kind = REAL_VARS[vr[k]].kind;
        if ((kind == KIND_OUTPUT || kind == KIND_DERIVATIVE) && update(c) != fmi2OK) return fmi2Error;
        value[k] = c->data.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetInteger", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2GetInteger: null argument");
    for (k = 0; k < nvr; k++) {
        if (bad_vr(c, "fmi2GetInteger", vr[k], N_INTEGERS)) return fmi2Error;
        value[k] = c->data.i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetBoolean", MODES_GET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2GetBoolean: null argument");
    for (k = 0; k < nvr; k++) {
        if (bad_vr(c, "fmi2GetBoolean", vr[k], N_BOOLEANS)) return fmi2Error;
        value[k] = c->data.b[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2GetString", MODES_GET)) return fmi2Error;
    if (nvr > 0) return fail(c, "fmi2GetString: this FMU has no String variables");
    return fmi2OK;
}

/* May a variable of this kind be set in the instance's current mode? */
static int settable(const Instance *c, const VarInfo *v)
{
    Mode m = c->data.mode;
    switch (v->kind) {
    case KIND_INPUT:
        return (m & (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS)) != 0;
    case KIND_PARAMETER:
        return (m & (MODE_INSTANTIATED | MODE_INITIALIZATION)) || (v->tunable && m == MODE_EVENT);
    case KIND_STATE:
        return (m & (MODE_INSTANTIATED | MODE_INITIALIZATION)) != 0;
    default:
        return 0;
    }
}

static fmi2Status refuse_set(Instance *c, const VarInfo *v)
{
    if (v->kind == KIND_OUTPUT || v->kind == KIND_DERIVATIVE)
        return fail(c, "%s is computed by the model and cannot be set", v->name);
    return fail(c, "%s cannot be set in the current state of the instance", v->name);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2SetReal", MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetReal: null argument");
    for (k = 0; k < nvr; k++) {
        const VarInfo *v;
        if (bad_vr(c, "fmi2SetReal", vr[k], N_REALS)) return fmi2Error;
        v = &REAL_VARS[vr[k]];
        if (!settable(c, v)) return refuse_set(c, v);
        if (check_value(c, v, value[k]) != fmi2OK) return fmi2Error;
        c->data.r[vr[k]] = value[k];
    }
    c->data.valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2SetInteger", MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetInteger: null argument");
    for (k = 0; k < nvr; k++) {
        const VarInfo *v;
        if (bad_vr(c, "fmi2SetInteger", vr[k], N_INTEGERS)) return fmi2Error;
        v = &INTEGER_VARS[vr[k]];
        if (!settable(c, v)) return refuse_set(c, v);
        if (check_value(c, v, (double)value[k]) != fmi2OK) return fmi2Error;
        c->data.i[vr[k]] = value[k];
    }
    c->data.valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2SetBoolean", MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetBoolean: null argument");
    for (k = 0; k < nvr; k++) {
        const VarInfo *v;
        if (bad_vr(c, "fmi2SetBoolean", vr[k], N_BOOLEANS)) return fmi2Error;
        v = &BOOLEAN_VARS[vr[k]];
        if (!settable(c, v)) return refuse_set(c, v);
        c->data.b[vr[k]] = value[k] != fmi2False;
    }
    c->data.valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2SetString", MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING)) return fmi2Error;
    if (nvr > 0) return fail(c, "fmi2SetString: this FMU has no String variables");
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    Snapshot *s;
    if (!allowed(c, "fmi2GetFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return fail(c, "fmi2GetFMUstate: null argument");
    s = (Snapshot *)*FMUstate;
    if (!s) {
        s = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (!s) return fail(c, "fmi2GetFMUstate: out of memory");
    }
    s->magic = STATE_MAGIC;
    s->size = sizeof(Snapshot);
    s->data = c->data;
    *FMUstate = s;
    return fmi2OK;
}

static int snapshot_ok(const Snapshot *s) { return s && s->magic == STATE_MAGIC && s->size == sizeof(Snapshot); }

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SetFMUstate", MODES_ANY)) return fmi2Error;
    if (!snapshot_ok((const Snapshot *)FMUstate)) return fail(c, "fmi2SetFMUstate: not a state of this FMU");
    c->data = ((const Snapshot *)FMUstate)->data;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2FreeFMUstate", MODES_ANY)) return fmi2Error;
    if (FMUstate && *FMUstate) {
        c->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *c = (Instance *)comp;
    (void)FMUstate;
    if (!allowed(c, "fmi2SerializedFMUstateSize", MODES_ANY)) return fmi2Error;
    if (!size) return fail(c, "fmi2SerializedFMUstateSize: null argument");
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!snapshot_ok((const Snapshot *)FMUstate)) return fail(c, "fmi2SerializeFMUstate: not a state of this FMU");
    if (!serializedState || size < sizeof(Snapshot)) return fail(c, "fmi2SerializeFMUstate: buffer too small");
    memcpy(serializedState, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    Snapshot s;
    if (!allowed(c, "fmi2DeSerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!serializedState || !FMUstate || size != sizeof(Snapshot))
        return fail(c, "fmi2DeSerializeFMUstate: not a serialized state of this FMU");
    memcpy(&s, serializedState, sizeof s);
    if (!snapshot_ok(&s)) return fail(c, "fmi2DeSerializeFMUstate: not a serialized state of this FMU");
    if (!*FMUstate) {
        *FMUstate = c->cb.allocateMemory(1, sizeof(Snapshot));
        if (!*FMUstate) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, &s, sizeof s);
    return fmi2OK;
}

/* ---------------------------------------------------------------- derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    double dx[NX] = {0}, du[CABLE_NU] = {0}, dr[N_REALS] = {0};
    CableParams p;
    CableOutputs y, dy;
    CableStatus s;
    size_t k;
    if (!allowed(c, "fmi2GetDirectionalDerivative", MODES_GET)) return fmi2Error;
    if ((nKnown > 0 && (!vKnown_ref || !dvKnown)) || (nUnknown > 0 && (!vUnknown_ref || !dvUnknown)))
        return fail(c, "fmi2GetDirectionalDerivative: null argument");
    for (k = 0; k < nKnown; k++) {
        fmi2ValueReference v = vKnown_ref[k];
        if (bad_vr(c, "fmi2GetDirectionalDerivative", v, N_REALS)) return fmi2Error;
        if (REAL_VARS[v].kind == KIND_STATE) dx[v - VR_STATES] += dvKnown[k];
        else if (REAL_VARS[v].kind == KIND_INPUT) du[v - VR_INPUTS] += dvKnown[k];
        else return fail(c, "fmi2GetDirectionalDerivative: %s is not a state or an input", REAL_VARS[v].name);
    }
    load_params(&c->data, &p);
    s = cable_eval(&p, &c->data.r[VR_STATES], &c->data.r[VR_INPUTS], dx, du, &y, &dy);
    if (s != CABLE_OK) return eval_failed(c, s);
    store_outputs(c->data.r, &y);
    c->data.valid = 1;
    store_outputs(dr, &dy);
    memcpy(&dr[VR_STATES], dx, sizeof dx);
    memcpy(&dr[VR_INPUTS], du, sizeof du);
    for (k = 0; k < nUnknown; k++) {
        fmi2ValueReference v = vUnknown_ref[k];
        if (bad_vr(c, "fmi2GetDirectionalDerivative", v, N_REALS)) return fmi2Error;
        if (REAL_VARS[v].kind == KIND_PARAMETER)
            return fail(c, "fmi2GetDirectionalDerivative: %s is a parameter, not an unknown", REAL_VARS[v].name);
        dvUnknown[k] = dr[v];
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------- model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterEventMode", MODES_RUNNING)) return fmi2Error;
    c->data.mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2NewDiscreteStates", MODE_EVENT)) return fmi2Error;
    if (!info) return fail(c, "fmi2NewDiscreteStates: null argument");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterContinuousTimeMode", MODE_EVENT)) return fmi2Error;
    c->data.mode = MODE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi2CompletedIntegratorStep", MODE_CONTINUOUS)) return fmi2Error;
    if (!enterEventMode || !terminateSimulation) return fail(c, "fmi2CompletedIntegratorStep: null argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SetTime", MODES_RUNNING)) return fmi2Error;
    if (!isfinite(time)) return fail(c, "fmi2SetTime: time = %g is not finite", time);
    c->data.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2SetContinuousStates", MODES_RUNNING)) return fmi2Error;
    if (nx != NX || !x) return fail(c, "fmi2SetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    for (k = 0; k < nx; k++)
        if (check_value(c, &REAL_VARS[VR_STATES + k], x[k]) != fmi2OK) return fmi2Error;
    memcpy(&c->data.r[VR_STATES], x, sizeof(double) * NX);
    c->data.valid = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetDerivatives", MODES_GET)) return fmi2Error;
    if (nx != NX || !derivatives) return fail(c, "fmi2GetDerivatives: expected %d derivatives, got %u", NX, (unsigned)nx);
    if (update(c) != fmi2OK) return fmi2Error;
    memcpy(derivatives, &c->data.r[VR_DERIVATIVES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = (Instance *)comp;
    (void)eventIndicators;
    if (!allowed(c, "fmi2GetEventIndicators", MODES_GET)) return fmi2Error;
    if (ni != 0) return fail(c, "fmi2GetEventIndicators: this FMU has no event indicators");
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetContinuousStates", MODES_GET)) return fmi2Error;
    if (nx != NX || !x) return fail(c, "fmi2GetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    memcpy(x, &c->data.r[VR_STATES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!allowed(c, "fmi2GetNominalsOfContinuousStates", MODES_ANY)) return fmi2Error;
    if (nx != NX || !x_nominal) return fail(c, "fmi2GetNominalsOfContinuousStates: expected %d states", NX);
    for (k = 0; k < nx; k++) x_nominal[k] = REAL_VARS[VR_STATES + k].nominal;
    return fmi2OK;
}
