/* The capture of targets (model_adapter.h's adapter_event_indicators and adapter_event)
 * for a cable adapter whose tip catches payloads waiting at points, in the plane or in
 * space. The targets are taken in order; the event indicator changes sign at each closest
 * approach of the tip to the next one, and at that event, if the tip is within
 * capture_radius of it, the payload joins the tip (m_captured), with the link rates
 * jumping as the equations' impulsive capture gives when the target's capture is
 * impulsive. The adapter that includes this file defines first
 *   MODEL_PARAMS            its parameter struct (as for adapter_evaluate.inc),
 *   TARGET_OUTPUTS          the struct of the cable's outputs: the tip and the jumped rates,
 *   TARGET_EVAL             CableStatus TARGET_EVAL(const MODEL_PARAMS *, const Values *,
 *                                                   TARGET_OUTPUTS *), the cable at the
 *                           instance's state and inputs,
 *   TARGET_M_CAPTURE(p)     the m_capture field of the MODEL_PARAMS p, which makes the
 *                           evaluation give the rates just after an impulsive capture,
 *   TARGET_AXES(AXIS)       AXIS(a) for each axis a of the targets' positions, whose
 *                           variables are target_a and the tip's outputs a_tip and va_tip,
 *   TARGET_RATES(RATE)      RATE(INDEX, w) for each rate a capture makes jump: the states
 *                           from INDEX(n) on, one a link, take the output w_captured,
 * the variables target_n, target_m, target_impulsive, capture_radius, captured and
 * m_captured, and the static functions load_params and outside_domain of
 * adapter_evaluate.inc. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#define REACH_SLACK_M 1e-6 /* see captures() */

#define TARGET_AXIS_COUNT(a) +1
#define TARGET_OFFSET(a) y->a##_tip - v->r[VR_target_##a + target],
#define TARGET_VELOCITY(a) y->v##a##_tip,

enum { TARGET_DIMS = 0 TARGET_AXES(TARGET_AXIS_COUNT) }; /* 2 in the plane, 3 in space */

/* The length of a vector of the targets' axes: hypot's in the plane; in space, where C
 * has no hypot of three, the root of the sum of squares. */
static double length(const double a[TARGET_DIMS])
{
    double squares;
    int k;
    if (TARGET_DIMS == 2) return hypot(a[0], a[1]);
    squares = a[0] * a[0];
    for (k = 1; k < TARGET_DIMS; k++) squares += a[k] * a[k];
    return sqrt(squares);
}

/* The tip relative to the target of index `target` (0-based): its distance, m, and the
 * rate of half its square, (r_tip - r_target) . v_tip, m^2/s, which changes sign from -
 * to + at each closest approach. */
static void toward_target(const Values *v, int target, const TARGET_OUTPUTS *y, double *distance, double *rate)
{
    const double offset[TARGET_DIMS] = {TARGET_AXES(TARGET_OFFSET)};
    const double velocity[TARGET_DIMS] = {TARGET_AXES(TARGET_VELOCITY)};
    int k;
    *distance = length(offset);
    *rate = offset[0] * velocity[0];
    for (k = 1; k < TARGET_DIMS; k++) *rate += offset[k] * velocity[k];
}

/* Whether the target of index `target` is captured at this state: the tip within
 * capture_radius of it at its closest approach (an importer locates the event only to
 * its tolerance, so a tip REACH_SLACK_M short of it counts). */
static int captures(const Values *v, int target, const TARGET_OUTPUTS *y)
{
    const double velocity[TARGET_DIMS] = {TARGET_AXES(TARGET_VELOCITY)};
    double distance, rate;
    toward_target(v, target, y, &distance, &rate);
    return distance <= v->r[VR_capture_radius] && rate >= -REACH_SLACK_M * length(velocity);
}

#undef TARGET_AXIS_COUNT
#undef TARGET_OFFSET
#undef TARGET_VELOCITY

AdapterStatus adapter_event_indicators(const Values *v, double t, double *z, char message[ADAPTER_MESSAGE_SIZE])
{
    MODEL_PARAMS p;
    TARGET_OUTPUTS y;
    CableStatus s;
    double distance;
    (void)t;
    if (v->i[VR_captured] >= v->i[VR_target_n]) {
        z[0] = 1.0; /* no target left: never a sign change */
        return ADAPTER_OK;
    }
    load_params(v, &p);
    s = TARGET_EVAL(&p, v, &y);
    if (s != CABLE_OK) return outside_domain(s, v, message);
    toward_target(v, v->i[VR_captured], &y, &distance, &z[0]);
    return ADAPTER_OK;
}

#define TARGET_JUMP(index, w) memcpy(&v->r[VR_STATES + index(TABLE_N)], y.w##_captured, TABLE_N * sizeof(double));

/* Captures the target of index `target` (0-based) at the state in v: its payload joins
 * the tip, and an impulsive capture sets the rates of TARGET_RATES to those just after it. */
static AdapterStatus capture_target(Values *v, int target, int *states_changed, char *message)
{
    MODEL_PARAMS p;
    TARGET_OUTPUTS y;
    CableStatus s;
    load_params(v, &p);
    if (v->b[VR_target_impulsive + target]) {
        TARGET_M_CAPTURE(p) = v->r[VR_target_m + target];
        s = TARGET_EVAL(&p, v, &y);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        TARGET_RATES(TARGET_JUMP)
        *states_changed = 1;
    }
    v->r[VR_m_captured] += v->r[VR_target_m + target];
    v->i[VR_captured] = target + 1;
    return ADAPTER_OK;
}

#undef TARGET_JUMP

AdapterStatus adapter_event(Values *v, double t, int *changed, int *states_changed,
                            char message[ADAPTER_MESSAGE_SIZE])
{
    Values next = *v; /* v is written only if every capture succeeds */
    MODEL_PARAMS p;
    TARGET_OUTPUTS y;
    CableStatus s;
    int first = v->i[VR_captured];
    (void)t;
    *changed = *states_changed = 0;
    while (next.i[VR_captured] < next.i[VR_target_n]) {
        int target = next.i[VR_captured];
        load_params(&next, &p);
        s = TARGET_EVAL(&p, &next, &y);
        if (s != CABLE_OK) return outside_domain(s, &next, message);
        if (!captures(&next, target, &y)) break;
        if (capture_target(&next, target, states_changed, message) != ADAPTER_OK) return ADAPTER_DISCARD;
    }
    if (next.i[VR_captured] == first) return ADAPTER_OK;
    snprintf(message, ADAPTER_MESSAGE_SIZE, "targets %d to %d captured, %g kg carried", first + 1,
             next.i[VR_captured], next.r[VR_m_captured]);
    *changed = 1;
    *v = next;
    return ADAPTER_OK;
}
