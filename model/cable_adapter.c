/* The cable model behind the generic FMI glue (model_adapter.h): parameters in,
 * outputs out, the towed equilibrium at initialization, and the capture of targets.
 *
 * Which variable feeds which CableParams field, and which CableOutputs field feeds
 * which variable, come from the generated cable_tables.h. The parameters read here by
 * name (start_at_equilibrium, the targets and capture_radius) are settings of the
 * adapter: the cable's equations know nothing of targets. Their capture in the plane
 * (adapter_targets.inc) takes the tip's x and h, and an impulsive capture sets the link
 * rates omega to those cable_eval gives just after it. */
#include "model_adapter.h"
#include "cable.h"
#include "cable_tables.h"

#include <stdio.h>

/* The cable's equations once more, over CABLE_JACOBIAN_TANGENTS tangents: Chain,
 * cable_jacobian_pass and chain_store for adapter_jacobian (see cable.h). A few columns
 * a pass keep a dual in registers, where one pass of every column, copying its large
 * duals through memory, costs more than an evaluation per column. Eight fill two AVX2
 * registers (vector_clones.h): the fastest of the counts measured (docs/benchmarks.md,
 * "The FMU"). */
#define CABLE_JACOBIAN_TANGENTS 8
#include "cable_equations.inc"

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

#define TARGET_OUTPUTS CableOutputs
#define TARGET_EVAL(p, v, y) cable_eval(p, &(v)->r[VR_STATES], &(v)->r[VR_INPUTS], NULL, NULL, y, NULL)
#define TARGET_M_CAPTURE(p) (p).m_capture
#define TARGET_AXES(AXIS) AXIS(x) AXIS(h)
#define TARGET_RATES(RATE) RATE(CABLE_OMEGA, omega)
#include "adapter_targets.inc"
