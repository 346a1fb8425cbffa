/* The elastic cable model behind the generic FMI glue (model_adapter.h): parameters in,
 * outputs out, the towed equilibrium at initialization; no events. Which variable feeds
 * which ElasticParams field (the cable's own in its member cable), and which
 * ElasticOutputs field feeds which variable, come from the generated elastic_tables.h;
 * start_at_equilibrium and the wind field are read here by name. */
#include "model_adapter.h"
#include "elastic.h"
#include "elastic_tables.h"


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

#define MODEL_PARAMS ElasticParams
#define MODEL_OUTPUTS ElasticOutputs
#define MODEL_NU ELASTIC_NU
#define MODEL_EVAL elastic_eval
#define MODEL_EQUILIBRIUM elastic_equilibrium
#define MODEL_OUTPUT_FIELDS ELASTIC_OUTPUTS
#define MODEL_POSITIONS "x, h"
#include "elastic_adapter.inc"
