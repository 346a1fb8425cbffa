/* Entry points to the three-dimensional model's multi-tangent Jacobian passes
 * (cable3d_equations.inc over CABLE3D_JACOBIAN_TANGENTS tangents), for the tests. */
#include "cable3d_equations.inc"
#include "flat_params.h"

#include <stdlib.h>

void cable3d_flat_params(const double *f, Cable3dParams *p);
void cable3d_pack(const Cable3dOutputs *y, int n, double *out);

int cable3d_tangents(void) { return CABLE3D_JACOBIAN_TANGENTS; }

/* Every known's column of the packed output derivatives (nx + nu rows of `stride`), in
 * passes of CABLE3D_JACOBIAN_TANGENTS columns that reuse the first pass's factors. */
int cable3d_flat_jacobian(const double *flat, const double *x, const double *u, int stride, double *columns)
{
    Cable3dParams p;
    Chain3 *chain = malloc(sizeof *chain);
    Cable3dOutputs *d = malloc(sizeof *d);
    CableStatus status = CABLE_OK;
    int first, t, knowns;
    if (!chain || !d) {
        free(chain);
        free(d);
        return -1;
    }
    cable3d_flat_params(flat, &p);
    knowns = CABLE3D_NX(p.cable.n) + CABLE3D_NU;
    for (first = 0; first < knowns && status == CABLE_OK; first += CABLE3D_JACOBIAN_TANGENTS) {
        status = cable3d_jacobian_pass(&p, x, u, first, first > 0, chain);
        for (t = 0; t < CABLE3D_JACOBIAN_TANGENTS && first + t < knowns && status == CABLE_OK; t++) {
            chain3_store(chain, t, d);
            cable3d_pack(d, p.cable.n, columns + (size_t)(first + t) * (size_t)stride);
        }
    }
    free(chain);
    free(d);
    return status;
}

/* The value of the mass matrix M (2n x 2n, both triangles) at x and u; m_capture must be
 * 0, else the capture has replaced M by M+. */
int cable3d_flat_mass_matrix(const double *flat, const double *x, const double *u, double *M)
{
    Cable3dParams p;
    Chain3 *chain = malloc(sizeof *chain);
    CableStatus status;
    int i, j, q;
    if (!chain) return -1;
    cable3d_flat_params(flat, &p);
    q = 2 * p.cable.n;
    status = cable3d_jacobian_pass(&p, x, u, CABLE3D_NX(p.cable.n) + CABLE3D_NU, 0, chain);
    for (i = 0; i < q && status == CABLE_OK; i++)
        for (j = 0; j <= i; j++) M[i * q + j] = M[j * q + i] = chain->M[i][j].v;
    free(chain);
    return status;
}
