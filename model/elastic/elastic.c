/* Equations of motion of the cable on elastic links (elastic.h), over dual numbers so
 * that one pass gives the model and its exact directional derivatives.
 *
 * With the tow point r_0 and the masses r_1..r_n, link j joins r_(j-1) (upper) to r_j
 * (lower): length s_j = |r_(j-1) - r_j|, unit vector e_j = (r_(j-1) - r_j) / s_j, stretch
 * d_j = s_j - L_j and its rate d'_j = e_j . (v_(j-1) - v_j) - L'_j. Its tension is the
 * Kelvin-Voigt force k_j d_j + c_j d'_j, k_j = EA / L_j, c_j = 2 zeta sqrt(k_j m_j),
 * rounded to tension only (elastic.h). Newton's law on each mass:
 *   m_j a_j = F_j + T_j e_j - T_(j+1) e_(j+1),
 * with the lumped masses and external loads F of the rigid model (cable_loads.h), on the
 * links' stretched lengths. */
#include "elastic.h"
#include "dual.h"
#include "cable_loads.h"
#include "dense_lu.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static inline dual d_asinh(dual a) { return d_chain(asinh(a.v), 1.0 / sqrt(1.0 + a.v * a.v), a); }

/* The tension-only rounding of a force f (elastic.h). */
static dual tension_only(dual f)
{
    const double s = ELASTIC_SLACK_ROUNDING_N;
    return d_scale(d_add(f, d_sqrt(d_add(d_mul(f, f), d_const(s * s)))), 0.5);
}

/* The potential of the rounded spring force on stiffness k at spring force f = k d:
 * (f^2 + f sqrt(f^2 + S^2) + S^2 asinh(f / S)) / (4 k), whose derivative by d is
 * tension_only(k d). */
static dual spring_energy(dual f, dual k)
{
    const double s = ELASTIC_SLACK_ROUNDING_N;
    dual root = d_sqrt(d_add(d_mul(f, f), d_const(s * s)));
    dual sum = d_add(d_add(d_mul(f, f), d_mul(f, root)), d_scale(d_asinh(d_scale(f, 1.0 / s)), s * s));
    return d_div(sum, d_scale(k, 4.0));
}

/* The field's wind at x, linear between its points, zero beyond them. */
static dvec field_at(const WindField *f, dual x)
{
    int lo = 0, hi = f->n - 1;
    double s, u_slope, w_slope;
    if (f->n < 2 || x.v <= f->x[0] || x.v >= f->x[hi]) return v_make(d_const(0.0), d_const(0.0));
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (f->x[mid] <= x.v) lo = mid; else hi = mid;
    }
    s = (x.v - f->x[lo]) / (f->x[hi] - f->x[lo]);
    u_slope = (f->u[hi] - f->u[lo]) / (f->x[hi] - f->x[lo]);
    w_slope = (f->w[hi] - f->w[lo]) / (f->x[hi] - f->x[lo]);
    return v_make(d_chain(f->u[lo] + s * (f->u[hi] - f->u[lo]), u_slope, x),
                  d_chain(f->w[lo] + s * (f->w[hi] - f->w[lo]), w_slope, x));
}

const char *elastic_field_problem(const WindField *f)
{
    int i;
    for (i = 1; i < f->n; i++)
        if (!(f->x[i] > f->x[i - 1])) return "field_x: must be strictly increasing over its first field_n entries";
    return NULL;
}

/* The working values of one evaluation; r, v, va have index 0 for the tow point. */
typedef struct {
    int n;
    dual X[ELASTIC_MAX_NX], U[ELASTIC_NU];
    dual L[CABLE_MAX_LINKS], Ldot[CABLE_MAX_LINKS]; /* unstretched lengths and their rates */
    dual s[CABLE_MAX_LINKS];                        /* stretched lengths */
    dvec e[CABLE_MAX_LINKS];                        /* lower end -> upper end */
    dvec r[CABLE_MAX_LINKS + 1], v[CABLE_MAX_LINKS + 1], va[CABLE_MAX_LINKS + 1];
    dual m[CABLE_MAX_LINKS], T[CABLE_MAX_LINKS], stretch[CABLE_MAX_LINKS];
    dvec F[CABLE_MAX_LINKS];
    dual alpha[CABLE_MAX_LINKS];
    dual xdot[ELASTIC_MAX_NX];
    dual energy, power_external, power_damping;
} Net;

static CableStatus load_point(Net *k, int n, const double *x, const double *u, const double *dx, const double *du)
{
    int i;
    k->n = n;
    for (i = 0; i < ELASTIC_NX(n); i++) {
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
        k->X[i] = d_const(x[i]);
        k->X[i].t[0] = dx ? dx[i] : 0.0;
    }
    for (i = 0; i < ELASTIC_NU; i++) {
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
        k->U[i] = d_const(u[i]);
        k->U[i].t[0] = du ? du[i] : 0.0;
    }
    return x[ELASTIC_L1(n)] > 0.0 ? CABLE_OK : CABLE_BAD_INPUT;
}

/* Positions, velocities, the links' geometry and unstretched lengths, the masses. */
static CableStatus geometry(const ElasticParams *p, Net *k)
{
    const int n = k->n;
    const dual *X = k->X;
    int j;
    k->r[0] = v_make(X[ELASTIC_X_A], X[ELASTIC_H_A]);
    k->v[0] = v_make(X[ELASTIC_VX_A], X[ELASTIC_VH_A]);
    for (j = 0; j < n; j++) {
        k->r[j + 1] = v_make(X[ELASTIC_X + j], X[ELASTIC_H(n) + j]);
        k->v[j + 1] = v_make(X[ELASTIC_VX(n) + j], X[ELASTIC_VH(n) + j]);
        k->L[j] = j == 0 ? X[ELASTIC_L1(n)] : d_const(p->cable.l);
        k->Ldot[j] = j == 0 ? X[ELASTIC_L1_DOT(n)] : d_const(0.0);
    }
    for (j = 0; j < n; j++) {
        dvec chord = v_sub(k->r[j], k->r[j + 1]);
        k->s[j] = v_norm(chord);
        if (!(k->s[j].v > 0.0)) return CABLE_SINGULAR; /* both ends of a link at one point */
        k->e[j] = v_mul(chord, d_div(d_const(1.0), k->s[j]));
    }
    for (j = 0; j <= n; j++)
        k->va[j] = v_sub(cable_air_velocity(&p->cable, k->r[j], k->v[j]), field_at(&p->field, k->r[j].x));
    cable_lumped_masses(&p->cable, n, k->L, k->m);
    return CABLE_OK;
}

/* Each link's tension, and the energy it stores and dissipates. */
static void tensions(const ElasticParams *p, Net *k)
{
    int j;
    k->energy = d_const(0.0);
    k->power_damping = d_const(0.0);
    for (j = 0; j < k->n; j++) {
        dual stiffness = d_div(d_const(p->EA), k->L[j]);
        dual damping = d_scale(d_sqrt(d_mul(stiffness, k->m[j])), 2.0 * p->damping_ratio);
        dual rate = d_sub(v_dot(k->e[j], v_sub(k->v[j], k->v[j + 1])), k->Ldot[j]);
        dual spring, spring_only;
        k->stretch[j] = d_sub(k->s[j], k->L[j]);
        spring = d_mul(stiffness, k->stretch[j]);
        k->T[j] = tension_only(d_add(spring, d_mul(damping, rate)));
        spring_only = tension_only(spring);
        k->energy = d_add(k->energy, spring_energy(spring, stiffness));
        k->power_damping = d_add(k->power_damping, d_mul(d_sub(k->T[j], spring_only), rate));
    }
}

/* The accelerations by Newton's law, the energy of the masses and the external power. */
static void motion(const ElasticParams *p, Net *k)
{
    const int n = k->n;
    const dual *X = k->X, *U = k->U;
    int j;
    cable_external_forces(&p->cable, n, k->m, k->s, k->e, k->va, k->F, k->alpha);
    k->power_external = d_mul(k->T[0], v_dot(k->e[0], k->v[0]));
    for (j = 0; j < n; j++) {
        dvec gravity = v_make(d_const(0.0), d_scale(k->m[j], -p->cable.g));
        dvec f = v_add(k->F[j], v_mul(k->e[j], k->T[j]));
        dvec a;
        if (j + 1 < n) f = v_sub(f, v_mul(k->e[j + 1], k->T[j + 1]));
        a = v_mul(f, d_div(d_const(1.0), k->m[j]));
        k->xdot[ELASTIC_X + j] = k->v[j + 1].x;
        k->xdot[ELASTIC_H(n) + j] = k->v[j + 1].h;
        k->xdot[ELASTIC_VX(n) + j] = a.x;
        k->xdot[ELASTIC_VH(n) + j] = a.h;
        k->power_external = d_add(k->power_external, v_dot(v_sub(k->F[j], gravity), k->v[j + 1]));
        k->energy = d_add(k->energy, d_mul(k->m[j], d_add(d_scale(v_dot(k->v[j + 1], k->v[j + 1]), 0.5),
                                                           d_scale(k->r[j + 1].h, p->cable.g))));
    }
    k->xdot[ELASTIC_X_A] = X[ELASTIC_VX_A];
    k->xdot[ELASTIC_H_A] = X[ELASTIC_VH_A];
    k->xdot[ELASTIC_VX_A] = U[ELASTIC_AX_A];
    k->xdot[ELASTIC_VH_A] = U[ELASTIC_AH_A];
    k->xdot[ELASTIC_L1(n)] = X[ELASTIC_L1_DOT(n)];
    k->xdot[ELASTIC_L1_DOT(n)] = U[ELASTIC_U_REEL];
}

static double part(dual a, int tangent) { return tangent ? a.t[0] : a.v; }

static void store(const Net *k, int tangent, ElasticOutputs *y)
{
    const int n = k->n;
    int i;
    for (i = 0; i < ELASTIC_NX(n); i++) y->xdot[i] = part(k->xdot[i], tangent);
    y->x_tip = part(k->r[n].x, tangent);
    y->h_tip = part(k->r[n].h, tangent);
    y->vx_tip = part(k->v[n].x, tangent);
    y->vh_tip = part(k->v[n].h, tangent);
    y->m_tip = part(k->m[n - 1], tangent);
    y->tension = part(k->T[0], tangent);
    for (i = 0; i < n; i++) {
        y->tension_link[i] = part(k->T[i], tangent);
        y->stretch[i] = part(k->stretch[i], tangent);
    }
    y->energy = part(k->energy, tangent);
    y->power_external = part(k->power_external, tangent);
    y->power_damping = part(k->power_damping, tangent);
}

CableStatus elastic_eval(const ElasticParams *p, const double *x, const double *u, const double *dx,
                         const double *du, ElasticOutputs *y, ElasticOutputs *dy)
{
    Net k;
    int i;
    CableStatus status = load_point(&k, p->cable.n, x, u, dx, du);
    if (status == CABLE_OK) status = geometry(p, &k);
    if (status != CABLE_OK) return status;
    tensions(p, &k);
    motion(p, &k);
    for (i = 0; i < ELASTIC_NX(k.n); i++)
        if (!isfinite(k.xdot[i].v) || !isfinite(k.xdot[i].t[0])) return CABLE_BAD_INPUT;
    if (y) store(&k, 0, y);
    if (dy) store(&k, 1, dy);
    return CABLE_OK;
}

#define EQ_MAX (2 * CABLE_MAX_LINKS)

/* The unknowns of the equilibrium: the positions x[1..n], h[1..n] (states 4 .. 4 + 2n - 1),
 * and the residual: their accelerations. */
static double acceleration_residual(const ElasticParams *p, const double *x, const double *u, double *acc)
{
    const int n = p->cable.n;
    ElasticOutputs y;
    double worst = 0.0;
    int i;
    if (elastic_eval(p, x, u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (i = 0; i < 2 * n; i++) {
        acc[i] = y.xdot[ELASTIC_VX(n) + i];
        if (fabs(acc[i]) > worst) worst = fabs(acc[i]);
    }
    return worst;
}

/* The rigid-link equilibrium as the first guess: the links' angles from the positions in
 * x, solved by the rigid model (cable.h) for the unstretched lengths, its masses placed
 * back into x. The elastic equilibrium is near it (stretched by tension / stiffness). */
static CableStatus rigid_guess(const ElasticParams *p, double *x, const double *u)
{
    const int n = p->cable.n;
    double rigid[CABLE_MAX_NX] = {0}, up_x = x[ELASTIC_X_A], up_h = x[ELASTIC_H_A];
    int j, it;
    double res;
    CableStatus status;
    for (j = 0; j < 4; j++) rigid[j] = x[j];
    for (j = 0; j < n; j++) {
        rigid[CABLE_THETA + j] = atan2(up_x - x[ELASTIC_X + j], up_h - x[ELASTIC_H(n) + j]);
        up_x = x[ELASTIC_X + j];
        up_h = x[ELASTIC_H(n) + j];
    }
    rigid[CABLE_L1(n)] = x[ELASTIC_L1(n)];
    rigid[CABLE_L1_DOT(n)] = x[ELASTIC_L1_DOT(n)];
    status = cable_equilibrium(&p->cable, rigid, u, &it, &res);
    if (status != CABLE_OK) return status;
    up_x = x[ELASTIC_X_A];
    up_h = x[ELASTIC_H_A];
    for (j = 0; j < n; j++) {
        double L = j == 0 ? x[ELASTIC_L1(n)] : p->cable.l;
        up_x -= L * sin(rigid[CABLE_THETA + j]);
        up_h -= L * cos(rigid[CABLE_THETA + j]);
        x[ELASTIC_X + j] = up_x;
        x[ELASTIC_H(n) + j] = up_h;
    }
    return CABLE_OK;
}

CableStatus elastic_equilibrium(const ElasticParams *p, double *x, const double *u, int *iterations,
                                double *residual)
{
    double (*J)[EQ_MAX] = malloc(sizeof(double[EQ_MAX][EQ_MAX]));
    const int n = p->cable.n, nx = ELASTIC_NX(n), m = 2 * n;
    double acc[EQ_MAX], step[EQ_MAX], trial[ELASTIC_MAX_NX], seed[ELASTIC_MAX_NX] = {0};
    ElasticOutputs y, dy;
    int it, i, j;
    double res;
    for (j = 0; j < n; j++) {
        x[ELASTIC_VX(n) + j] = x[ELASTIC_VX_A];
        x[ELASTIC_VH(n) + j] = x[ELASTIC_VH_A];
    }
    CableStatus status = rigid_guess(p, x, u);
    res = acceleration_residual(p, x, u, acc);
    *iterations = 0;
    *residual = res;
    if (!J) return CABLE_NO_CONVERGENCE;
    if (status == CABLE_OK && !isfinite(res)) status = CABLE_BAD_INPUT;
    for (it = 0; status == CABLE_OK && it < 100 && res > 1e-10; it++) {
        for (j = 0; j < m && status == CABLE_OK; j++) {
            seed[ELASTIC_X + j] = 1.0;
            if (elastic_eval(p, x, u, seed, NULL, &y, &dy) != CABLE_OK) status = CABLE_BAD_INPUT;
            seed[ELASTIC_X + j] = 0.0;
            for (i = 0; i < m; i++) J[i][j] = dy.xdot[ELASTIC_VX(n) + i];
        }
        for (i = 0; i < m; i++) step[i] = -acc[i];
        if (status != CABLE_OK || !dense_lu_solve(m, EQ_MAX, &J[0][0], step)) {
            if (status == CABLE_OK) status = CABLE_SINGULAR;
            break;
        }
        double lambda = 1.0, res_trial = INFINITY;
        for (; lambda > 1e-6; lambda *= 0.5) {
            memcpy(trial, x, sizeof(double) * nx);
            for (j = 0; j < m; j++) trial[ELASTIC_X + j] += lambda * step[j];
            res_trial = acceleration_residual(p, trial, u, acc);
            if (res_trial < res) break;
        }
        if (!(res_trial < res)) break; /* no further decrease: at round-off level */
        memcpy(x, trial, sizeof(double) * nx);
        res = res_trial;
    }
    free(J);
    *iterations = it;
    *residual = res;
    if (status != CABLE_OK) return status;
    return res < 1e-6 ? CABLE_OK : CABLE_NO_CONVERGENCE;
}
