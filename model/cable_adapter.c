/* The cable model behind the generic FMI glue (fmi2_adapter.h): parameters in,
 * outputs out, and the towed equilibrium at initialization.
 *
 * Which variable feeds which CableParams field, and which CableOutputs field feeds
 * which variable, come from the generated cable_tables.h; the one parameter read
 * here by name, start_at_equilibrium, is a setting of the adapter. */
#include "fmi2_adapter.h"
#include "cable.h"
#include "cable_tables.h"

#include <stdio.h>

/* The cable's equations once more, over CABLE_JACOBIAN_TANGENTS tangents: Chain,
 * cable_jacobian_pass and chain_store for adapter_jacobian (see cable.h). Four columns
 * a pass keep a dual in registers: the whole Jacobian then takes about 10 (n = 6) or 25
 * (n = 20) single evaluations, where one pass of all 21 or 49 columns, copying its large
 * duals through memory, takes about 25 or 90, more than one evaluation per column. */
#define CABLE_JACOBIAN_TANGENTS 4
#include "cable.c"

static void load_params(const Values *v, CableParams *p)
{
    *p = (CableParams){0};
    p->n = TABLE_N;
    fields_load(p, CABLE_PARAMETERS, v);
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[CABLE_NU] = {0.0, 0.0, 0.0}; /* no reel or aircraft acceleration */
    CableParams p;
    const char *problem;
    int iterations;
    double residual;
    load_params(v, &p);
    problem = cable_params_problem(&p);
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

AdapterStatus adapter_evaluate(Values *v, double t, double *tangent, char message[ADAPTER_MESSAGE_SIZE])
{
    CableParams p;
    CableOutputs y, dy;
    CableStatus s;
    (void)t; /* the cable's equations are autonomous */
    load_params(v, &p);
    if (tangent)
        s = cable_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], &tangent[VR_STATES], &tangent[VR_INPUTS], &y, &dy);
    else
        s = cable_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (s != CABLE_OK) return outside_domain(s, v, message);
    fields_store(v->r, CABLE_OUTPUTS, &y);
    if (tangent) fields_store(tangent, CABLE_OUTPUTS, &dy);
    return ADAPTER_OK;
}

size_t adapter_jacobian_workspace(void) { return sizeof(Chain); }

AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    Chain *k = (Chain *)workspace;
    CableParams p;
    CableOutputs y;
    CableStatus s;
    int first, i;
    (void)t; /* the cable's equations are autonomous */
    load_params(v, &p);
    for (first = 0; first < N_KNOWNS; first += CABLE_JACOBIAN_TANGENTS) {
        s = cable_jacobian_pass(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], first, k);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        for (i = 0; i < CABLE_JACOBIAN_TANGENTS && first + i < N_KNOWNS; i++) {
            chain_store(k, i, &y);
            fields_store(jacobian[first + i], CABLE_OUTPUTS, &y);
        }
    }
    chain_store(k, CHAIN_VALUE, &y);
    fields_store(v->r, CABLE_OUTPUTS, &y);
    return ADAPTER_OK;
}
