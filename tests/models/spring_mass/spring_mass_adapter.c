/* The spring-mass model behind the generic FMI glue (model_adapter.h). Its field
 * tables and layout checks are generated into spring_mass_tables.h by fmu_build. */
#include "model_adapter.h"
#include "spring_mass.h"
#include "spring_mass_tables.h"

#include <stdio.h>

/* Nothing to solve for: every start value is given, and the glue has checked k's range. */
const char *adapter_parameters_problem(const Values *v)
{
    (void)v;
    return NULL; /* its ranges say all */
}

AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    (void)v;
    (void)message;
    return ADAPTER_OK;
}

AdapterStatus adapter_evaluate(Values *v, double t, double *tangent, char message[ADAPTER_MESSAGE_SIZE])
{
    SpringMassParams p;
    SpringMassOutputs y, dy;
    int ok;
    (void)t; /* the equations are autonomous */
    fields_load(&p, SPRING_MASS_PARAMETERS, v);
    if (tangent)
        ok = spring_mass_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], &tangent[VR_STATES], &tangent[VR_INPUTS],
                              &y, &dy);
    else
        ok = spring_mass_eval(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (!ok) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the equations gave a non-finite result");
        return ADAPTER_DISCARD;
    }
    fields_store(v->r, SPRING_MASS_OUTPUTS, &y);
    if (tangent) fields_store(tangent, SPRING_MASS_OUTPUTS, &dy);
    return ADAPTER_OK;
}

/* No faster way to the Jacobian: its columns are the evaluations along each known in turn. */
size_t adapter_jacobian_workspace(void) { return 0; }

AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    (void)workspace;
    return jacobian_by_columns(v, t, jacobian, message);
}
