/* The elastic line's laws over dual numbers, shared by the planar (elastic.c) and the
 * three-dimensional (elastic3d.c) models: the tension-only Kelvin-Voigt rounding and the
 * potential of its spring, a frozen field's column along x, and the steady wind's shear
 * with altitude (the constants in elastic.h). Include after dual.h. */
#ifndef TOWCABLE_ELASTIC_LAWS_H
#define TOWCABLE_ELASTIC_LAWS_H

#include "elastic.h"

#include <math.h>

/* The steady wind's profile with altitude: u_ref (m/s, along +x) at the altitude h_ref (m). */
typedef struct {
    int law;      /* SHEAR_NONE, SHEAR_POWER or SHEAR_LOG */
    double u_ref; /* m/s */
    double h_ref; /* m */
    double alpha; /* the power law's exponent */
    double z0;    /* the log law's roughness length, m */
} Shear;

static inline dual d_asinh(dual a) { return d_chain(asinh(a.v), 1.0 / sqrt(1.0 + a.v * a.v), a); }
static inline dual d_log(dual a) { return d_chain(log(a.v), 1.0 / a.v, a); }
static inline dual d_pow(dual a, double e) { return d_chain(pow(a.v, e), e * pow(a.v, e - 1.0), a); }

/* The tension-only rounding of a force f. */
static inline dual tension_only(dual f)
{
    const double s = ELASTIC_SLACK_ROUNDING_N;
    return d_scale(d_add(f, d_sqrt(d_add(d_mul(f, f), d_const(s * s)))), 0.5);
}

/* The potential of the rounded spring force on stiffness k at spring force f = k d:
 * (f^2 + f sqrt(f^2 + S^2) + S^2 asinh(f / S)) / (4 k), whose derivative by d is
 * tension_only(k d). */
static inline dual spring_energy(dual f, dual stiffness)
{
    const double s = ELASTIC_SLACK_ROUNDING_N;
    dual root = d_sqrt(d_add(d_mul(f, f), d_const(s * s)));
    dual sum = d_add(d_add(d_mul(f, f), d_mul(f, root)), d_scale(d_asinh(d_scale(f, 1.0 / s)), s * s));
    return d_div(sum, d_scale(stiffness, 4.0));
}

/* Column v of a frozen field of n points at strictly increasing abscissae px, at x: linear
 * between its points, zero beyond them. */
static inline dual field_column(int n, const double *px, const double *v, dual x)
{
    int lo = 0, hi = n - 1;
    double s, slope;
    if (n < 2 || x.v <= px[0] || x.v >= px[hi]) return d_const(0.0);
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (px[mid] <= x.v) lo = mid; else hi = mid;
    }
    s = (x.v - px[lo]) / (px[hi] - px[lo]);
    slope = (v[hi] - v[lo]) / (px[hi] - px[lo]);
    return d_chain(v[lo] + s * (v[hi] - v[lo]), slope, x);
}

/* Problems a field's abscissae have (NULL when it can be used), naming the parameter. */
static inline const char *field_abscissae_problem(int n, const double *px)
{
    int i;
    for (i = 1; i < n; i++)
        if (!(px[i] > px[i - 1])) return "field_x: must be strictly increasing over its first field_n entries";
    return NULL;
}

/* Problems the shear's parameters have together (NULL when they can be used), naming them. */
static inline const char *shear_problem(Shear s)
{
    if (s.law == SHEAR_LOG && !(s.h_ref > s.z0))
        return "shear_h_ref: must be above shear_z0 for the log law (shear_law = 2)";
    return NULL;
}

/* The steady wind along +x at altitude h by the shear's law. */
static inline dual shear_at(Shear s, dual h)
{
    if (s.law == SHEAR_POWER) {
        if (h.v <= ELASTIC_SHEAR_FLOOR_M) h = d_const(ELASTIC_SHEAR_FLOOR_M);
        return d_scale(d_pow(d_scale(h, 1.0 / s.h_ref), s.alpha), s.u_ref);
    }
    if (s.law == SHEAR_LOG) {
        if (h.v <= s.z0) return d_const(0.0);
        return d_scale(d_log(d_scale(h, 1.0 / s.z0)), s.u_ref / log(s.h_ref / s.z0));
    }
    return d_const(0.0);
}

#endif
