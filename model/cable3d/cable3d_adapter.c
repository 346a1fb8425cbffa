/* The three-dimensional cable model behind the generic FMI glue (model_adapter.h):
 * parameters in, outputs out, the towed equilibrium at initialization, and the capture of
 * targets in space, as the planar adapter (cable_adapter.c) does in its plane.
 *
 * Which variable feeds which Cable3dParams field (the planar model's in its member
 * cable), and which Cable3dOutputs field feeds which variable, come from the generated
 * cable3d_tables.h. The parameters read here by name (start_at_equilibrium, the targets
 * and capture_radius) are settings of the adapter: the cable's equations know nothing of
 * targets. The targets are taken in order; the event indicator changes sign at each
 * closest approach of the tip to the next one, and at that event, if the tip is within
 * capture_radius of it in space, the payload joins the tip (m_captured), with the rates of
 * both link angles jumping as cable3d_eval's impulsive capture gives when the target's
 * capture is impulsive.
 *
 * No working values of the equations live on the stack (an importer may run the FMU on a
 * thread with a small one): cable3d_eval keeps its own per thread, and the Jacobian's
 * passes take theirs from the instance's workspace. */
#include "model_adapter.h"
#include "cable3d.h"
#include "cable3d_tables.h"

/* The equations once more, over CABLE3D_JACOBIAN_TANGENTS tangents: Chain3,
 * cable3d_jacobian_pass and chain3_store for adapter_jacobian (see cable3d.h). Four a pass
 * fill one AVX2 register (vector_clones.h); eight, the planar adapter's count, made a
 * Jacobian of 12 links about a tenth faster but this file twice as slow to compile (15 s
 * against 8 s, the longest step of every build). */
#define CABLE3D_JACOBIAN_TANGENTS 4
#include "cable3d_equations.inc"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define REACH_SLACK_M 1e-6 /* see captures() */

static void load_params(const Values *v, Cable3dParams *p)
{
    *p = (Cable3dParams){0};
    p->cable.n = TABLE_N;
    fields_load(p, CABLE3D_PARAMETERS, v);
    p->cable.m_end += v->r[VR_m_captured]; /* the payloads captured so far ride on the tip */
}

const char *adapter_parameters_problem(const Values *v)
{
    Cable3dParams p;
    load_params(v, &p);
    return cable3d_params_problem(&p);
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[CABLE3D_NU] = {0.0, 0.0, 0.0, 0.0}; /* no reel or aircraft acceleration */
    Cable3dParams p;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    if (cable3d_equilibrium(&p, &v->r[VR_STATES], at_rest, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |theta''|, |phi''| = %g rad/s^2 after %d Newton steps): "
                 "start theta and phi nearer to it", residual, iterations);
        return ADAPTER_ERROR;
    }
    snprintf(message, ADAPTER_MESSAGE_SIZE,
             "towed equilibrium in %d Newton steps, max |theta''|, |phi''| = %g rad/s^2", iterations, residual);
    return ADAPTER_OK;
}

/* Every failure of cable3d_eval is a point outside the cable's domain. */
static AdapterStatus outside_domain(CableStatus s, const Values *v, char *message)
{
    const double l1 = v->r[VR_l1];
    if (s == CABLE_BAD_INPUT)
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model equations gave a non-finite result (l1 = %g m)", l1);
    else if (s == CABLE_SINGULAR)
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "the mass matrix is not positive definite (l1 = %g m): a link lies along the cross-track axis "
                 "(|phi| = 90 degrees), the state has diverged or l1 is too small", l1);
    else
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model could not be evaluated (l1 = %g m)", l1);
    return ADAPTER_DISCARD;
}

#define MODEL_PARAMS Cable3dParams
#define MODEL_OUTPUTS Cable3dOutputs
#define MODEL_EVAL cable3d_eval
#define MODEL_OUTPUT_FIELDS CABLE3D_OUTPUTS
#include "adapter_evaluate.inc"

size_t adapter_jacobian_workspace(void) { return sizeof(Chain3); }

/* Passes of CABLE3D_JACOBIAN_TANGENTS columns. The knowns, 4n + 12, fill every pass of
 * four: no lone last column, which the planar adapter evaluates on its own. */
AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    Chain3 *chain = (Chain3 *)workspace;
    Cable3dParams p;
    Cable3dOutputs y;
    CableStatus s;
    int first, i;
    (void)t; /* the model's equations are autonomous */
    load_params(v, &p);
    for (first = 0; first < N_KNOWNS; first += CABLE3D_JACOBIAN_TANGENTS) {
        s = cable3d_jacobian_pass(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], first, first > 0, chain);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        for (i = 0; i < CABLE3D_JACOBIAN_TANGENTS && first + i < N_KNOWNS; i++) {
            chain3_store(chain, i, &y);
            fields_store(jacobian[first + i], CABLE3D_OUTPUTS, &y);
        }
    }
    chain3_store(chain, CHAIN3_VALUE, &y);
    fields_store(v->r, CABLE3D_OUTPUTS, &y);
    return ADAPTER_OK;
}

/* The tip relative to the target of index `target` (0-based): its distance in space, m,
 * and the rate of half its square, (r_tip - r_target) . v_tip, m^2/s, which changes sign
 * from - to + at each closest approach. */
static void toward_target(const Values *v, int target, const Cable3dOutputs *y, double *distance, double *rate)
{
    const double dx = y->x_tip - v->r[VR_target_x + target], dy = y->y_tip - v->r[VR_target_y + target],
                 dh = y->h_tip - v->r[VR_target_h + target];
    *distance = sqrt(dx * dx + dy * dy + dh * dh);
    *rate = dx * y->vx_tip + dy * y->vy_tip + dh * y->vh_tip;
}

/* Whether the target of index `target` is captured at this state: the tip within
 * capture_radius of it at its closest approach (an importer locates the event only to
 * its tolerance, so a tip REACH_SLACK_M short of it counts). */
static int captures(const Values *v, int target, const Cable3dOutputs *y)
{
    const double speed = sqrt(y->vx_tip * y->vx_tip + y->vy_tip * y->vy_tip + y->vh_tip * y->vh_tip);
    double distance, rate;
    toward_target(v, target, y, &distance, &rate);
    return distance <= v->r[VR_capture_radius] && rate >= -REACH_SLACK_M * speed;
}

AdapterStatus adapter_event_indicators(const Values *v, double t, double *z, char message[ADAPTER_MESSAGE_SIZE])
{
    Cable3dParams p;
    Cable3dOutputs y;
    CableStatus s;
    double distance;
    (void)t;
    if (v->i[VR_captured] >= v->i[VR_target_n]) {
        z[0] = 1.0; /* no target left: never a sign change */
        return ADAPTER_OK;
    }
    load_params(v, &p);
    s = cable3d_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (s != CABLE_OK) return outside_domain(s, v, message);
    toward_target(v, v->i[VR_captured], &y, &distance, &z[0]);
    return ADAPTER_OK;
}

/* Captures the target of index `target` (0-based) at the state in v: its payload joins
 * the tip, and an impulsive capture sets the rates of theta and phi to those just after it. */
static AdapterStatus capture_target(Values *v, int target, int *states_changed, char *message)
{
    Cable3dParams p;
    Cable3dOutputs y;
    CableStatus s;
    load_params(v, &p);
    if (v->b[VR_target_impulsive + target]) {
        p.cable.m_capture = v->r[VR_target_m + target];
        s = cable3d_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        memcpy(&v->r[VR_STATES + CABLE3D_OMEGA(TABLE_N)], y.omega_captured, TABLE_N * sizeof(double));
        memcpy(&v->r[VR_STATES + CABLE3D_OMEGA_PHI(TABLE_N)], y.omega_phi_captured, TABLE_N * sizeof(double));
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
    Cable3dParams p;
    Cable3dOutputs y;
    CableStatus s;
    int first = v->i[VR_captured];
    (void)t;
    *changed = *states_changed = 0;
    while (next.i[VR_captured] < next.i[VR_target_n]) {
        int target = next.i[VR_captured];
        load_params(&next, &p);
        s = cable3d_eval(&p, &next.r[VR_STATES], &next.r[VR_INPUTS], NULL, NULL, &y, NULL);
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
