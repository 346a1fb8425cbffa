/* FMI 2.0 Co-Simulation for any model behind the adapter interface of fmi2_adapter.h,
 * on the common glue of fmi2.c.
 *
 * fmi2DoStep integrates the model's states with an embedded Dormand-Prince 5(4) solver
 * (dopri5.h) under error control: relative tolerance cs_tolerance, or the master's from
 * fmi2SetupExperiment when it gives one, absolute tolerance that times each state's
 * nominal value, steps of at most cs_max_step. Over a communication step each input is
 * its value at the communication point, extrapolated along the first derivative a master
 * gave it with fmi2SetRealInputDerivatives (canInterpolateInputs; 0 until given, and
 * held until given again), so constant unless a derivative is given. The model's events (its event indicators changing
 * sign) are located inside the step on the solver's interpolant and handled there, as a
 * Model-Exchange importer would, e.g. a capture that makes the link rates jump.
 *
 * A step that cannot be completed (the model cannot be evaluated, the step size
 * underflows, or more than CS_MAX_STEPS steps) stops at the last point reached:
 * fmi2DoStep returns fmi2Discard, fmi2GetRealStatus(fmi2LastSuccessfulTime) gives that
 * time, the outputs are those there, and a master may restore an earlier FMU state. */
#include "dopri5.h"
#include "fmi2_glue.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define CS_MAX_STEPS 100000L   /* internal steps a communication step may take */
#define EVENT_TIME_TOL 1e-12   /* s per s of time: the width an event is located to */
#define EVENT_ITERATIONS 100   /* of the Illinois method, far beyond what EVENT_TIME_TOL needs */
#define MAX_REPEATED_EVENTS 16 /* events at one time in a row: more means the model's events do not settle */
#define TIME_MATCH 1e-9        /* relative: a communication point this close to the instance's time is it */
#define NZ AT_LEAST_ONE(N_EVENT_INDICATORS)

/* The solver's arrays, in the instance's scratch memory. */
typedef struct {
    Dopri5Work w;
    double *x;    /* the state at the current time */
    double *xe;   /* interpolated state while locating an event */
    double *atol; /* absolute tolerance of each state */
    double *z0;   /* event indicators at the current time */
    double *z1;   /* at the end of the trial step */
    double *ze;   /* at a point inside it */
} Scratch;

#define SCRATCH_DOUBLES (12 * NX + 3 * NZ)

static int have_scratch(Instance *c, Scratch *s)
{
    double *p;
    int i;
    if (!c->solver) c->solver = (double *)c->cb.allocateMemory(SCRATCH_DOUBLES, sizeof(double));
    if (!(p = c->solver)) return 0;
    s->w.nx = NX;
    for (i = 0; i < 7; i++) s->w.k[i] = p + i * NX;
    s->w.xs = p + 7 * NX;
    s->w.err = p + 8 * NX;
    s->x = p + 9 * NX;
    s->xe = p + 10 * NX;
    s->atol = p + 11 * NX;
    s->z0 = p + 12 * NX;
    s->z1 = s->z0 + NZ;
    s->ze = s->z1 + NZ;
    return 1;
}

/* The model over one communication step: a working copy of the values, with the inputs
 * extrapolated from the communication point t0, and why an evaluation failed. */
typedef struct {
    Instance *c;
    Values work;
    double t0;
    double u0[AT_LEAST_ONE(NU)];
    char why[ADAPTER_MESSAGE_SIZE];
} Step;

static void set_point(Step *s, double t, const double *x)
{
    int j;
    memcpy(&s->work.r[VR_STATES], x, sizeof(double) * NX);
    for (j = 0; j < NU; j++) s->work.r[VR_INPUTS + j] = s->u0[j] + s->c->data.input_derivative[j] * (t - s->t0);
}

static int rhs(void *context, double t, const double *x, double *dx)
{
    Step *s = (Step *)context;
    set_point(s, t, x);
    if (adapter_evaluate(&s->work, t, NULL, s->why) != ADAPTER_OK) return 1;
    memcpy(dx, &s->work.r[VR_DERIVATIVES], sizeof(double) * NX);
    return 0;
}

static int indicators(Step *s, double t, const double *x, double *z)
{
#if N_EVENT_INDICATORS > 0
    set_point(s, t, x);
    return adapter_event_indicators(&s->work, t, z, s->why) != ADAPTER_OK;
#else
    (void)s, (void)t, (void)x, (void)z;
    return 0;
#endif
}

static int negative(double z) { return z < 0.0; }

/* Where indicator i changes sign between the ends of an accepted step from (t, x) to
 * (t + h, xs): the fraction theta of the step at the right end of a bracket narrower
 * than EVENT_TIME_TOL, by the Illinois method on the cubic Hermite interpolant; ze[i]
 * is the indicator there. Returns nonzero if an indicator could not be evaluated. */
static int locate(Step *s, Scratch *m, int i, double t, double h, double *theta, double *z_right)
{
    double a = 0.0, b = 1.0, fa = m->z0[i], fb = m->z1[i];
    int side = 0, k;
    for (k = 0; k < EVENT_ITERATIONS && (b - a) * h > EVENT_TIME_TOL * fmax(1.0, fabs(t)); k++) {
        double mid = b - fb * (b - a) / (fb - fa);
        if (!(mid > a && mid < b)) mid = 0.5 * (a + b);
        dopri5_hermite(NX, mid, h, m->x, m->w.xs, m->w.k[0], m->w.k[6], m->xe);
        if (indicators(s, t + mid * h, m->xe, m->ze)) return 1;
        if (negative(m->ze[i]) == negative(fa)) {
            a = mid, fa = m->ze[i];
            if (side == -1) fb *= 0.5;
            side = -1;
        } else {
            b = mid, fb = m->ze[i];
            if (side == 1) fa *= 0.5;
            side = 1;
        }
    }
    *theta = b;
    *z_right = fb;
    return 0;
}

/* The earliest sign change of any indicator over the accepted step, as locate(); 0 if none. */
static int crossing(Step *s, Scratch *m, double t, double h, double *theta, int *which, double *z_right,
                    int *failed)
{
    int i, found = 0;
    *failed = 0;
    for (i = 0; i < N_EVENT_INDICATORS; i++) {
        double th, zr;
        if (negative(m->z0[i]) == negative(m->z1[i])) continue;
        if (locate(s, m, i, t, h, &th, &zr)) {
            *failed = 1;
            return 0;
        }
        if (!found || th < *theta) {
            *theta = th;
            *which = i;
            *z_right = zr;
        }
        found = 1;
    }
    return found;
}

/* The model's event at (t, x): its discrete variables, and the states when they jump.
 * Then the slope and the indicators there; an indicator the event left on the side it
 * was located on keeps that side, so the same event is not found again. */
static int handle_event(Step *s, Scratch *m, double t, int which, double z_right)
{
#if N_EVENT_INDICATORS > 0
    int changed = 0, states_changed = 0;
    set_point(s, t, m->x);
    if (adapter_event(&s->work, t, &changed, &states_changed, s->why) != ADAPTER_OK) return 1;
    if (changed) log_message(s->c, fmi2OK, "logAll", "event at t = %g: %s", t, s->why);
    if (states_changed) memcpy(m->x, &s->work.r[VR_STATES], sizeof(double) * NX);
    if (rhs(s, t, m->x, m->w.k[0]) || indicators(s, t, m->x, m->z0)) return 1;
    if (!changed) m->z0[which] = z_right;
    return 0;
#else
    (void)s, (void)m, (void)t, (void)which, (void)z_right;
    return 0;
#endif
}

/* The relative tolerance and the largest step of the embedded solver. */
static void settings(const Instance *c, double *rtol, double *max_step)
{
    *rtol = c->data.tolerance_defined ? c->data.tolerance : c->data.v.r[VR_cs_tolerance];
    *max_step = c->data.v.r[VR_cs_max_step];
}

/* The values at time t after a step that reached it: the states, the inputs extrapolated
 * there (their derivatives hold on), the discrete variables its events set. */
static void commit(Instance *c, Step *s, const Scratch *m, double t, double step_guess)
{
    set_point(s, t, m->x);
    c->data.v = s->work;
    c->data.time = t;
    c->data.step_guess = step_guess;
    c->data.last_successful_time = t;
    point_changed(c);
}

/* Stops the step at the last point reached, t, and says why. */
static fmi2Status stop(Instance *c, Step *s, const Scratch *m, double t, double t_end, double h, const char *why)
{
    commit(c, s, m, t, h);
    enter_mode(c, MODE_STEP_FAILED);
    c->data.last_step_status = fmi2Discard;
    return discard(c, "fmi2DoStep: stopped at t = %.9g s short of %.9g s: %s", t, t_end, why);
}

static int underflow(double h, double t) { return h < 1e-12 * fmax(1.0, fabs(t)); }

/* The step reached t_end: the values there, and the outputs; a step whose end cannot be
 * evaluated has failed there. */
static fmi2Status finish(Instance *c, Step *s, const Scratch *m, double t_end, double h)
{
    fmi2Status status;
    commit(c, s, m, t_end, h);
    status = update(c);
    c->data.last_step_status = status;
    if (status == fmi2Discard) enter_mode(c, MODE_STEP_FAILED);
    return status;
}

/* The state at the event found in the accepted step from t of size `step` (at fraction
 * theta of it), into m->x: the accepted step itself if the event is at its end, else a
 * shorter step from t (k[0] still holds the slope there). */
static int to_event(Step *s, Scratch *m, double t, double step, double theta)
{
    if (theta < 1.0 && dopri5_try(rhs, s, t, m->x, theta * step, &m->w)) return 1;
    memcpy(m->x, m->w.xs, sizeof(double) * NX);
    return 0;
}

/* Integrates from the instance's time, which is t0, to t_end. */
static fmi2Status advance(Instance *c, Scratch *m, double t0, double t_end)
{
    Step s;
    double t = t0, rtol, max_step, h, theta = 1.0, z_right = 0.0, last_event = -INFINITY;
    long steps = 0;
    int i, which = 0, failed, repeats = 0;
    s.c = c;
    s.work = c->data.v;
    s.t0 = t0;
    s.why[0] = '\0';
    memcpy(s.u0, &c->data.v.r[VR_INPUTS], sizeof(double) * NU);
    memcpy(m->x, &c->data.v.r[VR_STATES], sizeof(double) * NX);
    settings(c, &rtol, &max_step);
    for (i = 0; i < NX; i++) m->atol[i] = rtol * REAL_VARS[VR_STATES + i].nominal;
    h = c->data.step_guess > 0.0 ? c->data.step_guess : t_end - t;
    if (rhs(&s, t, m->x, m->w.k[0]) || indicators(&s, t, m->x, m->z0)) return stop(c, &s, m, t, t_end, h, s.why);
    while (t < t_end) {
        const double wanted = fmin(h, max_step), step = fmin(wanted, t_end - t);
        const double t_next = step >= t_end - t ? t_end : t + step;
        double norm;
        int accepted;
        if (++steps > CS_MAX_STEPS) return stop(c, &s, m, t, t_end, h, "more internal steps than CS_MAX_STEPS");
        if (dopri5_try(rhs, &s, t, m->x, step, &m->w)) {
            h = 0.25 * step; /* outside the model's domain: a shorter step may stay inside */
            if (underflow(h, t)) return stop(c, &s, m, t, t_end, h, s.why);
            continue;
        }
        norm = dopri5_error_norm(NX, m->w.err, m->x, m->w.xs, rtol, m->atol);
        accepted = norm <= 1.0; /* a NaN norm is not */
        h = dopri5_next_step(step, isnan(norm) ? 10.0 : norm);
        if (accepted && step < wanted) h = fmax(h, wanted); /* cut short to end on t_end: keep the step */
        if (!accepted || indicators(&s, t_next, m->w.xs, m->z1)) {
            if (accepted) h = 0.25 * step;
            if (underflow(h, t)) return stop(c, &s, m, t, t_end, h, accepted ? s.why : "step size underflow");
            continue;
        }
        if (crossing(&s, m, t, step, &theta, &which, &z_right, &failed) || failed) {
            if (failed || to_event(&s, m, t, step, theta)) return stop(c, &s, m, t, t_end, h, s.why);
            t = theta >= 1.0 ? t_next : fmin(t + theta * step, t_end);
            repeats = t - last_event <= EVENT_TIME_TOL * fmax(1.0, fabs(t)) ? repeats + 1 : 0;
            last_event = t;
            if (repeats > MAX_REPEATED_EVENTS)
                return stop(c, &s, m, t, t_end, h, "the model's events repeat without time advancing");
            if (handle_event(&s, m, t, which, z_right)) return stop(c, &s, m, t, t_end, h, s.why);
            continue;
        }
        t = t_next;
        memcpy(m->x, m->w.xs, sizeof(double) * NX);
        memcpy(m->w.k[0], m->w.k[6], sizeof(double) * NX); /* first same as last */
        memcpy(m->z0, m->z1, sizeof(double) * NZ);
    }
    return finish(c, &s, m, t, h);
}

/* A Co-Simulation function's checks: the instance's interface, then its mode. */
static int cs_allowed(Instance *c, const char *function, int modes)
{
    return of_interface(c, function, fmi2CoSimulation) && allowed(c, function, modes);
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)comp;
    const double t = c ? c->data.time : 0.0;
    Scratch m;
    (void)noSetFMUStatePriorToCurrentPoint; /* the instance keeps no history to free */
    if (!cs_allowed(c, "fmi2DoStep", MODE_STEP_COMPLETE)) return fmi2Error;
    if (!(isfinite(communicationStepSize) && communicationStepSize > 0.0))
        return fail(c, "fmi2DoStep: communicationStepSize = %g is not allowed: it must be finite and positive",
                    communicationStepSize);
    if (!(fabs(currentCommunicationPoint - t) <= TIME_MATCH * fmax(1.0, fabs(t))))
        return fail(c, "fmi2DoStep: currentCommunicationPoint = %.17g s is not the instance's time, %.17g s",
                    currentCommunicationPoint, t);
    if (!have_scratch(c, &m)) return fail(c, "fmi2DoStep: out of memory");
    c->data.time = currentCommunicationPoint; /* the master's time grid */
    return advance(c, &m, currentCommunicationPoint, currentCommunicationPoint + communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!of_interface(c, "fmi2CancelStep", fmi2CoSimulation)) return fmi2Error;
    return fail(c, "fmi2CancelStep: no step is in progress: fmi2DoStep returns only when its step is done");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    fmi2Status status = fmi2OK;
    size_t k;
    if (!cs_allowed(c, "fmi2SetRealInputDerivatives", MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE))
        return fmi2Error;
    if (nvr > 0 && (!vr || !order || !value)) return fail(c, "fmi2SetRealInputDerivatives: null argument");
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= N_REALS || REAL_VARS[vr[k]].kind != KIND_INPUT)
            return fail(c, "fmi2SetRealInputDerivatives: value reference %u is not a Real input", (unsigned)vr[k]);
        if (order[k] < 1)
            return fail(c, "fmi2SetRealInputDerivatives: order %d of %s is not allowed: must be at least 1",
                        (int)order[k], REAL_VARS[vr[k]].name);
        if (!isfinite(value[k]))
            return fail(c, "fmi2SetRealInputDerivatives: the derivative of %s must be finite, not %g",
                        REAL_VARS[vr[k]].name, value[k]);
    }
    for (k = 0; k < nvr; k++) {
        if (order[k] == 1) {
            c->data.input_derivative[vr[k] - VR_INPUTS] = value[k];
            continue;
        }
        log_message(c, fmi2Warning, "logStatusWarning",
                    "fmi2SetRealInputDerivatives: the derivative of order %d of %s is ignored: only first "
                    "derivatives are used (the inputs are extrapolated linearly)", (int)order[k],
                    REAL_VARS[vr[k]].name);
        status = fmi2Warning;
    }
    return status;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr, (void)order, (void)value;
    if (!cs_allowed(c, "fmi2GetRealOutputDerivatives",
                    MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR))
        return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return fail(c, "fmi2GetRealOutputDerivatives: this FMU provides no output derivatives "
                   "(maxOutputDerivativeOrder=\"0\")");
}

#define MODES_STATUS (MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED)

#define NOT_PROVIDED (-1) /* a status function that answers no kind */

/* What every status function checks, in this order: the mode, then (for one that
 * answers a kind) the value to write, then the kind asked, which must be `provided`.
 * fmi2OK: the caller writes the value. fmi2DoStep runs synchronously, so no kind but
 * those answered is available. */
static fmi2Status status_asked(Instance *c, const char *function, const void *value, int kind, int provided)
{
    if (!cs_allowed(c, function, MODES_STATUS)) return fmi2Error;
    if (provided != NOT_PROVIDED && !value) return fail(c, "%s: null argument", function);
    if (kind != provided)
        return discard(c, "%s: status kind %d is not available here (fmi2DoStep runs synchronously)", function,
                       kind);
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = (Instance *)comp;
    fmi2Status r = status_asked(c, "fmi2GetStatus", value, s, fmi2DoStepStatus);
    if (r == fmi2OK) *value = c->data.last_step_status;
    return r;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    fmi2Status r = status_asked(c, "fmi2GetRealStatus", value, s, fmi2LastSuccessfulTime);
    if (r == fmi2OK) *value = c->data.last_successful_time;
    return r;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    return status_asked((Instance *)comp, "fmi2GetIntegerStatus", value, s, NOT_PROVIDED);
}

/* The FMU never asks to end the simulation: fmi2Terminated is false. */
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2Status r = status_asked((Instance *)comp, "fmi2GetBooleanStatus", value, s, fmi2Terminated);
    if (r == fmi2OK) *value = fmi2False;
    return r;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    return status_asked((Instance *)comp, "fmi2GetStringStatus", value, s, NOT_PROVIDED);
}
