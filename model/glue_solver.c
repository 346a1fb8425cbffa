/* Co-Simulation's embedded solver for every FMI front (glue.h).
 *
 * A step integrates the model's states with an embedded Dormand-Prince 5(4) solver
 * (dopri5.h) under error control: relative tolerance cs_tolerance, or the importer's
 * when it gives one, absolute tolerance that times each state's nominal value, steps of
 * at most cs_max_step. Over a communication step each input is its value at the
 * communication point, extrapolated along the first derivative a master gave it (0
 * until given, and held until given again). The model's events (its event indicators
 * changing sign) are located inside the step on the solver's interpolant and handled
 * there, as a Model-Exchange importer would, e.g. a capture that makes the link rates jump.
 *
 * A step that cannot be completed (the model cannot be evaluated, the step size
 * underflows, or more than CS_MAX_STEPS steps) stops at the last point reached:
 * GLUE_DISCARD, the instance at a failed step, its last successful time that point's,
 * the outputs those there; an importer may restore an earlier FMU state. */
#include "dopri5.h"
#include "glue.h"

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
    if (!c->solver) c->solver = (double *)c->host.allocate(c, SCRATCH_DOUBLES, sizeof(double));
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
    const char *function; /* the front's step function, for messages */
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
    if (changed) log_message(s->c, GLUE_OK, "logAll", "event at t = %g: %s", t, s->why);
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
static Status stop(Instance *c, Step *s, const Scratch *m, double t, double t_end, double h, const char *why)
{
    commit(c, s, m, t, h);
    enter_mode(c, MODE_STEP_FAILED);
    c->data.last_step_status = GLUE_DISCARD;
    return discard(c, "%s: stopped at t = %.9g s short of %.9g s: %s", s->function, t, t_end, why);
}

static int underflow(double h, double t) { return h < 1e-12 * fmax(1.0, fabs(t)); }

/* The step reached t_end: the values there, and the outputs; a step whose end cannot be
 * evaluated has failed there. */
static Status finish(Instance *c, Step *s, const Scratch *m, double t_end, double h)
{
    Status status;
    commit(c, s, m, t_end, h);
    status = update(c);
    c->data.last_step_status = status;
    if (status == GLUE_DISCARD) enter_mode(c, MODE_STEP_FAILED);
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
static Status advance(Instance *c, const char *function, Scratch *m, double t0, double t_end)
{
    Step s;
    double t = t0, rtol, max_step, h, theta = 1.0, z_right = 0.0, last_event = -INFINITY;
    long steps = 0;
    int i, which = 0, failed, repeats = 0;
    s.c = c;
    s.function = function;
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

Status cosimulation_step(Instance *c, const char *function, double t0, double h)
{
    const double t = c ? c->data.time : 0.0;
    Scratch m;
    if (!of_interface(c, function, INTERFACE_CS) || !allowed(c, function, MODE_STEP_COMPLETE)) return GLUE_ERROR;
    if (!(isfinite(h) && h > 0.0))
        return fail(c, "%s: communicationStepSize = %g is not allowed: it must be finite and positive", function, h);
    if (!(fabs(t0 - t) <= TIME_MATCH * fmax(1.0, fabs(t))))
        return fail(c, "%s: currentCommunicationPoint = %.17g s is not the instance's time, %.17g s", function, t0,
                    t);
    if (!have_scratch(c, &m)) return fail(c, "%s: out of memory", function);
    c->data.time = t0; /* the master's time grid */
    return advance(c, function, &m, t0, t0 + h);
}
