/* The loads on a lumped-mass cable, over dual numbers, shared by the rigid-link model
 * (cable_equations.inc) and the elastic one (elastic/elastic.c) so that both carry the
 * same physics: the cable's mass lumped to the ends of its links, the wind, each link's
 * aerodynamic force, gravity and the towed body's drag.
 *
 * Arrays are per link j = 0..n-1 (link j's lower end is mass j) except the positions and
 * velocities, whose index 0 is the tow point and i = 1..n mass i. Include after dual.h. */
#ifndef TOWCABLE_CABLE_LOADS_H
#define TOWCABLE_CABLE_LOADS_H

#include "cable.h"

#define PI 3.14159265358979323846

/* The masses at the links' lower ends for link lengths L: the cable's mass lumped half to
 * each end of every link (link 1's upper half rides on the aircraft), the towed body on
 * the tip. */
static inline void cable_lumped_masses(const CableParams *p, int n, const dual *L, dual *m)
{
    const double mu = p->rho_cable * PI * p->d * p->d / 4.0; /* kg/m */
    int j;
    for (j = 0; j < n; j++) {
        m[j] = d_scale(L[j], 0.5 * mu);
        if (j + 1 < n) m[j] = d_add(m[j], d_scale(L[j + 1], 0.5 * mu));
        else m[j] = d_add(m[j], d_const(p->m_end));
    }
}

/* Horizontal wind speed at x (m/s) along +x, the sum of the constant wind, the half-sine
 * pulse and the table (held beyond its ends), and its slope dw/dx (1/s, may be NULL). */
static inline double cable_wind(const CableParams *p, double x, double *slope)
{
    double w = p->wind_speed, dw = 0.0;
    if (p->wind_pulse_A != 0.0 && x >= p->wind_pulse_x0 && x <= p->wind_pulse_x1) {
        double wavenumber = PI / (p->wind_pulse_x1 - p->wind_pulse_x0); /* rad/m */
        w += p->wind_pulse_A * sin(wavenumber * (x - p->wind_pulse_x0));
        dw += p->wind_pulse_A * wavenumber * cos(wavenumber * (x - p->wind_pulse_x0));
    }
    if (p->wind_table_n > 0) {
        const double *tx = p->wind_table_x, *tv = p->wind_table_v;
        int m = p->wind_table_n;
        if (x <= tx[0]) {
            w += tv[0];
        } else if (x >= tx[m - 1]) {
            w += tv[m - 1];
        } else {
            int lo = 0, hi = m - 1;
            while (hi - lo > 1) {
                int mid = (lo + hi) / 2;
                if (tx[mid] <= x) lo = mid; else hi = mid;
            }
            double s = (tv[hi] - tv[lo]) / (tx[hi] - tx[lo]);
            w += tv[lo] + s * (x - tx[lo]);
            dw += s;
        }
    }
    if (slope) *slope = dw;
    return w;
}

/* Velocity v at position r relative to the air (the wind blows along x). */
static inline dvec cable_air_velocity(const CableParams *p, dvec r, dvec v)
{
    double slope;
    double w = cable_wind(p, r.x.v, &slope);
    return v_sub(v, v_make(d_chain(w, slope, r.x), d_const(0.0)));
}

/* Aerodynamic force on a cylinder of length L, diameter d, at air-relative
 * velocity v along a unit axis e: cross-flow drag of the normal velocity
 * component plus skin friction along -v. Equals eqs (36)-(43) (drag + lift,
 * with the lift direction of the vector form) and is smooth in v. */
static inline dvec cable_link_aero(const CableParams *p, dual L, dvec v, dvec e, dual *alpha)
{
    dual vt = v_dot(v, e);
    dvec vn = v_sub(v, v_mul(e, vt));
    dual speed = v_norm(v);
    dual q = d_scale(L, -0.5 * p->rho_air * p->d);
    dvec f = v_add(v_mul(vn, d_scale(v_norm(vn), p->CD_basic)),
                   v_mul(v, d_scale(speed, p->CD_f)));
    *alpha = speed.v > 0.0 ? d_acos(d_div(vt, speed)) : d_const(0.5 * PI);
    return v_mul(f, q);
}

/* External forces F on the masses m: gravity, half of each adjacent link's aerodynamic
 * force at the air-relative velocities va of its ends (link 1's upper half acts on the
 * aircraft), and the towed body's drag; links of lengths L along the unit vectors e
 * (lower end -> upper end); alpha gets each link's angle of attack. */
static inline void cable_external_forces(const CableParams *p, int n, const dual *m, const dual *L, const dvec *e,
                                         const dvec *va, dvec *F, dual *alpha)
{
    dvec vb = va[n];
    dual s;
    int j;
    for (j = 0; j < n; j++) F[j] = v_make(d_const(0.0), d_scale(m[j], -p->g));
    for (j = 0; j < n; j++) {
        dvec vc = v_scale(v_add(va[j], va[j + 1]), 0.5);
        dvec half = v_scale(cable_link_aero(p, L[j], vc, e[j], &alpha[j]), 0.5);
        F[j] = v_add(F[j], half);
        if (j > 0) F[j - 1] = v_add(F[j - 1], half);
    }
    s = d_scale(v_norm(vb), -0.5 * p->rho_air * p->CD_end * p->A_end);
    F[n - 1] = v_add(F[n - 1], v_mul(vb, s));
}

#endif
