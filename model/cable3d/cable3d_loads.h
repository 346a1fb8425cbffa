/* The loads on the three-dimensional cable (cable3d.h), over dual numbers: the planar
 * model's (cable_loads.h) in space. The masses are lumped as there (cable_lumped_masses);
 * the wind adds cross-track and vertical parts to the planar along-track profile; each
 * link's aerodynamic force is cable_link_aero's vector law in three dimensions, which in
 * the x-h plane is that law itself; the towed body's drag and gravity (along -h) as there.
 *
 * Arrays are per link j = 0..n-1 (link j's lower end is mass j) except the positions and
 * velocities, whose index 0 is the tow point and i = 1..n mass i. Include after dvec3.h. */
#ifndef TOWCABLE_CABLE3D_LOADS_H
#define TOWCABLE_CABLE3D_LOADS_H

#include "cable3d.h"
#include "cable_loads.h"

/* A column v over the wind table's abscissae at x (linear in between, held beyond the
 * ends, 0 without a table) and its slope dv/dx (1/s), as cable_wind's table. */
static inline double cable3d_wind_column(const CableParams *p, const double *v, double x, double *slope)
{
    const double *tx = p->wind_table_x;
    const int m = p->wind_table_n;
    int lo = 0, hi = m - 1;
    *slope = 0.0;
    if (m <= 0) return 0.0;
    if (x <= tx[0]) return v[0];
    if (x >= tx[m - 1]) return v[m - 1];
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (tx[mid] <= x) lo = mid; else hi = mid;
    }
    *slope = (v[hi] - v[lo]) / (tx[hi] - tx[lo]);
    return v[lo] + *slope * (x - tx[lo]);
}

/* Velocity v at position r relative to the air. The wind depends on the along-track
 * position alone: cable_wind's profile along x, and the constant plus the table column
 * across the track and vertically. */
static inline dvec3 cable3d_air_velocity(const Cable3dParams *p, dvec3 r, dvec3 v)
{
    double sx, sy, sh;
    double wx = cable_wind(&p->cable, r.x.v, &sx);
    double wy = p->wind_cross + cable3d_wind_column(&p->cable, p->wind_table_cross, r.x.v, &sy);
    double wh = p->wind_vertical + cable3d_wind_column(&p->cable, p->wind_table_vertical, r.x.v, &sh);
    return v3_sub(v, v3_make(d_chain(wx, sx, r.x), d_chain(wy, sy, r.x), d_chain(wh, sh, r.x)));
}

/* Aerodynamic force on a cylinder of length L at air-relative velocity v along the unit
 * axis e, and its angle of attack: cable_link_aero's law, cross-flow drag of the normal
 * velocity component plus skin friction along -v. */
static inline dvec3 cable3d_link_aero(const CableParams *p, dual L, dvec3 v, dvec3 e, dual *alpha)
{
    dual vt = v3_dot(v, e);
    dvec3 vn = v3_sub(v, v3_mul(e, vt));
    dual speed = v3_norm(v);
    dual q = d_scale(L, -0.5 * p->rho_air * p->d);
    dvec3 f = v3_add(v3_mul(vn, d_scale(v3_norm(vn), p->CD_basic)),
                     v3_mul(v, d_scale(speed, p->CD_f)));
    *alpha = speed.v > 0.0 ? d_acos(d_div(vt, speed)) : d_const(0.5 * PI);
    return v3_mul(f, q);
}

/* External forces F on the masses m, as cable_external_forces: gravity, half of each
 * adjacent link's aerodynamic force at the mean air-relative velocity va of its ends
 * (link 1's upper half acts on the aircraft), the towed body's drag on the tip. */
static inline void cable3d_external_forces(const CableParams *p, int n, const dual *m, const dual *L,
                                           const dvec3 *e, const dvec3 *va, dvec3 *F, dual *alpha)
{
    dvec3 vb = va[n];
    dual s;
    int j;
    for (j = 0; j < n; j++) F[j] = v3_make(d_const(0.0), d_const(0.0), d_scale(m[j], -p->g));
    for (j = 0; j < n; j++) {
        dvec3 vc = v3_scale(v3_add(va[j], va[j + 1]), 0.5);
        dvec3 half = v3_scale(cable3d_link_aero(p, L[j], vc, e[j], &alpha[j]), 0.5);
        F[j] = v3_add(F[j], half);
        if (j > 0) F[j - 1] = v3_add(F[j - 1], half);
    }
    s = d_scale(v3_norm(vb), -0.5 * p->rho_air * p->CD_end * p->A_end);
    F[n - 1] = v3_add(F[n - 1], v3_mul(vb, s));
}

#endif
