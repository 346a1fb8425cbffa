/* What every FMI front shares (glue.h): the instance's life, logging, the checks of
 * modes, value references and values, the model's evaluation and events, and the FMU
 * state with its checks as untrusted input.
 *
 * Failures are of two kinds. A point outside the model's domain (a state or an input
 * given outside its range or not finite while running, or an evaluation the adapter
 * discards) is GLUE_DISCARD and leaves the instance as it was, so an importer may
 * retry, e.g. with a smaller step. Misuse (a call in the wrong mode, an unknown value
 * reference, a null pointer, parameters or start values that cannot be used) is
 * GLUE_ERROR and puts the instance in the error state. */
#include "glue.h"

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
    Interface type;               /* and of the same interface */
    Data data;
} Snapshot;

/* ---------------------------------------------------------------- life */

void set_defaults(Data *d)
{
    int k;
    memset(d, 0, sizeof *d);
    for (k = 0; k < N_REALS; k++) d->v.r[k] = REAL_VARS[k].start;
    for (k = 0; k < N_INTEGERS; k++) d->v.i[k] = (int)INTEGER_VARS[k].start;
    for (k = 0; k < N_BOOLEANS; k++) d->v.b[k] = BOOLEAN_VARS[k].start != 0.0;
    d->mode = MODE_INSTANTIATED;
}

void instance_init(Instance *c, const char *name, Interface type, Host host, int logging)
{
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->type = type;
    c->host = host;
    c->logging = logging;
    set_defaults(&c->data);
    c->jacobian.state = JACOBIAN_UNASKED;
    c->jacobian.columns = NULL;
    c->jacobian.workspace = NULL;
    c->solver = NULL;
    c->tunables_unchecked = 0;
}

void instance_release(Instance *c)
{
    if (c->jacobian.columns) c->host.release(c, c->jacobian.columns);
    if (c->jacobian.workspace) c->host.release(c, c->jacobian.workspace);
    if (c->solver) c->host.release(c, c->solver);
}

/* ---------------------------------------------------------------- changes */

void forget_jacobian(Instance *c) { c->jacobian.state = JACOBIAN_UNASKED; }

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

/* The message fmt formats from ap, after prefix, to the importer's logger; GLUE_OK
 * messages only with debug logging on. */
static void log_va(Instance *c, Status status, const char *category, const char *prefix, const char *fmt,
                   va_list ap)
{
    char buf[1024];
    int n;
    if (!c->host.log) return;
    if (status == GLUE_OK && !c->logging) return;
    n = snprintf(buf, sizeof buf, "%s", prefix);
    vsnprintf(buf + n, sizeof buf - n, fmt, ap);
    c->host.log(c, status, category, buf);
}

void log_message(Instance *c, Status status, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    log_va(c, status, category, "", fmt, ap);
    va_end(ap);
}

Status fail(Instance *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    log_va(c, GLUE_ERROR, "logStatusError", "", fmt, ap);
    va_end(ap);
    enter_mode(c, MODE_ERROR);
    return GLUE_ERROR;
}

Status discard(Instance *c, const char *fmt, ...)
{
    char at[64];
    va_list ap;
    snprintf(at, sizeof at, "at t = %g: ", c->data.time);
    va_start(ap, fmt);
    log_va(c, GLUE_DISCARD, "logStatusDiscard", at, fmt, ap);
    va_end(ap);
    return GLUE_DISCARD;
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
    log_message(c, GLUE_ERROR, "logStatusError", "%s: not allowed when the instance is %s", function,
                mode_name(c->data.mode));
    enter_mode(c, MODE_ERROR);
    return 0;
}

static const char *interface_name(Interface type)
{
    return type == INTERFACE_ME ? "Model Exchange" : "Co-Simulation";
}

int of_interface(Instance *c, const char *function, Interface type)
{
    if (!c) return 0;
    if (c->type == type) return 1;
    log_message(c, GLUE_ERROR, "logStatusError", "%s is a %s function; this instance is for %s", function,
                interface_name(type), interface_name(c->type));
    enter_mode(c, MODE_ERROR);
    return 0;
}

int bad_vr(Instance *c, const char *function, unsigned vr, size_t count)
{
    if (vr < count) return 0;
    fail(c, "%s: value reference %u does not exist", function, vr);
    return 1;
}

static void range_text(const VarInfo *v, char *buf, size_t len)
{
    snprintf(buf, len, "%c%g, %g%c", v->lo_open ? '(' : '[', v->lo, v->hi, v->hi_open ? ')' : ']');
}

int in_range(const VarInfo *v, double value)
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
Status check_value(Instance *c, const VarInfo *v, double value)
{
    char why[512];
    int running = (c->data.mode & (MODES_RUNNING | MODE_STEP_COMPLETE)) != 0;
    if (in_range(v, value)) return GLUE_OK;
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

Status check_set(Instance *c, const char *function, const VarInfo *vars, size_t count, unsigned vr,
                 const double *value)
{
    const VarInfo *v;
    if (bad_vr(c, function, vr, count)) return GLUE_ERROR;
    v = &vars[vr];
    if (v->kind == KIND_PARAMETER && (c->data.mode & (MODES_RUNNING | MODE_STEP_COMPLETE))) c->tunables_unchecked = 1;
    if (!settable(c, v)) {
        if (v->kind == KIND_OUTPUT || v->kind == KIND_DERIVATIVE)
            return fail(c, "%s is computed by the model and cannot be set", v->name);
        return fail(c, "%s cannot be set in the current state of the instance", v->name);
    }
    return value ? check_value(c, v, *value) : GLUE_OK;
}

/* ---------------------------------------------------------------- the model */

Status refused(Instance *c, AdapterStatus s, const char *why)
{
    return s == ADAPTER_DISCARD ? discard(c, "%s", why) : fail(c, "%s", why);
}

int not_finite(const double *r, char *why, size_t len)
{
    int i;
    for (i = 0; i < N_RESULTS; i++) {
        const int k = RESULT_VRS[i];
        if (!isfinite(r[k])) {
            snprintf(why, len, "%s = %g: the model's result is not finite (the state has diverged)",
                     REAL_VARS[k].name, r[k]);
            return 1;
        }
    }
    return 0;
}

const char *tunables_problem(Instance *c)
{
    const char *problem = NULL;
    if (c->tunables_unchecked) { /* tunables set one call at a time must agree once they are used */
        problem = adapter_parameters_problem(&c->data.v);
        if (!problem) c->tunables_unchecked = 0;
    }
    return problem;
}

Status update(Instance *c)
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    AdapterStatus s;
    const char *problem;
    if (c->data.valid) return GLUE_OK;
    problem = tunables_problem(c);
    if (problem) return fail(c, "%s", problem);
    s = adapter_evaluate(&c->data.v, c->data.time, NULL, why);
    if (s != ADAPTER_OK) return refused(c, s, why);
    if (not_finite(c->data.v.r, why, sizeof why)) return discard(c, "%s", why);
    c->data.valid = 1;
    return GLUE_OK;
}

Status event_update(Instance *c, int *states_changed)
{
    *states_changed = 0;
#if N_EVENT_INDICATORS > 0
    {
        char why[ADAPTER_MESSAGE_SIZE] = "";
        int changed = 0;
        AdapterStatus s = adapter_event(&c->data.v, c->data.time, &changed, states_changed, why);
        if (s != ADAPTER_OK) return refused(c, s, why);
        if (changed) {
            point_changed(c);
            log_message(c, GLUE_OK, "logAll", "event at t = %g: %s", c->data.time, why);
        }
    }
#else
    (void)c;
#endif
    return GLUE_OK;
}

Status event_indicators(Instance *c, const char *function, double *z)
{
#if N_EVENT_INDICATORS > 0
    char why[ADAPTER_MESSAGE_SIZE] = "";
    AdapterStatus s;
    size_t i;
    if (!z) return fail(c, "%s: null argument", function);
    s = adapter_event_indicators(&c->data.v, c->data.time, z, why);
    if (s != ADAPTER_OK) return refused(c, s, why);
    for (i = 0; i < N_EVENT_INDICATORS; i++)
        if (!isfinite(z[i]))
            return discard(c, "%s: event indicator %u = %g is not finite (the state has diverged)", function,
                           (unsigned)i, z[i]);
#else
    (void)c, (void)function, (void)z;
#endif
    return GLUE_OK;
}

/* The adapter completes the start values; a model that cannot be evaluated there is
 * an unusable setup, not a point to retry. */
Status exit_initialization(Instance *c)
{
    char note[ADAPTER_MESSAGE_SIZE] = "";
    AdapterStatus s;
    Status status;
    s = adapter_initialize(&c->data.v, note);
    if (s != ADAPTER_OK) return fail(c, "%s", note);
    if (note[0]) log_message(c, GLUE_OK, "logAll", "%s", note);
    point_changed(c);
    status = update(c);
    if (status == GLUE_DISCARD) return fail(c, "the model cannot be evaluated at the start values");
    if (status != GLUE_OK) return status;
    if (c->type == INTERFACE_ME) {
        enter_mode(c, MODE_EVENT);
        return GLUE_OK;
    }
    enter_mode(c, MODE_STEP_COMPLETE); /* Co-Simulation: ready for the first step, from the start time */
    c->data.step_guess = 0.0;
    c->data.last_successful_time = c->data.time;
    c->data.last_step_status = GLUE_OK;
    return GLUE_OK;
}

/* ---------------------------------------------------------------- FMU state */

size_t snapshot_size(void) { return sizeof(Snapshot); }

void snapshot_take(const Instance *c, void *snapshot)
{
    Snapshot *s = (Snapshot *)snapshot;
    s->magic = STATE_MAGIC;
    s->size = sizeof(Snapshot);
    s->n = TABLE_N;
    memcpy(s->guid, MODEL_GUID, sizeof MODEL_GUID);
    s->type = c->type;
    s->data = c->data;
}

int snapshot_header_problem(const Instance *c, const void *snapshot, char *why, size_t len)
{
    const Snapshot *s = (const Snapshot *)snapshot;
    if (s->magic != STATE_MAGIC || s->size != sizeof(Snapshot))
        snprintf(why, len, "not a state of this FMU (magic %#x, size %u; this FMU's are %#x, %u)", s->magic,
                 s->size, STATE_MAGIC, (unsigned)sizeof(Snapshot));
    else if (s->n != TABLE_N)
        snprintf(why, len, "n = %d is not allowed: the state is of an FMU with arrays of %d, this one's have %d",
                 s->n, s->n, TABLE_N);
    else if (memcmp(s->guid, MODEL_GUID, sizeof MODEL_GUID) != 0)
        snprintf(why, len, "guid: the state is of another FMU (this FMU's GUID is %s)", MODEL_GUID);
    else if (s->type != INTERFACE_ME && s->type != INTERFACE_CS)
        snprintf(why, len, "type = %d is not allowed: must be Model Exchange (0) or Co-Simulation (1)",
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

/* The modes of an instance whose parameters were checked at the end of initialization. */
#define MODES_INITIALIZED (MODES_RUNNING | MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED)

/* Whether the values of a state cannot be this instance's; if so, why, naming the field
 * (the model's own checks of its parameters too, once they were made). */
static int data_problem(const Instance *c, const Data *d, char *why, size_t len)
{
    const int modes = c->type == INTERFACE_ME ? MODES_ME : MODES_CS;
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
    else if (!(d->last_step_status >= GLUE_OK && d->last_step_status <= GLUE_PENDING))
        snprintf(why, len, "last_step_status = %d is not allowed: must be a status, 0 to 5",
                 (int)d->last_step_status);
    else if (!is_flag(d->tolerance_defined))
        snprintf(why, len, "tolerance_defined = %d is not allowed: must be 0 or 1", d->tolerance_defined);
    else if (c->type == INTERFACE_CS && d->tolerance_defined && !(d->tolerance > 0.0 && d->tolerance < 1.0))
        snprintf(why, len, "tolerance = %g is not allowed: must be in (0, 1)", d->tolerance);
    else if ((d->mode & MODES_INITIALIZED) && adapter_parameters_problem(&d->v))
        snprintf(why, len, "%s", adapter_parameters_problem(&d->v));
    else
        return 0;
    return 1;
}

int snapshot_problem(const Instance *c, const void *snapshot, char *why, size_t len)
{
    return snapshot_header_problem(c, snapshot, why, len) || data_problem(c, &((const Snapshot *)snapshot)->data,
                                                                          why, len);
}

int serialized_problem(const Instance *c, const void *bytes, char *why, size_t len)
{
    Snapshot s;
    memcpy(&s, bytes, sizeof s);
    return snapshot_problem(c, &s, why, len);
}

void snapshot_restore(Instance *c, const void *snapshot)
{
    c->data = ((const Snapshot *)snapshot)->data;
    forget_jacobian(c);
}
