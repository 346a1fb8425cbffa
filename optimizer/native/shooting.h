/* Compiled RK4 shooting intervals with exact sensitivities, on any FMI 2.0
 * Model-Exchange FMU reached through its function pointers. */
#ifndef TOWCABLE_SHOOTING_H
#define TOWCABLE_SHOOTING_H

#include "fmi2FunctionTypes.h"

/* The FMU instance and what the optimizer asks of it; filled in from Python. */
typedef struct {
    fmi2Component component;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2SetRealTYPE *set_real;
    fmi2GetDerivativesTYPE *get_derivatives;
    fmi2GetDirectionalDerivativeTYPE *get_dd;
    fmi2GetRealTYPE *get_real;
    int nx, nu, nc, ns;
    int fd; /* nonzero: central differences instead of directional derivatives */
    const fmi2ValueReference *vr_states, *vr_derivatives, *vr_inputs, *vr_signals;
    const int *control_index; /* position of each control among the inputs */
    const double *inputs;     /* every input's value; the controls' are overwritten */
} ShootingModel;

/* Integrates one interval of length T / N with `steps` RK4 steps. Writes x_end (nx),
 * dx_end (nx x nz), the signals at every step end sig ((steps + 1) x ns) and their
 * sensitivities dsig ((steps + 1) x ns x nz), nz = nx + 2 nc + 1. Returns 0, or the
 * fmi2Status of the call that failed, named in message. */
int shooting_integrate(const ShootingModel *m, const double *x0, const double *ua, const double *ub, double T,
                       int steps, int N, double *x_end, double *dx_end, double *sig, double *dsig, char *message,
                       int size);

/* The signals y (ns) at state x with controls uc, and their Jacobians C (ns x nx) wrt
 * the states and D (ns x nc) wrt the controls. */
int shooting_signals(const ShootingModel *m, const double *x, const double *uc, double *y, double *C, double *D,
                     char *message, int size);

/* x_end only, without sensitivities. */
int shooting_propagate(const ShootingModel *m, const double *x0, const double *ua, const double *ub, double T,
                       int steps, int N, double *x_end, char *message, int size);

#endif
