/* Forward-mode automatic differentiation: a value and one tangent.
 *
 * The cable physics is written once over this type, so evaluating it yields
 * both the model equations and their exact directional derivative J*v. */
#ifndef TOWCABLE_DUAL_H
#define TOWCABLE_DUAL_H

#include <math.h>

typedef struct {
    double v; /* value */
    double t; /* tangent: derivative along the seed direction */
} dual;

static inline dual d_make(double v, double t) { dual r; r.v = v; r.t = t; return r; }
static inline dual d_const(double v) { return d_make(v, 0.0); }
static inline dual d_add(dual a, dual b) { return d_make(a.v + b.v, a.t + b.t); }
static inline dual d_sub(dual a, dual b) { return d_make(a.v - b.v, a.t - b.t); }
static inline dual d_neg(dual a) { return d_make(-a.v, -a.t); }
static inline dual d_scale(dual a, double s) { return d_make(a.v * s, a.t * s); }
static inline dual d_mul(dual a, dual b) { return d_make(a.v * b.v, a.t * b.v + a.v * b.t); }

static inline dual d_div(dual a, dual b)
{
    double q = a.v / b.v;
    return d_make(q, (a.t - q * b.t) / b.v);
}

static inline dual d_sin(dual a) { return d_make(sin(a.v), cos(a.v) * a.t); }
static inline dual d_cos(dual a) { return d_make(cos(a.v), -sin(a.v) * a.t); }

/* sqrt with a zero tangent at the origin, where callers only use it as |v|
 * multiplied by a factor that vanishes there (|v| v is differentiable). */
static inline dual d_sqrt(dual a)
{
    double s = sqrt(a.v);
    return d_make(s, s > 0.0 ? a.t / (2.0 * s) : 0.0);
}

/* acos of a cosine clamped to [-1, 1]; the tangent is zero at the ends. */
static inline dual d_acos(dual a)
{
    double c = a.v > 1.0 ? 1.0 : (a.v < -1.0 ? -1.0 : a.v);
    double s = sqrt(1.0 - c * c);
    return d_make(acos(c), s > 0.0 ? -a.t / s : 0.0);
}

static inline dual d_abs(dual a) { return a.v < 0.0 ? d_neg(a) : a; }

/* Plane vectors of duals: x horizontal (flight direction), h vertical up. */
typedef struct {
    dual x;
    dual h;
} dvec;

static inline dvec v_make(dual x, dual h) { dvec r; r.x = x; r.h = h; return r; }
static inline dvec v_add(dvec a, dvec b) { return v_make(d_add(a.x, b.x), d_add(a.h, b.h)); }
static inline dvec v_sub(dvec a, dvec b) { return v_make(d_sub(a.x, b.x), d_sub(a.h, b.h)); }
static inline dvec v_mul(dvec a, dual s) { return v_make(d_mul(a.x, s), d_mul(a.h, s)); }
static inline dvec v_scale(dvec a, double s) { return v_make(d_scale(a.x, s), d_scale(a.h, s)); }
static inline dual v_dot(dvec a, dvec b) { return d_add(d_mul(a.x, b.x), d_mul(a.h, b.h)); }
static inline dual v_cross(dvec a, dvec b) { return d_sub(d_mul(a.x, b.h), d_mul(a.h, b.x)); }
static inline dual v_norm(dvec a) { return d_sqrt(v_dot(a, a)); }

#endif
