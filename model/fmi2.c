/* FMI 2.0 for any model behind the adapter interface of fmi2_adapter.h: what Model
 * Exchange and Co-Simulation share, and Model Exchange (Co-Simulation is in fmi2_cosim.c).
 *
 * Here is everything FMI: the instance state machines, argument checks, get and set
 * of each type with range checks, FMU states, directional derivatives (with the
 * Jacobian kept at the current point) and logging. What the model computes comes from
 * its adapter. The variables, their value references and ranges come from the
 * generated towcable_variables.h (made from the model's variables.toml by fmu_build).
 *
 * Failures are of two kinds. A point outside the model's domain (a state or an input
 * given outside its range or not finite while running, or an evaluation the adapter
 * discards) returns fmi2Discard and leaves the instance as it was, so an importer may
 * retry, e.g. with a smaller step. Misuse (a call in the wrong mode, an unknown value
 * reference, a null pointer, parameters or start values that cannot be used) returns
 * fmi2Error and puts the instance in the error state. */
#include "fmi2_glue.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define STATE_MAGIC 0x54434631u /* "TCF1" */
typedef struct {
    unsigned magic;
    unsigned size;
    int n;                        /* TABLE_N: a state is restored only into an instance of this size */
    char guid[sizeof MODEL_GUID]; /* and of this FMU */
    fmi2Type type;                /* and of the same interface */
    Data data;
} Snapshot;

/* ---------------------------------------------------------------- changes */

/* The Jacobian is only known at the point it was computed at, and is forgotten
 * whenever that point may have moved or the mode changes. */
static void forget_jacobian(Instance *c) { c->jacobian.state = JACOBIAN_UNASKED; }

void enter_mode(Instance *c, Mode mode)
{
    c->data.mode = mode;
    forget_jacobian(c);
}

void point_changed(Instance *c)
{
    c->data.valid = 0;
    forget_jacobian(c);
}

/* ---------------------------------------------------------------- logging */

void log_message(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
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

fmi2Status fail(Instance *c, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_message(c, fmi2Error, "logStatusError", "%s", buf);
    enter_mode(c, MODE_ERROR);
    return fmi2Error;
}

fmi2Status discard(Instance *c, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_message(c, fmi2Discard, "logStatusDiscard", "at t = %g: %s", c->data.time, buf);
    return fmi2Discard;
}

/* ---------------------------------------------------------------- checks */

static const char *mode_name(Mode mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "in initialization mode";
    case MODE_EVENT: return "in event mode";
    case MODE_CONTINUOUS: return "in continuous-time mode";
    case MODE_STEP_COMPLETE: return "at a completed step";
    case MODE_STEP_FAILED: return "at a failed step";
    case MODE_TERMINATED: return "terminated";
    default: return "in the error state";
    }
}

int allowed(Instance *c, const char *function, int modes)
{
    if (!c) return 0;
    if (c->data.mode & modes) return 1;
    log_message(c, fmi2Error, "logStatusError", "%s: not allowed when the instance is %s", function,
                mode_name(c->data.mode));
    enter_mode(c, MODE_ERROR);
    return 0;
}

int of_interface(Instance *c, const char *function, fmi2Type type)
{
    if (!c) return 0;
    if (c->type == type) return 1;
    log_message(c, fmi2Error, "logStatusError", "%s is a %s function; this instance is for %s", function,
                type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation",
                c->type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation");
    enter_mode(c, MODE_ERROR);
    return 0;
}

/* A Model-Exchange function's checks: the instance's interface, then its mode. */
static int me_allowed(Instance *c, const char *function, int modes)
{
    return of_interface(c, function, fmi2ModelExchange) && allowed(c, function, modes);
}

static int bad_vr(Instance *c, const char *function, fmi2ValueReference vr, size_t count)
{
    if (vr < count) return 0;
    fail(c, "%s: value reference %u does not exist", function, (unsigned)vr);
    return 1;
}

static void range_text(const VarInfo *v, char *buf, size_t len)
{
    snprintf(buf, len, "%c%g, %g%c", v->lo_open ? '(' : '[', v->lo, v->hi, v->hi_open ? ')' : ']');
}

/* Whether value is finite and in the variable's range. */
static int in_range(const VarInfo *v, double value)
{
    int below = v->lo_open ? !(value > v->lo) : !(value >= v->lo);
    int above = v->hi_open ? !(value < v->hi) : !(value <= v->hi);
    return isfinite(value) && !below && !above;
}

/* Why value is not allowed for the variable, into why. */
static void out_of_range(const VarInfo *v, double value, char *why, size_t len)
{
    char range[96];
    range_text(v, range, sizeof range);
    snprintf(why, len, "%s = %g is not allowed: %s must be finite and in %s%s%s", v->name, value, v->name, range,
             v->unit[0] ? " " : "", v->unit);
}

/* Non-finite values and values outside the variable's range are refused: a state or
 * an input while running is outside the model's domain, anything else is misuse. */
fmi2Status check_value(Instance *c, const VarInfo *v, double value)
{
    char why[512];
    int running = (c->data.mode & (MODES_RUNNING | MODE_STEP_COMPLETE)) != 0;
    if (in_range(v, value)) return fmi2OK;
    out_of_range(v, value, why, sizeof why);
    if (running && (v->kind == KIND_STATE || v->kind == KIND_INPUT)) return discard(c, "%s", why);
    return fail(c, "%s", why);
}

/* May a variable of this kind be set in the instance's current mode? */
static int settable(const Instance *c, const VarInfo *v)
{
    Mode m = c->data.mode;
    switch (v->kind) {
    case KIND_INPUT:
        return (m & MODES_SET) != 0;
    case KIND_PARAMETER:
        return (m & (MODE_INSTANTIATED | MODE_INITIALIZATION)) || (v->tunable && (m & (MODE_EVENT | MODE_STEP_COMPLETE)));
    case KIND_STATE:
    case KIND_DISCRETE: /* initial="exact": its start value, until the model's events update it */
        return (m & (MODE_INSTANTIATED | MODE_INITIALIZATION)) != 0;
    default:
        return 0;
    }
}

/* Checks one value of a set call before anything is set; value NULL: no range. */
static fmi2Status check_set(Instance *c, const char *function, const VarInfo *vars, size_t count,
                            fmi2ValueReference vr, const double *value)
{
    const VarInfo *v;
    if (bad_vr(c, function, vr, count)) return fmi2Error;
    v = &vars[vr];
    if (!settable(c, v)) {
        if (v->kind == KIND_OUTPUT || v->kind == KIND_DERIVATIVE)
            return fail(c, "%s is computed by the model and cannot be set", v->name);
        return fail(c, "%s cannot be set in the current state of the instance", v->name);
    }
    return value ? check_value(c, v, *value) : fmi2OK;
}

/* ---------------------------------------------------------------- the model */

static fmi2Status refused(Instance *c, AdapterStatus s, const char *why)
{
    return s == ADAPTER_DISCARD ? discard(c, "%s", why) : fail(c, "%s", why);
}

/* Whether a derivative or an output in r is not finite (finite states can make the
 * model's results overflow); if so, why. */
static int not_finite(const double *r, char *why, size_t len)
{
    int k;
    for (k = 0; k < N_REALS; k++) {
        const int kind = REAL_VARS[k].kind;
        if ((kind == KIND_DERIVATIVE || kind == KIND_OUTPUT) && !isfinite(r[k])) {
            snprintf(why, len, "%s = %g: the model's result is not finite (the state has diverged)",
                     REAL_VARS[k].name, r[k]);
            return 1;
        }
    }
    return 0;
}

fmi2Status update(Instance *c)
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    AdapterStatus s;
    if (c->data.valid) return fmi2OK;
    s = adapter_evaluate(&c->data.v, c->data.time, NULL, why);
    if (s != ADAPTER_OK) return refused(c, s, why);
    if (not_finite(c->data.v.r, why, sizeof why)) return discard(c, "%s", why);
    c->data.valid = 1;
    return fmi2OK;
}

static void set_defaults(Data *d)
{
    int k;
    memset(d, 0, sizeof *d);
    for (k = 0; k < N_REALS; k++) d->v.r[k] = REAL_VARS[k].start;
    for (k = 0; k < N_INTEGERS; k++) d->v.i[k] = (fmi2Integer)INTEGER_VARS[k].start;
    for (k = 0; k < N_BOOLEANS; k++) d->v.b[k] = BOOLEAN_VARS[k].start != 0.0;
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
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "");
    c->type = fmuType;
    c->cb = *functions;
    c->logging = loggingOn;
    set_defaults(&c->data);
    c->jacobian.state = JACOBIAN_UNASKED;
    c->jacobian.columns = NULL;
    c->jacobian.workspace = NULL;
    c->solver = NULL;
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!c) return;
    if (c->jacobian.columns) c->cb.freeMemory(c->jacobian.columns);
    if (c->jacobian.workspace) c->cb.freeMemory(c->jacobian.workspace);
    if (c->solver) c->cb.freeMemory(c->solver);
    c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) return fail(c, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    if (toleranceDefined && c->type == fmi2CoSimulation && !(tolerance > 0.0 && tolerance < 1.0))
        return fail(c, "fmi2SetupExperiment: tolerance = %g is not allowed: the embedded solver's relative "
                       "tolerance must be in (0, 1)", tolerance);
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

/* The adapter completes the start values; a model that cannot be evaluated there is
 * an unusable setup, not a point to retry. */
fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    char note[ADAPTER_MESSAGE_SIZE] = "";
    AdapterStatus s;
    fmi2Status status;
    if (!allowed(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION)) return fmi2Error;
    s = adapter_initialize(&c->data.v, note);
    if (s != ADAPTER_OK) return fail(c, "%s", note);
    if (note[0]) log_message(c, fmi2OK, "logAll", "%s", note);
    point_changed(c);
    status = update(c);
    if (status == fmi2Discard) return fail(c, "the model cannot be evaluated at the start values");
    if (status != fmi2OK) return status;
    if (c->type == fmi2ModelExchange) {
        enter_mode(c, MODE_EVENT);
        return fmi2OK;
    }
    enter_mode(c, MODE_STEP_COMPLETE); /* Co-Simulation: ready for the first step, from the start time */
    c->data.step_guess = 0.0;
    c->data.last_successful_time = c->data.time;
    c->data.last_step_status = fmi2OK;
    return fmi2OK;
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
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2GetReal: null argument");
    for (k = 0; k < nvr; k++) {
        int kind;
        fmi2Status s;
        if (bad_vr(c, "fmi2GetReal", vr[k], N_REALS)) return fmi2Error;
        kind = REAL_VARS[vr[k]].kind;
        if ((kind == KIND_OUTPUT || kind == KIND_DERIVATIVE) && (s = update(c)) != fmi2OK) return s;
        value[k] = c->data.v.r[vr[k]];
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
        value[k] = c->data.v.i[vr[k]];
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
    if (nvr > 0) return fail(c, "fmi2GetString: this FMU has no String variables");
    return fmi2OK;
}

/* ---------------------------------------------------------------- set */

/* Every value of a set call is checked before any is set, so a refused call leaves
 * the instance as it was. */

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    fmi2Status s;
    if (!allowed(c, "fmi2SetReal", MODES_SET)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetReal: null argument");
    for (k = 0; k < nvr; k++)
        if ((s = check_set(c, "fmi2SetReal", REAL_VARS, N_REALS, vr[k], &value[k])) != fmi2OK) return s;
    for (k = 0; k < nvr; k++) c->data.v.r[vr[k]] = value[k];
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    fmi2Status s;
    if (!allowed(c, "fmi2SetInteger", MODES_SET & ~MODE_CONTINUOUS)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetInteger: null argument");
    for (k = 0; k < nvr; k++) {
        double x = (double)value[k];
        if ((s = check_set(c, "fmi2SetInteger", INTEGER_VARS, N_INTEGERS, vr[k], &x)) != fmi2OK) return s;
    }
    for (k = 0; k < nvr; k++) c->data.v.i[vr[k]] = value[k];
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t k;
    fmi2Status s;
    if (!allowed(c, "fmi2SetBoolean", MODES_SET & ~MODE_CONTINUOUS)) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(c, "fmi2SetBoolean: null argument");
    for (k = 0; k < nvr; k++)
        if ((s = check_set(c, "fmi2SetBoolean", BOOLEAN_VARS, N_BOOLEANS, vr[k], NULL)) != fmi2OK) return s;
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
    s->n = TABLE_N;
    memcpy(s->guid, MODEL_GUID, sizeof MODEL_GUID);
    s->type = c->type;
    s->data = c->data;
    *FMUstate = s;
    return fmi2OK;
}

static const char *interface_name(fmi2Type type)
{
    return type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation";
}

/* Whether the state's header is of this FMU, of the instance's interface; if not, why. */
static int header_problem(const Instance *c, const Snapshot *s, char *why, size_t len)
{
    if (s->magic != STATE_MAGIC || s->size != sizeof(Snapshot))
        snprintf(why, len, "not a state of this FMU (magic %#x, size %u; this FMU's are %#x, %u)", s->magic,
                 s->size, STATE_MAGIC, (unsigned)sizeof(Snapshot));
    else if (s->n != TABLE_N)
        snprintf(why, len, "n = %d is not allowed: the state is of an FMU with arrays of %d, this one's have %d",
                 s->n, s->n, TABLE_N);
    else if (memcmp(s->guid, MODEL_GUID, sizeof MODEL_GUID) != 0)
        snprintf(why, len, "guid: the state is of another FMU (this FMU's GUID is %s)", MODEL_GUID);
    else if (s->type != fmi2ModelExchange && s->type != fmi2CoSimulation)
        snprintf(why, len, "type = %d is not allowed: must be fmi2ModelExchange (0) or fmi2CoSimulation (1)",
                 (int)s->type);
    else if (s->type != c->type)
        snprintf(why, len, "type: the state is of a %s instance, this one is for %s", interface_name(s->type),
                 interface_name(c->type));
    else
        return 0;
    return 1;
}

/* The modes an instance of each interface can be in. */
#define MODES_ME (MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING | MODE_TERMINATED | MODE_ERROR)
#define MODES_CS (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED \
                  | MODE_ERROR)

static int is_flag(int x) { return x == 0 || x == 1; }

/* Whether a Real of a state cannot be: a parameter or a discrete variable outside its
 * range (they are only set within it), a state or an input not finite (an input is
 * extrapolated, a state integrated, beyond its range), a derivative or an output not
 * finite while they are up to date. */
static int real_problem(const Data *d, int k, char *why, size_t len)
{
    const VarInfo *v = &REAL_VARS[k];
    const double x = d->v.r[k];
    if (v->kind == KIND_PARAMETER || v->kind == KIND_DISCRETE) {
        if (in_range(v, x)) return 0;
        out_of_range(v, x, why, len);
        return 1;
    }
    if (isfinite(x) || ((v->kind == KIND_DERIVATIVE || v->kind == KIND_OUTPUT) && !d->valid)) return 0;
    snprintf(why, len, "%s = %g is not allowed: %s must be finite", v->name, x, v->name);
    return 1;
}

/* Whether the values of a state cannot be this instance's (a state from elsewhere is
 * untrusted data); if so, why, naming the field. */
static int data_problem(const Instance *c, const Data *d, char *why, size_t len)
{
    const int modes = c->type == fmi2ModelExchange ? MODES_ME : MODES_CS;
    int k;
    if (!(d->mode & modes) || (d->mode & (d->mode - 1))) {
        snprintf(why, len, "mode = %d is not allowed: must be one of the modes of a %s instance", (int)d->mode,
                 interface_name(c->type));
        return 1;
    }
    if (!isfinite(d->time)) {
        snprintf(why, len, "time = %g is not allowed: must be finite", d->time);
        return 1;
    }
    if (!is_flag(d->valid)) {
        snprintf(why, len, "valid = %d is not allowed: must be 0 or 1", d->valid);
        return 1;
    }
    for (k = 0; k < N_REALS; k++)
        if (real_problem(d, k, why, len)) return 1;
    for (k = 0; k < N_INTEGERS; k++)
        if (!in_range(&INTEGER_VARS[k], (double)d->v.i[k])) {
            out_of_range(&INTEGER_VARS[k], (double)d->v.i[k], why, len);
            return 1;
        }
    for (k = 0; k < N_BOOLEANS; k++)
        if (!is_flag(d->v.b[k])) {
            snprintf(why, len, "%s = %d is not allowed: must be 0 (false) or 1 (true)", BOOLEAN_VARS[k].name,
                     (int)d->v.b[k]);
            return 1;
        }
    for (k = 0; k < NU; k++)
        if (!isfinite(d->input_derivative[k])) {
            snprintf(why, len, "the derivative of %s = %g is not allowed: must be finite",
                     REAL_VARS[VR_INPUTS + k].name, d->input_derivative[k]);
            return 1;
        }
    if (!(isfinite(d->step_guess) && d->step_guess >= 0.0))
        snprintf(why, len, "step_guess = %g is not allowed: must be finite and at least 0 s", d->step_guess);
    else if (!isfinite(d->last_successful_time))
        snprintf(why, len, "last_successful_time = %g is not allowed: must be finite", d->last_successful_time);
    else if (!(d->last_step_status >= fmi2OK && d->last_step_status <= fmi2Pending))
        snprintf(why, len, "last_step_status = %d is not allowed: must be an fmi2Status, 0 to 5",
                 (int)d->last_step_status);
    else if (!is_flag(d->tolerance_defined))
        snprintf(why, len, "tolerance_defined = %d is not allowed: must be 0 or 1", d->tolerance_defined);
    else if (c->type == fmi2CoSimulation && d->tolerance_defined && !(d->tolerance > 0.0 && d->tolerance < 1.0))
        snprintf(why, len, "tolerance = %g is not allowed: must be in (0, 1)", d->tolerance);
    else
        return 0;
    return 1;
}

/* Whether a state cannot be restored into this instance; if so, why. */
static int snapshot_problem(const Instance *c, const Snapshot *s, char *why, size_t len)
{
    return header_problem(c, s, why, len) || data_problem(c, &s->data, why, len);
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)comp;
    char why[512];
    if (!allowed(c, "fmi2SetFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return fail(c, "fmi2SetFMUstate: null argument");
    if (snapshot_problem(c, (const Snapshot *)FMUstate, why, sizeof why))
        return fail(c, "fmi2SetFMUstate: %s", why);
    c->data = ((const Snapshot *)FMUstate)->data;
    forget_jacobian(c);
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
    char why[512];
    if (!allowed(c, "fmi2SerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!FMUstate) return fail(c, "fmi2SerializeFMUstate: null argument");
    if (header_problem(c, (const Snapshot *)FMUstate, why, sizeof why))
        return fail(c, "fmi2SerializeFMUstate: %s", why);
    if (!serializedState || size < sizeof(Snapshot))
        return fail(c, "fmi2SerializeFMUstate: the buffer holds %u bytes, a state %u", (unsigned)size,
                    (unsigned)sizeof(Snapshot));
    memcpy(serializedState, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

/* A serialized state is untrusted data: every field is checked before it is taken. */
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)comp;
    char why[512];
    Snapshot s;
    if (!allowed(c, "fmi2DeSerializeFMUstate", MODES_ANY)) return fmi2Error;
    if (!serializedState || !FMUstate) return fail(c, "fmi2DeSerializeFMUstate: null argument");
    if (size != sizeof(Snapshot))
        return fail(c, "fmi2DeSerializeFMUstate: size = %u is not allowed: a serialized state of this FMU has %u bytes",
                    (unsigned)size, (unsigned)sizeof(Snapshot));
    memcpy(&s, serializedState, sizeof s);
    if (snapshot_problem(c, &s, why, sizeof why)) return fail(c, "fmi2DeSerializeFMUstate: %s", why);
    if (!*FMUstate) {
        *FMUstate = c->cb.allocateMemory(1, sizeof(Snapshot));
        if (!*FMUstate) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, &s, sizeof s);
    return fmi2OK;
}

/* ---------------------------------------------------------------- derivatives */

/* Value reference of the k-th known, in the order of the Jacobian's columns. */
static fmi2ValueReference known_vr(int k)
{
    return (fmi2ValueReference)(k < NX ? VR_STATES + k : VR_INPUTS + (k - NX));
}

static int is_known(fmi2ValueReference vr)
{
    return REAL_VARS[vr].kind == KIND_STATE || REAL_VARS[vr].kind == KIND_INPUT;
}

/* The columns and the adapter's workspace, allocated for the first Jacobian. */
static int have_columns(Instance *c)
{
    Jacobian *j = &c->jacobian;
    size_t work = adapter_jacobian_workspace();
    if (!j->columns) j->columns = (double (*)[N_REALS])c->cb.allocateMemory(N_KNOWNS, sizeof *j->columns);
    if (!j->workspace) j->workspace = c->cb.allocateMemory(1, work > 0 ? work : 1);
    return j->columns && j->workspace;
}

/* The adapter's Jacobian at the current point. Should it fail, or give a result that
 * is not finite, the directions at this point are left to single evaluations, which
 * report why. */
static void compute_jacobian(Instance *c)
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    Jacobian *j = &c->jacobian;
    int k;
    j->state = JACOBIAN_FAILED;
    if (!have_columns(c)) return;
    if (adapter_jacobian(&c->data.v, c->data.time, j->columns, j->workspace, why) != ADAPTER_OK) return;
    if (not_finite(c->data.v.r, why, sizeof why)) return;
    for (k = 0; k < N_KNOWNS; k++)
        if (not_finite(j->columns[k], why, sizeof why)) return;
    c->data.valid = 1;
    j->state = JACOBIAN_KNOWN;
}

/* Index of a known (a state or an input) among the Jacobian's columns. */
static int known_index(fmi2ValueReference vr)
{
    return REAL_VARS[vr].kind == KIND_STATE ? (int)(vr - VR_STATES) : NX + (int)(vr - VR_INPUTS);
}

/* The directional derivative of the unknown at vr along the seeds (one per known), from
 * the columns: column * seed summed over the seeded knowns in column order, so that a
 * unit seed on one known gives its column bit for bit. */
static double from_columns(const Jacobian *j, const double *seed, const int *seeded, int n_seeded,
                           fmi2ValueReference vr)
{
    double sum = 0.0;
    int i;
    for (i = 0; i < n_seeded; i++) {
        double term = j->columns[seeded[i]][vr] * seed[seeded[i]];
        sum = i == 0 ? term : sum + term;
    }
    return sum;
}

/* The directional derivatives of the unknowns (a state or an input: its seed); for a seed
 * on one known, its column times the seed. */
static void products(const Jacobian *j, const double *seed, const fmi2ValueReference unknown[], size_t n,
                     fmi2Real value[])
{
    int seeded[N_KNOWNS], n_seeded = 0, k;
    size_t i;
    for (k = 0; k < N_KNOWNS; k++)
        if (seed[k] != 0.0) seeded[n_seeded++] = k;
    for (i = 0; i < n; i++) {
        fmi2ValueReference vr = unknown[i];
        value[i] = is_known(vr) ? seed[known_index(vr)] : from_columns(j, seed, seeded, n_seeded, vr);
    }
}

/* Whether vr cannot be an unknown of a directional derivative (then the instance says
 * why and is in the error state). */
static int bad_unknown(Instance *c, fmi2ValueReference vr)
{
    if (bad_vr(c, "fmi2GetDirectionalDerivative", vr, N_REALS)) return 1;
    if (REAL_VARS[vr].kind != KIND_PARAMETER) return 0;
    fail(c, "fmi2GetDirectionalDerivative: %s is a parameter, not an unknown", REAL_VARS[vr].name);
    return 1;
}

/* The column of known k for the unknowns, as products() gives it for a unit seed (a
 * column times 1.0 is the column), checking each unknown on the way. */
static fmi2Status column(Instance *c, int k, const fmi2ValueReference unknown[], size_t n, fmi2Real value[])
{
    const double *col = c->jacobian.columns[k];
    const fmi2ValueReference known = known_vr(k);
    size_t i;
    for (i = 0; i < n; i++) {
        fmi2ValueReference vr = unknown[i];
        if (bad_unknown(c, vr)) return fmi2Error;
        value[i] = is_known(vr) ? (vr == known ? 1.0 : 0.0) : col[vr];
    }
    return fmi2OK;
}

/* One evaluation along the seeds, which gives the directional derivatives of the
 * derivatives and outputs. */
static fmi2Status evaluate_along(Instance *c, const double *seed, const fmi2ValueReference unknown[], size_t n,
                                 fmi2Real value[])
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    double direction[N_REALS] = {0}; /* laid out like the Real variables, seeds at the knowns */
    AdapterStatus s;
    size_t i;
    int k;
    for (k = 0; k < N_KNOWNS; k++) direction[known_vr(k)] = seed[k];
    s = adapter_evaluate(&c->data.v, c->data.time, direction, why);
    if (s != ADAPTER_OK) return refused(c, s, why);
    if (not_finite(c->data.v.r, why, sizeof why)) return discard(c, "%s", why);
    c->data.valid = 1;
    if (c->jacobian.state == JACOBIAN_UNASKED) c->jacobian.state = JACOBIAN_ASKED;
    for (i = 0; i < n; i++) value[i] = direction[unknown[i]];
    return fmi2OK;
}

/* A unit seed on one known: a column, as an importer that builds the Jacobian column by
 * column asks for; the other columns will follow at this point. */
static int asks_a_column(size_t nKnown, const fmi2Real dvKnown[])
{
    return nKnown == 1 && dvKnown[0] == 1.0;
}

/* Directional derivatives that are not finite (the seeds or the state too large) are
 * outside the model's domain. */
static fmi2Status finite_products(Instance *c, fmi2Status status, const fmi2ValueReference unknown[], size_t n,
                                  const fmi2Real value[])
{
    size_t i;
    if (status != fmi2OK) return status;
    for (i = 0; i < n; i++)
        if (!isfinite(value[i]))
            return discard(c, "fmi2GetDirectionalDerivative: the directional derivative of %s = %g is not finite",
                           REAL_VARS[unknown[i]].name, value[i]);
    return fmi2OK;
}

/* An unknown that is a state or an input is its seed. The first call at a point is one
 * evaluation along its seeds, unless it asks a column; from the second call, or a
 * column, on, they come from the Jacobian there (see JacobianState). */
static fmi2Status directional_derivative(Instance *c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                         const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                         const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    double seed[N_KNOWNS] = {0};
    size_t k;
    if (c->type == fmi2CoSimulation)
        return fail(c, "fmi2GetDirectionalDerivative: not provided in Co-Simulation "
                       "(providesDirectionalDerivative=\"false\" there)");
    if (!PROVIDES_DIRECTIONAL_DERIVATIVE)
        return fail(c, "fmi2GetDirectionalDerivative: this FMU does not provide directional derivatives "
                       "(providesDirectionalDerivative=\"false\"); approximate them by finite differences");
    if ((nKnown > 0 && (!vKnown_ref || !dvKnown)) || (nUnknown > 0 && (!vUnknown_ref || !dvUnknown)))
        return fail(c, "fmi2GetDirectionalDerivative: null argument");
    if (asks_a_column(nKnown, dvKnown) && vKnown_ref[0] < N_REALS && is_known(vKnown_ref[0])) {
        if (c->jacobian.state == JACOBIAN_UNASKED || c->jacobian.state == JACOBIAN_ASKED) compute_jacobian(c);
        if (c->jacobian.state == JACOBIAN_KNOWN)
            return column(c, known_index(vKnown_ref[0]), vUnknown_ref, nUnknown, dvUnknown);
    }
    for (k = 0; k < nKnown; k++) {
        fmi2ValueReference v = vKnown_ref[k];
        if (bad_vr(c, "fmi2GetDirectionalDerivative", v, N_REALS)) return fmi2Error;
        if (!is_known(v))
            return fail(c, "fmi2GetDirectionalDerivative: %s is not a state or an input", REAL_VARS[v].name);
        seed[known_index(v)] += dvKnown[k];
    }
    for (k = 0; k < nUnknown; k++)
        if (bad_unknown(c, vUnknown_ref[k])) return fmi2Error;
    if (c->jacobian.state == JACOBIAN_ASKED
        || (c->jacobian.state == JACOBIAN_UNASKED && asks_a_column(nKnown, dvKnown)))
        compute_jacobian(c);
    if (c->jacobian.state == JACOBIAN_KNOWN) {
        products(&c->jacobian, seed, vUnknown_ref, nUnknown, dvUnknown);
        return fmi2OK;
    }
    return evaluate_along(c, seed, vUnknown_ref, nUnknown, dvUnknown);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetDirectionalDerivative", MODES_GET)) return fmi2Error;
    return finite_products(c, directional_derivative(c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                                     dvUnknown),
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
    if (!me_allowed(c, "fmi2NewDiscreteStates", MODE_EVENT)) return fmi2Error;
    int states_changed = 0;
    if (!info) return fail(c, "fmi2NewDiscreteStates: null argument");
#if N_EVENT_INDICATORS > 0
    {
        char why[ADAPTER_MESSAGE_SIZE] = "";
        int changed = 0;
        AdapterStatus s = adapter_event(&c->data.v, c->data.time, &changed, &states_changed, why);
        if (s != ADAPTER_OK) return refused(c, s, why);
        if (changed) {
            point_changed(c);
            log_message(c, fmi2OK, "logAll", "event at t = %g: %s", c->data.time, why);
        }
    }
#endif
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
    if (!enterEventMode || !terminateSimulation) return fail(c, "fmi2CompletedIntegratorStep: null argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2SetTime", MODES_RUNNING)) return fmi2Error;
    if (!isfinite(time)) return fail(c, "fmi2SetTime: time = %g is not finite", time);
    if (time != c->data.time) point_changed(c); /* the adapter may depend on time */
    c->data.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    fmi2Status s;
    if (!me_allowed(c, "fmi2SetContinuousStates", MODE_CONTINUOUS)) return fmi2Error;
    if (nx != NX || !x) return fail(c, "fmi2SetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    for (k = 0; k < nx; k++)
        if ((s = check_value(c, &REAL_VARS[VR_STATES + k], x[k])) != fmi2OK) return s;
    memcpy(&c->data.v.r[VR_STATES], x, sizeof(double) * NX);
    point_changed(c);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)comp;
    fmi2Status s;
    if (!me_allowed(c, "fmi2GetDerivatives", MODES_RUNNING | MODE_TERMINATED | MODE_ERROR)) return fmi2Error;
    if (nx != NX || !derivatives) return fail(c, "fmi2GetDerivatives: expected %d derivatives, got %u", NX, (unsigned)nx);
    if ((s = update(c)) != fmi2OK) return s;
    memcpy(derivatives, &c->data.v.r[VR_DERIVATIVES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2GetEventIndicators", MODES_GET)) return fmi2Error;
    if (ni != N_EVENT_INDICATORS)
        return fail(c, "fmi2GetEventIndicators: this FMU has %d event indicators, not %u", N_EVENT_INDICATORS,
                    (unsigned)ni);
#if N_EVENT_INDICATORS > 0
    {
        char why[ADAPTER_MESSAGE_SIZE] = "";
        AdapterStatus s;
        if (!eventIndicators) return fail(c, "fmi2GetEventIndicators: null argument");
        size_t i;
        s = adapter_event_indicators(&c->data.v, c->data.time, eventIndicators, why);
        if (s != ADAPTER_OK) return refused(c, s, why);
        for (i = 0; i < ni; i++)
            if (!isfinite(eventIndicators[i]))
                return discard(c, "fmi2GetEventIndicators: event indicator %u = %g is not finite (the state has "
                                  "diverged)", (unsigned)i, eventIndicators[i]);
    }
#else
    (void)eventIndicators;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (!me_allowed(c, "fmi2GetContinuousStates", MODES_GET)) return fmi2Error;
    if (nx != NX || !x) return fail(c, "fmi2GetContinuousStates: expected %d states, got %u", NX, (unsigned)nx);
    memcpy(x, &c->data.v.r[VR_STATES], sizeof(double) * NX);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    Instance *c = (Instance *)comp;
    size_t k;
    if (!me_allowed(c, "fmi2GetNominalsOfContinuousStates", MODES_ANY & ~MODE_INITIALIZATION)) return fmi2Error;
    if (nx != NX || !x_nominal) return fail(c, "fmi2GetNominalsOfContinuousStates: expected %d states", NX);
    for (k = 0; k < nx; k++) x_nominal[k] = REAL_VARS[VR_STATES + k].nominal;
    return fmi2OK;
}
