/* The adapter (model_adapter.h) of an elastic line, planar or in three dimensions: the
 * towed equilibrium at initialization, the evaluation (adapter_evaluate.inc) and the
 * Jacobian column by column; no events. The adapter that includes this file defines first
 *   MODEL_PARAMS, MODEL_OUTPUTS  its parameter and output structs,
 *   MODEL_NU                     its number of inputs,
 *   MODEL_EVAL                   its evaluation, as adapter_evaluate.inc takes it,
 *   MODEL_EQUILIBRIUM            CableStatus MODEL_EQUILIBRIUM(const MODEL_PARAMS *, x, u,
 *                                                              int *iterations, double *residual),
 *   MODEL_OUTPUT_FIELDS          the generated field table of its outputs,
 *   MODEL_POSITIONS              its masses' position states, as a message names them,
 * and the static function load_params(const Values *, MODEL_PARAMS *) and the adapter's
 * adapter_parameters_problem. */

#include <stdio.h>

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[MODEL_NU] = {0.0};
    MODEL_PARAMS p;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    if (MODEL_EQUILIBRIUM(&p, &v->r[VR_STATES], at_rest, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |a| = %g m/s^2 after %d Newton steps): start the positions "
                 MODEL_POSITIONS " nearer to it", residual, iterations);
        return ADAPTER_ERROR;
    }
    snprintf(message, ADAPTER_MESSAGE_SIZE, "towed equilibrium in %d Newton steps, max |a| = %g m/s^2", iterations,
             residual);
    return ADAPTER_OK;
}

static AdapterStatus outside_domain(CableStatus s, const Values *v, char *message)
{
    if (s == CABLE_SINGULAR)
        snprintf(message, ADAPTER_MESSAGE_SIZE, "two masses at one point: the state has diverged");
    else
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model equations gave a non-finite result (l1 = %g m)",
                 v->r[VR_l1]);
    return ADAPTER_DISCARD;
}

#include "adapter_evaluate.inc"

/* The Jacobian column by column: one evaluation along each known. */
size_t adapter_jacobian_workspace(void) { return 0; }

AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    (void)workspace;
    return jacobian_by_columns(v, t, jacobian, message);
}
