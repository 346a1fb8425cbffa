/* Space vectors of dual numbers (dual.h) for the three-dimensional cable (cable3d.h):
 * x along track (the flight direction), y cross-track, h vertical up, a right-handed
 * frame (x cross y = h). Include after defining DUAL_TANGENTS, if at all. */
#ifndef TOWCABLE_DVEC3_H
#define TOWCABLE_DVEC3_H

#include "dual.h"

typedef struct {
    dual x;
    dual y;
    dual h;
} dvec3;

static inline dvec3 v3_make(dual x, dual y, dual h) { dvec3 r; r.x = x; r.y = y; r.h = h; return r; }
static inline dvec3 v3_zero(void) { return v3_make(d_const(0.0), d_const(0.0), d_const(0.0)); }
static inline dvec3 v3_add(dvec3 a, dvec3 b) { return v3_make(d_add(a.x, b.x), d_add(a.y, b.y), d_add(a.h, b.h)); }
static inline dvec3 v3_sub(dvec3 a, dvec3 b) { return v3_make(d_sub(a.x, b.x), d_sub(a.y, b.y), d_sub(a.h, b.h)); }
static inline dvec3 v3_mul(dvec3 a, dual s) { return v3_make(d_mul(a.x, s), d_mul(a.y, s), d_mul(a.h, s)); }
static inline dvec3 v3_scale(dvec3 a, double s) { return v3_make(d_scale(a.x, s), d_scale(a.y, s), d_scale(a.h, s)); }
static inline dual v3_dot(dvec3 a, dvec3 b) { return d_add(d_add(d_mul(a.x, b.x), d_mul(a.y, b.y)), d_mul(a.h, b.h)); }
static inline dual v3_norm(dvec3 a) { return d_sqrt(v3_dot(a, a)); }

static inline dvec3 v3_cross(dvec3 a, dvec3 b)
{
    return v3_make(d_sub(d_mul(a.y, b.h), d_mul(a.h, b.y)),
                   d_sub(d_mul(a.h, b.x), d_mul(a.x, b.h)),
                   d_sub(d_mul(a.x, b.y), d_mul(a.y, b.x)));
}

#endif
