/* The three-dimensional elastic cable model behind the generic FMI glue (model_adapter.h):
 * parameters in, outputs out, the towed equilibrium at initialization; no events. Which
 * variable feeds which Elastic3dParams field (the shared cable's in cable3d.cable, the 3-D
 * winds' in cable3d) and which Elastic3dOutputs field feeds which variable come from the
 * generated elastic3d_tables.h; start_at_equilibrium and the wind field are read here by
 * name. */
#include "model_adapter.h"
#include "elastic3d.h"
#include "elastic3d_tables.h"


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

#define MODEL_PARAMS Elastic3dParams
#define MODEL_OUTPUTS Elastic3dOutputs
#define MODEL_NU ELASTIC3D_NU
#define MODEL_EVAL elastic3d_eval
#define MODEL_EQUILIBRIUM elastic3d_equilibrium
#define MODEL_OUTPUT_FIELDS ELASTIC3D_OUTPUTS
#define MODEL_POSITIONS "x, y, h"
#include "elastic_adapter.inc"
