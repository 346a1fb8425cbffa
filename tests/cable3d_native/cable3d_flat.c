/* Flat-array entry points to the three-dimensional model (cable3d.h), for the tests'
 * ctypes calls: its functions over one tangent. */
#include "cable3d.h"
#include "flat_params.h"

#include <string.h>

void cable3d_sizes(int *sizes) { flat_sizes(sizes); }

void cable3d_flat_params(const double *f, Cable3dParams *p)
{
    int i;
    flat_cable_params(f, &p->cable);
    p->wind_cross = f[FLAT_WIND_CROSS];
    p->wind_vertical = f[FLAT_WIND_VERTICAL];
    for (i = 0; i < CABLE_WIND_TABLE_MAX; i++) {
        p->wind_table_cross[i] = f[FLAT_COLUMN(2) + i];
        p->wind_table_vertical[i] = f[FLAT_COLUMN(3) + i];
    }
}

/* The outputs in the order of cable3d_core.OUTPUTS. */
void cable3d_pack(const Cable3dOutputs *y, int n, double *out)
{
    int j, k = 0;
    for (j = 0; j < CABLE3D_NX(n); j++) out[k++] = y->xdot[j];
    out[k++] = y->x_tip;
    out[k++] = y->y_tip;
    out[k++] = y->h_tip;
    out[k++] = y->vx_tip;
    out[k++] = y->vy_tip;
    out[k++] = y->vh_tip;
    for (j = 0; j < n; j++) out[k++] = y->x[j];
    for (j = 0; j < n; j++) out[k++] = y->y[j];
    for (j = 0; j < n; j++) out[k++] = y->h[j];
    out[k++] = y->tension;
    for (j = 0; j < n; j++) out[k++] = y->tension_link[j];
    out[k++] = y->deflection_max;
    for (j = 0; j < n; j++) out[k++] = y->alpha[j];
    for (j = 0; j < n; j++) out[k++] = y->omega_captured[j];
    for (j = 0; j < n; j++) out[k++] = y->omega_phi_captured[j];
    for (j = 0; j < n; j++) out[k++] = y->impulse_link[j];
    out[k++] = y->impulse_winch;
    out[k++] = y->impulse_tow_x;
    out[k++] = y->impulse_tow_y;
    out[k++] = y->impulse_tow_h;
    out[k++] = y->capture_energy_loss;
}

/* cable3d_eval; y and dy (packed) may be NULL, as may dx and du. The outputs are packed
 * whatever the status, from zeroed structures, so that a caller sees what cable3d_eval
 * wrote into them. */
int cable3d_flat_eval(const double *flat, const double *x, const double *u, const double *dx, const double *du,
                      double *y, double *dy)
{
    Cable3dParams p;
    Cable3dOutputs out, dout;
    CableStatus status;
    memset(&out, 0, sizeof out);
    memset(&dout, 0, sizeof dout);
    cable3d_flat_params(flat, &p);
    status = cable3d_eval(&p, x, u, dx, du, &out, dy ? &dout : NULL);
    if (y) cable3d_pack(&out, p.cable.n, y);
    if (dy) cable3d_pack(&dout, p.cable.n, dy);
    return status;
}

int cable3d_flat_equilibrium(const double *flat, double *x, const double *u, int *iterations, double *residual)
{
    Cable3dParams p;
    cable3d_flat_params(flat, &p);
    return cable3d_equilibrium(&p, x, u, iterations, residual);
}

const char *cable3d_flat_problem(const double *flat)
{
    Cable3dParams p;
    cable3d_flat_params(flat, &p);
    return cable3d_params_problem(&p);
}
