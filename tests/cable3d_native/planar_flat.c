/* Flat-array entry points to the planar model (cable.h), for the tests' ctypes calls. */
#include "flat_params.h"

void planar_sizes(int *sizes) { flat_sizes(sizes); }

/* The outputs in the order of cable3d_core.PLANAR_OUTPUTS. */
static void pack(const CableOutputs *y, int n, double *out)
{
    int j, k = 0;
    for (j = 0; j < CABLE_NX(n); j++) out[k++] = y->xdot[j];
    out[k++] = y->x_tip;
    out[k++] = y->h_tip;
    out[k++] = y->vx_tip;
    out[k++] = y->vh_tip;
    for (j = 0; j < n; j++) out[k++] = y->x[j];
    for (j = 0; j < n; j++) out[k++] = y->h[j];
    out[k++] = y->tension;
    for (j = 0; j < n; j++) out[k++] = y->tension_link[j];
    out[k++] = y->deflection_max;
    for (j = 0; j < n; j++) out[k++] = y->alpha[j];
    for (j = 0; j < n; j++) out[k++] = y->omega_captured[j];
    for (j = 0; j < n; j++) out[k++] = y->impulse_link[j];
    out[k++] = y->impulse_winch;
    out[k++] = y->impulse_tow_x;
    out[k++] = y->impulse_tow_h;
    out[k++] = y->capture_energy_loss;
}

int planar_eval(const double *flat, const double *x, const double *u, double *out)
{
    CableParams p;
    CableOutputs y;
    CableStatus status;
    flat_cable_params(flat, &p);
    status = cable_eval(&p, x, u, NULL, NULL, &y, NULL);
    if (status == CABLE_OK) pack(&y, p.n, out);
    return status;
}
