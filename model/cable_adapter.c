/* The cable model behind the generic FMI glue (model_adapter.h): parameters in,
 * outputs out, the towed equilibrium at initialization, and the capture of targets.
 *
 * Which variable feeds which CableParams field, and which CableOutputs field feeds
 * which variable, come from the generated cable_tables.h. The parameters read here by
 * name (start_at_equilibrium, the targets and capture_radius) are settings of the
 * adapter: the cable's equations know nothing of targets. The targets are taken in
 * order; the event indicator changes sign at each closest approach of the tip to the
 * next one, and at that event, if the tip is within capture_radius, the payload joins
 * the tip (m_captured), with the link rates jumping as cable_eval's impulsive capture
 * gives when the target's capture is impulsive. */
#include "model_adapter.h"
#include "cable.h"
#include "cable_tables.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The cable's equations once more, over CABLE_JACOBIAN_TANGENTS tangents: Chain,
 * cable_jacobian_pass and chain_store for adapter_jacobian (see cable.h). A few columns
 * a pass keep a dual in registers, where one pass of every column, copying its large
 * duals through memory, costs more than an evaluation per column. Eight fill two AVX2
 * registers (vector_clones.h): the fastest of the counts measured (docs/benchmarks.md,
 * "The FMU"). */
#define CABLE_JACOBIAN_TANGENTS 8
#include "cable_equations.inc"

#define REACH_SLACK_M 1e-6 /* see captures() */

static void load_params(const Values *v, CableParams *p)
{
    *p = (CableParams){0};
    p->n = TABLE_N;
    fields_load(p, CABLE_PARAMETERS, v);
    p->m_end += v->r[VR_m_captured]; /* the payloads captured so far ride on the tip */
}

const char *adapter_parameters_problem(const Values *v)
{
    CableParams p;
    load_params(v, &p);
    return cable_params_problem(&p);
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[CABLE_NU] = {0.0, 0.0, 0.0}; /* no reel or aircraft acceleration */
    CableParams p;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    if (cable_equilibrium(&p, &v->r[VR_STATES], at_rest, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |theta''| = %g rad/s^2 after %d Newton steps)", residual,
                 iterations);
        return ADAPTER_ERROR;
    }
    snprintf(message, ADAPTER_MESSAGE_SIZE, "towed equilibrium in %d Newton steps, max |theta''| = %g rad/s^2",
             iterations, residual);
    return ADAPTER_OK;
}

/* Every failure of cable_eval is a point outside the cable's domain. */
static AdapterStatus outside_domain(CableStatus s, const Values *v, char *message)
{
    const double l1 = v->r[VR_l1];
    if (s == CABLE_BAD_INPUT)
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model equations gave a non-finite result (l1 = %g m)", l1);
    else if (s == CABLE_SINGULAR)
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "the mass matrix is not positive definite (l1 = %g m): the state has diverged or l1 is too small",
                 l1);
    else
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model could not be evaluated (l1 = %g m)", l1);
    return ADAPTER_DISCARD;
}

#define MODEL_PARAMS CableParams
#define MODEL_OUTPUTS CableOutputs
#define MODEL_EVAL cable_eval
#define MODEL_OUTPUT_FIELDS CABLE_OUTPUTS
#include "adapter_evaluate.inc"

size_t adapter_jacobian_workspace(void) { return sizeof(Chain); }

/* Passes of CABLE_JACOBIAN_TANGENTS columns; a last column left alone (N_KNOWNS one more
 * than a multiple of CABLE_JACOBIAN_TANGENTS, as for an even number of links) by a
 * single-tangent evaluation, bit for bit the column a pass gives (dual.h) at less than a
 * pass's cost (a Jacobian then executes fewer instructions: docs/benchmarks.md, "The FMU"). */
AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    enum { IN_PASSES = N_KNOWNS % CABLE_JACOBIAN_TANGENTS == 1 ? N_KNOWNS - 1 : N_KNOWNS };
    Chain *chain = (Chain *)workspace;
    CableParams p;
    CableOutputs y;
    CableStatus s;
    int first, i;
    load_params(v, &p);
    for (first = 0; first < IN_PASSES; first += CABLE_JACOBIAN_TANGENTS) {
        s = cable_jacobian_pass(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], first, first > 0, chain);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        for (i = 0; i < CABLE_JACOBIAN_TANGENTS && first + i < IN_PASSES; i++) {
            chain_store(chain, i, &y);
            fields_store(jacobian[first + i], CABLE_OUTPUTS, &y);
        }
    }
    /* adapter_evaluate writes v only when it succeeds, with the values the passes stored */
    if (IN_PASSES < N_KNOWNS) {
        AdapterStatus a = jacobian_column(v, t, N_KNOWNS - 1, jacobian, message);
        if (a != ADAPTER_OK) return a;
    }
    chain_store(chain, CHAIN_VALUE, &y);
    fields_store(v->r, CABLE_OUTPUTS, &y);
    return ADAPTER_OK;
}

/* The tip relative to the target of index `target` (0-based): its distance, m, and the
 * rate of half its square, (r_tip - r_target) . v_tip, m^2/s, which changes sign from -
 * to + at each closest approach. */
static void toward_target(const Values *v, int target, const CableOutputs *y, double *distance, double *rate)
{
    double dx = y->x_tip - v->r[VR_target_x + target], dh = y->h_tip - v->r[VR_target_h + target];
    *distance = hypot(dx, dh);
    *rate = dx * y->vx_tip + dh * y->vh_tip;
}

/* Whether the target of index `target` is captured at this state: the tip within
 * capture_radius of it at its closest approach (an importer locates the event only to
 * its tolerance, so a tip REACH_SLACK_M short of it counts). */
static int captures(const Values *v, int target, const CableOutputs *y)
{
    double distance, rate;
    toward_target(v, target, y, &distance, &rate);
    return distance <= v->r[VR_capture_radius] && rate >= -REACH_SLACK_M * hypot(y->vx_tip, y->vh_tip);
}

AdapterStatus adapter_event_indicators(const Values *v, double t, double *z, char message[ADAPTER_MESSAGE_SIZE])
{
    CableParams p;
    CableOutputs y;
    CableStatus s;
    double distance;
    (void)t;
    if (v->i[VR_captured] >= v->i[VR_target_n]) {
        z[0] = 1.0; /* no target left: never a sign change */
        return ADAPTER_OK;
    }
    load_params(v, &p);
    s = cable_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (s != CABLE_OK) return outside_domain(s, v, message);
    toward_target(v, v->i[VR_captured], &y, &distance, &z[0]);
    return ADAPTER_OK;
}

/* Captures the target of index `target` (0-based) at the state in v: its payload joins
 * the tip, and an impulsive capture sets the link rates to those just after it. */
static AdapterStatus capture_target(Values *v, int target, int *states_changed, char *message)
{
    CableParams p;
    CableOutputs y;
    CableStatus s;
    load_params(v, &p);
    if (v->b[VR_target_impulsive + target]) {
        p.m_capture = v->r[VR_target_m + target];
        s = cable_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        memcpy(&v->r[VR_STATES + CABLE_OMEGA(TABLE_N)], y.omega_captured, TABLE_N * sizeof(double));
        *states_changed = 1;
    }
    v->r[VR_m_captured] += v->r[VR_target_m + target];
    v->i[VR_captured] = target + 1;
    return ADAPTER_OK;
}

AdapterStatus adapter_event(Values *v, double t, int *changed, int *states_changed,
                            char message[ADAPTER_MESSAGE_SIZE])
{
    Values next = *v; /* v is written only if every capture succeeds */
    CableParams p;
    CableOutputs y;
    CableStatus s;
    int first = v->i[VR_captured];
    (void)t;
    *changed = *states_changed = 0;
    while (next.i[VR_captured] < next.i[VR_target_n]) {
        int target = next.i[VR_captured];
        load_params(&next, &p);
        s = cable_eval(&p, &next.r[VR_STATES], &next.r[VR_INPUTS], NULL, NULL, &y, NULL);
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
