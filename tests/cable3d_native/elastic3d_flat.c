/* Flat-array entry points to the three-dimensional elastic model (elastic3d.h), for the
 * tests' ctypes calls: the cable's parameters as cable3d_flat.c takes them, then the
 * elastic ones in the order of elastic3d_core.ELASTIC_PARAMETERS, and the field's columns
 * (x, u, v, w). */
#include "elastic3d.h"
#include "flat_params.h"

#include <string.h>

void cable3d_flat_params(const double *f, Cable3dParams *p);

static void elastic3d_params(const double *flat, const double *extra, const double *field, Elastic3dParams *p)
{
    const int m = (int)extra[7];
    memset(p, 0, sizeof *p);
    cable3d_flat_params(flat, &p->cable3d);
    p->EA = extra[0];
    p->damping_ratio = extra[1];
    p->shear_law = (int)extra[2];
    p->shear_u_ref = extra[3];
    p->shear_h_ref = extra[4];
    p->shear_alpha = extra[5];
    p->shear_z0 = extra[6];
    p->field = (WindField3){m, field, field + m, field + 2 * m, field + 3 * m};
}

/* The outputs in the order of elastic3d_core.OUTPUTS. */
static void pack(const Elastic3dOutputs *y, int n, double *out)
{
    int j, k = 0;
    for (j = 0; j < ELASTIC3D_NX(n); j++) out[k++] = y->xdot[j];
    out[k++] = y->energy;
    out[k++] = y->power_external;
    out[k++] = y->power_damping;
    out[k++] = y->x_tip;
    out[k++] = y->y_tip;
    out[k++] = y->h_tip;
    out[k++] = y->vx_tip;
    out[k++] = y->vy_tip;
    out[k++] = y->vh_tip;
    out[k++] = y->m_tip;
    out[k++] = y->tension;
    for (j = 0; j < n; j++) out[k++] = y->tension_link[j];
    for (j = 0; j < n; j++) out[k++] = y->stretch[j];
    out[k++] = y->wind_u_a;
    out[k++] = y->wind_v_a;
    out[k++] = y->wind_w_a;
}

int elastic3d_flat_eval(const double *flat, const double *extra, const double *field, const double *x,
                        const double *u, const double *dx, const double *du, double *y, double *dy)
{
    Elastic3dParams p;
    Elastic3dOutputs out, dout;
    CableStatus status;
    memset(&out, 0, sizeof out);
    memset(&dout, 0, sizeof dout);
    elastic3d_params(flat, extra, field, &p);
    status = elastic3d_eval(&p, x, u, dx, du, &out, dy ? &dout : NULL);
    if (y) pack(&out, p.cable3d.cable.n, y);
    if (dy) pack(&dout, p.cable3d.cable.n, dy);
    return status;
}

int elastic3d_flat_equilibrium(const double *flat, const double *extra, const double *field, double *x,
                               const double *u, int *iterations, double *residual)
{
    Elastic3dParams p;
    elastic3d_params(flat, extra, field, &p);
    return elastic3d_equilibrium(&p, x, u, iterations, residual);
}

const char *elastic3d_flat_problem(const double *flat, const double *extra, const double *field)
{
    Elastic3dParams p;
    elastic3d_params(flat, extra, field, &p);
    return elastic3d_params_problem(&p);
}
