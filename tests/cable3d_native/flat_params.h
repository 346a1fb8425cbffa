/* The tests' flat view of the cable parameters: one array of doubles, in the order of
 * cable3d_core.PARAMETERS, then the four wind-table columns of CABLE_WIND_TABLE_MAX
 * entries each (x, along-track v, cross-track, vertical). Shared by the planar and the
 * three-dimensional entry points, which ignore what their model lacks. */
#ifndef FLAT_PARAMS_H
#define FLAT_PARAMS_H

#include "cable.h"

enum {
    FLAT_N, FLAT_M_END, FLAT_D, FLAT_RHO_CABLE, FLAT_A_END, FLAT_CD_END, FLAT_RHO_AIR, FLAT_G, FLAT_L,
    FLAT_CD_F, FLAT_CD_BASIC, FLAT_WIND_SPEED, FLAT_PULSE_A, FLAT_PULSE_X0, FLAT_PULSE_X1, FLAT_TABLE_N,
    FLAT_M_CAPTURE, FLAT_WIND_CROSS, FLAT_WIND_VERTICAL, FLAT_SCALARS
};
#define FLAT_COLUMN(k) (FLAT_SCALARS + (k) * CABLE_WIND_TABLE_MAX)

static inline void flat_cable_params(const double *f, CableParams *p)
{
    int i;
    p->n = (int)f[FLAT_N];
    p->m_end = f[FLAT_M_END];
    p->d = f[FLAT_D];
    p->rho_cable = f[FLAT_RHO_CABLE];
    p->A_end = f[FLAT_A_END];
    p->CD_end = f[FLAT_CD_END];
    p->rho_air = f[FLAT_RHO_AIR];
    p->g = f[FLAT_G];
    p->l = f[FLAT_L];
    p->CD_f = f[FLAT_CD_F];
    p->CD_basic = f[FLAT_CD_BASIC];
    p->wind_speed = f[FLAT_WIND_SPEED];
    p->wind_pulse_A = f[FLAT_PULSE_A];
    p->wind_pulse_x0 = f[FLAT_PULSE_X0];
    p->wind_pulse_x1 = f[FLAT_PULSE_X1];
    p->wind_table_n = (int)f[FLAT_TABLE_N];
    p->m_capture = f[FLAT_M_CAPTURE];
    for (i = 0; i < CABLE_WIND_TABLE_MAX; i++) {
        p->wind_table_x[i] = f[FLAT_COLUMN(0) + i];
        p->wind_table_v[i] = f[FLAT_COLUMN(1) + i];
    }
}

/* The sizes the Python side lays its arrays out by. */
static inline void flat_sizes(int *sizes)
{
    sizes[0] = CABLE_MAX_LINKS;
    sizes[1] = CABLE_WIND_TABLE_MAX;
    sizes[2] = FLAT_SCALARS;
}

#endif
