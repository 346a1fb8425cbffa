/* Outputs of any FMI 2.0 Model-Exchange FMU at many points, each a state and the inputs,
 * in one compiled loop through the FMU's own fmi2 function pointers: the calls Python
 * makes point by point (set the states, set the inputs, get the outputs), in that order. */
#include "fmi2FunctionTypes.h"

#include <stddef.h>
#include <stdio.h>

typedef struct {
    fmi2Component component;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    int nx, nu, ny;
    const fmi2ValueReference *vr_inputs;
    const fmi2ValueReference *vr_outputs;
} OutputsModel;

/* y (n x ny): the outputs at the states x (n x nx) and inputs u (n x nu). Returns 0, or the
 * fmi2Status of the first point the FMU refused, named in message. */
int outputs_along(const OutputsModel *m, int n, const double *x, const double *u, double *y, char *message,
                  int size)
{
    int k;
    for (k = 0; k < n; k++) {
        fmi2Status s = m->set_states(m->component, x + (size_t)k * (size_t)m->nx, (size_t)m->nx);
        if (s <= fmi2Warning)
            s = m->set_real(m->component, m->vr_inputs, (size_t)m->nu, u + (size_t)k * (size_t)m->nu);
        if (s <= fmi2Warning)
            s = m->get_real(m->component, m->vr_outputs, (size_t)m->ny, y + (size_t)k * (size_t)m->ny);
        if (s > fmi2Warning) {
            snprintf(message, (size_t)size, "the model could not be evaluated at point %d of %d", k, n);
            return (int)s;
        }
    }
    return 0;
}
