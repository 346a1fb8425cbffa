/* Forward-mode automatic differentiation: a value and DUAL_TANGENTS tangents.
 *
 * The cable physics is written once over this type, so evaluating it yields both the
 * model equations and their exact directional derivatives J*v, one per tangent. Each
 * tangent goes through the same floating-point operations whatever their number, so
 * tangent i of a many-tangent evaluation is bit for bit the tangent of a one-tangent
 * evaluation seeded as tangent i was.
 *
 * DUAL_TANGENTS (default 1) must be defined before this header is first included. */
#ifndef TOWCABLE_DUAL_H
#define TOWCABLE_DUAL_H

#include <math.h>

#ifndef DUAL_TANGENTS
#define DUAL_TANGENTS 1
#endif

typedef struct {
    double v;                 /* value */
    double t[DUAL_TANGENTS];  /* tangents: derivatives along the seed directions */
} dual;

/* The loops over the tangents are unrolled, so that the compiler can keep a dual of a
 * few tangents in registers rather than copy it through memory at every operation
 * (compilers that do not know the pragma ignore it). */
#define EACH_TANGENT(i) _Pragma("GCC unroll 16") for (int i = 0; i < DUAL_TANGENTS; i++)

/* A function of a, from its value v and its slope at a: each tangent is slope times a's. */
static inline dual d_chain(double v, double slope, dual a)
{
    dual r;
    r.v = v;
    EACH_TANGENT(i) r.t[i] = slope * a.t[i];
    return r;
}

static inline dual d_const(double v)
{
    dual r;
    r.v = v;
    EACH_TANGENT(i) r.t[i] = 0.0;
    return r;
}

static inline dual d_add(dual a, dual b)
{
    dual r;
    r.v = a.v + b.v;
    EACH_TANGENT(i) r.t[i] = a.t[i] + b.t[i];
    return r;
}

static inline dual d_sub(dual a, dual b)
{
    dual r;
    r.v = a.v - b.v;
    EACH_TANGENT(i) r.t[i] = a.t[i] - b.t[i];
    return r;
}

static inline dual d_neg(dual a)
{
    dual r;
    r.v = -a.v;
    EACH_TANGENT(i) r.t[i] = -a.t[i];
    return r;
}

static inline dual d_scale(dual a, double s)
{
    dual r;
    r.v = a.v * s;
    EACH_TANGENT(i) r.t[i] = a.t[i] * s;
    return r;
}

static inline dual d_mul(dual a, dual b)
{
    dual r;
    r.v = a.v * b.v;
    EACH_TANGENT(i) r.t[i] = a.t[i] * b.v + a.v * b.t[i];
    return r;
}

static inline dual d_div(dual a, dual b)
{
    dual r;
    r.v = a.v / b.v;
    EACH_TANGENT(i) r.t[i] = (a.t[i] - r.v * b.t[i]) / b.v;
    return r;
}

static inline dual d_sin(dual a) { return d_chain(sin(a.v), cos(a.v), a); }
static inline dual d_cos(dual a) { return d_chain(cos(a.v), -sin(a.v), a); }

/* sqrt with a zero tangent at the origin, where callers only use it as |v|
 * multiplied by a factor that vanishes there (|v| v is differentiable). */
static inline dual d_sqrt(dual a)
{
    dual r;
    r.v = sqrt(a.v);
    EACH_TANGENT(i) r.t[i] = r.v > 0.0 ? a.t[i] / (2.0 * r.v) : 0.0;
    return r;
}

/* acos of a cosine clamped to [-1, 1]; the tangent is zero at the ends. */
static inline dual d_acos(dual a)
{
    double c = a.v > 1.0 ? 1.0 : (a.v < -1.0 ? -1.0 : a.v);
    double s = sqrt(1.0 - c * c);
    dual r;
    r.v = acos(c);
    EACH_TANGENT(i) r.t[i] = s > 0.0 ? -a.t[i] / s : 0.0;
    return r;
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
