/* The three-dimensional elastic cable model behind the generic FMI glue (model_adapter.h):
 * parameters in, outputs out, the towed equilibrium at initialization; no events. Which
 * variable feeds which Elastic3dParams field (the shared cable's in cable3d.cable, the 3-D
 * winds' in cable3d) and which Elastic3dOutputs field feeds which variable come from the
 * generated elastic3d_tables.h; start_at_equilibrium and the wind field are read here by
 * name. */
#include "model_adapter.h"
#include "elastic3d.h"
#include "elastic3d_tables.h"

#include <stdio.h>

/* The parameters, the wind field's by reference into v (it is large: not copied). */
static void load_params(const Values *v, Elastic3dParams *p)
{
    *p = (Elastic3dParams){0};
    p->cable3d.cable.n = TABLE_N;
    fields_load(p, ELASTIC3D_PARAMETERS, v);
    p->field = (WindField3){v->i[VR_field_n], &v->r[VR_field_x], &v->r[VR_field_u], &v->r[VR_field_v],
                            &v->r[VR_field_w]};
}

const char *adapter_parameters_problem(const Values *v)
{
    Elastic3dParams p;
    load_params(v, &p);
    return elastic3d_params_problem(&p);
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[ELASTIC3D_NU] = {0.0, 0.0, 0.0, 0.0};
    Elastic3dParams p;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    if (elastic3d_equilibrium(&p, &v->r[VR_STATES], at_rest, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |a| = %g m/s^2 after %d Newton steps): start the positions "
                 "x, y, h nearer to it", residual, iterations);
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

#define MODEL_PARAMS Elastic3dParams
#define MODEL_OUTPUTS Elastic3dOutputs
#define MODEL_EVAL elastic3d_eval
#define MODEL_OUTPUT_FIELDS ELASTIC3D_OUTPUTS
#include "adapter_evaluate.inc"

/* The Jacobian column by column: one evaluation along each known. */
size_t adapter_jacobian_workspace(void) { return 0; }

AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    (void)workspace;
    return jacobian_by_columns(v, t, jacobian, message);
}
