/* Flat-array entry points to the planar elastic model (elastic.h), for the tests' ctypes
 * calls: the cable's parameters as flat_params.h lays them out, then the elastic ones in
 * the order of elastic3d_core.ELASTIC_PARAMETERS, and the field's columns (x, u, w). */
#include "elastic.h"
#include "flat_params.h"

#include <string.h>

void elastic_sizes(int *sizes) { flat_sizes(sizes); }

static void elastic_params(const double *flat, const double *extra, const double *field, ElasticParams *p)
{
    const int m = (int)extra[7];
    memset(p, 0, sizeof *p);
    flat_cable_params(flat, &p->cable);
    p->EA = extra[0];
    p->damping_ratio = extra[1];
    p->shear_law = (int)extra[2];
    p->shear_u_ref = extra[3];
    p->shear_h_ref = extra[4];
    p->shear_alpha = extra[5];
    p->shear_z0 = extra[6];
    p->field = (WindField){m, field, field + m, field + 3 * m};
}

/* The state derivatives, then the energy, the external power and the dampers' power. */
static void pack(const ElasticOutputs *y, int n, double *out)
{
    int j, k = 0;
    for (j = 0; j < ELASTIC_NX(n); j++) out[k++] = y->xdot[j];
    out[k++] = y->energy;
    out[k++] = y->power_external;
    out[k++] = y->power_damping;
}

int elastic_flat_eval(const double *flat, const double *extra, const double *field, const double *x,
                      const double *u, const double *dx, const double *du, double *y, double *dy)
{
    ElasticParams p;
    ElasticOutputs out, dout;
    CableStatus status;
    memset(&out, 0, sizeof out);
    memset(&dout, 0, sizeof dout);
    elastic_params(flat, extra, field, &p);
    status = elastic_eval(&p, x, u, dx, du, &out, dy ? &dout : NULL);
    if (y) pack(&out, p.cable.n, y);
    if (dy) pack(&dout, p.cable.n, dy);
    return status;
}
