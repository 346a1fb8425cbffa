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

/* Integrates `count` intervals, interval i from x0[i] (nx) with controls from ua[i] to
 * ub[i] (nc) over h[i] seconds with `steps` RK4 steps. Writes x_end[i] (nx) and the signals
 * at every step end sig[i] ((steps + 1) x ns); when sens, also the sensitivities dx_end[i]
 * (nx x nz) and dsig[i] ((steps + 1) x ns x nz), nz = nx + 2 nc + 1, wrt (x0, u_a, u_b, h).
 * Returns 0, or the fmi2Status of the call that failed, named in message. */
int shooting_integrate(const ShootingModel *m, int count, const double *x0, const double *ua, const double *ub,
                       const double *h, int steps, int sens, double *x_end, double *dx_end, double *sig,
                       double *dsig, char *message, int size);

/* The signals y[i] (ns) at `count` states x[i] with controls uc[i]; when sens, also their
 * Jacobians C[i] (ns x nx) wrt the states and D[i] (ns x nc) wrt the controls. */
int shooting_signals(const ShootingModel *m, int count, const double *x, const double *uc, int sens, double *y,
                     double *C, double *D, char *message, int size);

#endif
