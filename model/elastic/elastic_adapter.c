/* The elastic cable model behind the generic FMI glue (model_adapter.h): parameters in,
 * outputs out, the towed equilibrium at initialization; no events. Which variable feeds
 * which ElasticParams field (the cable's own in its member cable), and which
 * ElasticOutputs field feeds which variable, come from the generated elastic_tables.h;
 * start_at_equilibrium and the wind field are read here by name. */
#include "model_adapter.h"
#include "elastic.h"
#include "elastic_tables.h"

#include <stdio.h>

/* The parameters, the wind field's by reference into v (it is large: not copied). */
static void load_params(const Values *v, ElasticParams *p)
{
    *p = (ElasticParams){0};
    p->cable.n = TABLE_N;
    fields_load(p, ELASTIC_PARAMETERS, v);
    p->field = (WindField){v->i[VR_field_n], &v->r[VR_field_x], &v->r[VR_field_u], &v->r[VR_field_w]};
}

const char *adapter_parameters_problem(const Values *v)
{
    ElasticParams p;
    const char *problem;
    load_params(v, &p);
    problem = cable_params_problem(&p.cable);
    if (!problem) problem = elastic_field_problem(&p.field);
    return problem ? problem : elastic_shear_problem(&p);
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[ELASTIC_NU] = {0.0, 0.0, 0.0};
    ElasticParams p;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    if (elastic_equilibrium(&p, &v->r[VR_STATES], at_rest, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |a| = %g m/s^2 after %d Newton steps): start the positions "
                 "x, h nearer to it", residual, iterations);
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

#define MODEL_PARAMS ElasticParams
#define MODEL_OUTPUTS ElasticOutputs
#define MODEL_EVAL elastic_eval
#define MODEL_OUTPUT_FIELDS ELASTIC_OUTPUTS
#include "adapter_evaluate.inc"

/* The Jacobian column by column: one evaluation along each known. */
size_t adapter_jacobian_workspace(void) { return 0; }

AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    (void)workspace;
    return jacobian_by_columns(v, t, jacobian, message);
}
