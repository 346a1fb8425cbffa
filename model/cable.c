/* Equations of motion of the towed cable by Kane's method, written over dual
 * numbers so one pass gives the model and its exact directional derivatives.
 *
 * Derivation (see cable.h for the conventions). With e_j = (sin th_j, cos th_j),
 * e'_j = (cos th_j, -sin th_j), link lengths L_j and the tow point r_0:
 *   r_i = r_0 - sum_{j<=i} L_j e_j
 *   a_i = c_i - sum_{j<=i} L_j e'_j th''_j,
 *   c_i = a_0 - sum_{j<=i} (L''_j e_j + 2 L'_j w_j e'_j - L_j w_j^2 e_j)
 * The partial velocity of mass i along w_k is -L_k e'_k (i >= k), so Kane's
 * equations sum_{i>=k} (F_i - m_i a_i) . e'_k = 0 give M th'' = B with
 *   M_kj = (sum_{i>=max(j,k)} m_i) L_j L_k cos(th_j - th_k),  cos(th_j - th_k) = e_j . e_k
 *   B_k  = L_k e'_k . S_k,  S_k = sum_{i>=k} (m_i c_i - F_i).
 *
 * Compiled on its own, this file gives the functions of cable.h, over one tangent.
 * Included after defining CABLE_JACOBIAN_TANGENTS (see cable.h), it gives instead the
 * same equations over that many tangents, each the derivatives by one state or input:
 * a Jacobian in passes of that many columns. */
#include "cable.h"

#ifdef CABLE_JACOBIAN_TANGENTS
#define DUAL_TANGENTS CABLE_JACOBIAN_TANGENTS
#endif
#include "dual.h"
#include "cable_loads.h"
#include "dense_lu.h"
#include "vector_clones.h"

#include <math.h>
#include <string.h>

/* Solve M z = b in place (b -> z), M symmetric positive definite with its lower triangle
 * given. The values by Cholesky (the factor into G, or G as given when `factored`: M's
 * factor, from an evaluation at the same point); the tangents from the derivative of
 * M z = b, M z' = b' - M' z, by the same factor: the factorization itself is not
 * differentiated, which would cost a multiple of it per tangent. */
static int cholesky_solve(int n, dual M[][CABLE_MAX_LINKS], dual *b, double G[][CABLE_MAX_LINKS], int factored)
{
    double z[CABLE_MAX_LINKS], r[CABLE_MAX_LINKS][DUAL_TANGENTS];
    int i, j, k;
    for (j = 0; j < n && !factored; j++) {
        double s = M[j][j].v;
        for (k = 0; k < j; k++) s = s - G[j][k] * G[j][k];
        if (!(s > 0.0)) return 0;
        G[j][j] = sqrt(s);
        for (i = j + 1; i < n; i++) {
            double t = M[i][j].v;
            for (k = 0; k < j; k++) t = t - G[i][k] * G[j][k];
            G[i][j] = t / G[j][j];
        }
    }
    for (i = 0; i < n; i++) z[i] = b[i].v;
    for (i = 0; i < n; i++) {
        for (k = 0; k < i; k++) z[i] = z[i] - G[i][k] * z[k];
        z[i] = z[i] / G[i][i];
    }
    for (i = n - 1; i >= 0; i--) {
        for (k = i + 1; k < n; k++) z[i] = z[i] - G[k][i] * z[k];
        z[i] = z[i] / G[i][i];
    }
    /* all tangents at once, each through the same operations as on its own */
    for (i = 0; i < n; i++) {
        EACH_TANGENT(t) r[i][t] = b[i].t[t];
        for (j = 0; j < n; j++) {
            const dual *m = j <= i ? &M[i][j] : &M[j][i];
            EACH_TANGENT(t) r[i][t] -= m->t[t] * z[j];
        }
    }
    for (i = 0; i < n; i++) {
        for (k = 0; k < i; k++) EACH_TANGENT(t) r[i][t] -= G[i][k] * r[k][t];
        EACH_TANGENT(t) r[i][t] /= G[i][i];
    }
    for (i = n - 1; i >= 0; i--) {
        for (k = i + 1; k < n; k++) EACH_TANGENT(t) r[i][t] -= G[k][i] * r[k][t];
        EACH_TANGENT(t) r[i][t] /= G[i][i];
    }
    for (i = 0; i < n; i++) {
        EACH_TANGENT(t) b[i].t[t] = r[i][t];
        b[i].v = z[i];
    }
    return 1;
}

/* The working values of one evaluation, over dual numbers. In r, v, c and va index 0
 * is the tow point and index i = 1..n mass i; the other arrays are per link j = 0..n-1. */
typedef struct {
    int n;
    dual X[CABLE_MAX_NX], U[CABLE_NU];   /* state and input, with the seed directions */
    dual L[CABLE_MAX_LINKS];              /* link lengths */
    dvec e[CABLE_MAX_LINKS];              /* link directions, lower end -> upper end (r_j = r_j+1 + L_j e_j) */
    dvec ep[CABLE_MAX_LINKS];             /* their derivatives by the link angle */
    dual m[CABLE_MAX_LINKS];              /* lumped masses */
    dual mtail[CABLE_MAX_LINKS + 1];      /* sum of the masses from each one to the tip */
    dvec r[CABLE_MAX_LINKS + 1];          /* positions */
    dvec v[CABLE_MAX_LINKS + 1];          /* velocities */
    dvec c[CABLE_MAX_LINKS + 1];          /* accelerations without the angular-acceleration terms */
    dvec va[CABLE_MAX_LINKS + 1];         /* velocities relative to the air */
    dvec F[CABLE_MAX_LINKS];              /* external forces on the masses */
    dual alpha[CABLE_MAX_LINKS];          /* angles of attack of the links */
    dvec S[CABLE_MAX_LINKS + 1];          /* S_k of the derivation above */
    dual M[CABLE_MAX_LINKS][CABLE_MAX_LINKS]; /* mass matrix, lower triangle */
    double G[CABLE_MAX_LINKS][CABLE_MAX_LINKS]; /* the Cholesky factor of its value */
    double G_captured[CABLE_MAX_LINKS][CABLE_MAX_LINKS]; /* that of M+ (the capture below) */
    int factored; /* G and G_captured are those of this point already (a Jacobian's later passes) */
    dual acc[CABLE_MAX_LINKS];            /* B, then the angular accelerations M^-1 B */
    dual xdot[CABLE_MAX_NX];
    dual tension_link[CABLE_MAX_LINKS], deflection;
    dual omega_captured[CABLE_MAX_LINKS]; /* the impulsive capture of m_capture (cable.h) */
    dual impulse_link[CABLE_MAX_LINKS];
    dvec impulse_tow;
    dual capture_energy_loss;
} Chain;

/* Loads the state and input with zero tangents; refuses points outside the model's domain. */
static CableStatus load_point(Chain *k, int n, const double *x, const double *u)
{
    int i;
    k->n = n;
    for (i = 0; i < CABLE_NX(n); i++) {
        k->X[i] = d_const(x[i]);
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
    }
    for (i = 0; i < CABLE_NU; i++) {
        k->U[i] = d_const(u[i]);
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
    }
    if (!(x[CABLE_L1(n)] > 0.0)) return CABLE_BAD_INPUT;
    return CABLE_OK;
}

/* Link lengths and directions, and the cable mass lumped half to each end of every
 * link; the tip mass also carries the towed body. */
static void links(const CableParams *p, Chain *k)
{
    const int n = k->n;
    int j;
    for (j = 0; j < n; j++) {
        dual th = k->X[CABLE_THETA + j];
        k->L[j] = j == 0 ? k->X[CABLE_L1(n)] : d_const(p->l);
        k->e[j] = v_make(d_sin(th), d_cos(th));
        k->ep[j] = v_make(k->e[j].h, d_neg(k->e[j].x));
    }
    cable_lumped_masses(p, n, k->L, k->m);
    k->mtail[n] = d_const(0.0);
    for (j = n - 1; j >= 0; j--) k->mtail[j] = d_add(k->mtail[j + 1], k->m[j]);
}

/* Positions, velocities and accelerations (less the angular-acceleration terms) from
 * the tow point down the chain, and the velocities relative to the air. */
static void kinematics(const CableParams *p, Chain *k)
{
    const int n = k->n;
    const dual *X = k->X, *U = k->U;
    int j;
    k->r[0] = v_make(X[CABLE_X_A], X[CABLE_H_A]);
    k->v[0] = v_make(X[CABLE_VX_A], X[CABLE_VH_A]);
    k->c[0] = v_make(U[CABLE_AX_A], U[CABLE_AH_A]);
    for (j = 0; j < n; j++) {
        dual Ld = j == 0 ? X[CABLE_L1_DOT(n)] : d_const(0.0);
        dual Ldd = j == 0 ? U[CABLE_U_REEL] : d_const(0.0);
        dual w = X[CABLE_OMEGA(n) + j];
        dual L = k->L[j];
        dvec e = k->e[j], ep = k->ep[j];
        k->r[j + 1] = v_sub(k->r[j], v_mul(e, L));
        k->v[j + 1] = v_sub(k->v[j], v_add(v_mul(e, Ld), v_mul(ep, d_mul(L, w))));
        k->c[j + 1] = v_sub(k->c[j], v_add(v_mul(e, d_sub(Ldd, d_mul(L, d_mul(w, w)))),
                                           v_mul(ep, d_scale(d_mul(Ld, w), 2.0))));
    }
    for (j = 0; j <= n; j++) k->va[j] = cable_air_velocity(p, k->r[j], k->v[j]);
}

/* Kane's equations M th'' = B: S_k, B (into acc) and the lower triangle of M. */
static void mass_matrix(Chain *k)
{
    const int n = k->n;
    int j, i;
    k->S[n] = v_make(d_const(0.0), d_const(0.0));
    for (j = n - 1; j >= 0; j--) k->S[j] = v_add(k->S[j + 1], v_sub(v_mul(k->c[j + 1], k->m[j]), k->F[j]));
    for (i = 0; i < n; i++) {
        k->acc[i] = d_mul(k->L[i], v_dot(k->ep[i], k->S[i]));
        for (j = 0; j <= i; j++)
            k->M[i][j] = d_mul(d_mul(k->mtail[i], d_mul(k->L[j], k->L[i])), v_dot(k->e[j], k->e[i]));
    }
}

/* The state derivatives, in the state layout, once th'' is known. */
static void state_derivatives(Chain *k)
{
    const int n = k->n;
    const dual *X = k->X, *U = k->U;
    int j;
    k->xdot[CABLE_X_A] = X[CABLE_VX_A];
    k->xdot[CABLE_H_A] = X[CABLE_VH_A];
    k->xdot[CABLE_VX_A] = U[CABLE_AX_A];
    k->xdot[CABLE_VH_A] = U[CABLE_AH_A];
    for (j = 0; j < n; j++) {
        k->xdot[CABLE_THETA + j] = X[CABLE_OMEGA(n) + j];
        k->xdot[CABLE_OMEGA(n) + j] = k->acc[j];
    }
    k->xdot[CABLE_L1(n)] = X[CABLE_L1_DOT(n)];
    k->xdot[CABLE_L1_DOT(n)] = U[CABLE_U_REEL];
}

/* Tension of every link k by Newton's law on the masses outboard of it:
 * T_k = sum_{j>=k} (m_j a_j - F_j), with a_j = c_j - sum_{i<=j} e'_i L_i th''_i, so
 * T_k = S_k - sum_i e'_i L_i th''_i mtail_max(i,k); the tension is its component along the
 * link (it is along the link by Kane's equation k). */
static void link_tensions(Chain *k)
{
    const int n = k->n;
    dvec inboard = v_make(d_const(0.0), d_const(0.0));  /* sum_{i<k} e'_i L_i th''_i */
    dvec outboard = v_make(d_const(0.0), d_const(0.0)); /* sum_{i>=k} e'_i L_i th''_i mtail_i */
    dvec q[CABLE_MAX_LINKS];
    int j;
    for (j = 0; j < n; j++) q[j] = v_mul(k->ep[j], d_mul(k->L[j], k->acc[j]));
    for (j = 0; j < n; j++) outboard = v_add(outboard, v_mul(q[j], k->mtail[j]));
    for (j = 0; j < n; j++) {
        dvec T = v_sub(v_sub(k->S[j], v_mul(inboard, k->mtail[j])), outboard);
        k->tension_link[j] = v_dot(T, k->e[j]);
        inboard = v_add(inboard, q[j]);
        outboard = v_sub(outboard, v_mul(q[j], k->mtail[j]));
    }
}

/* Largest distance of a mass from the straight line tow point -> tip. */
static void largest_deflection(Chain *k)
{
    dvec chord = v_sub(k->r[k->n], k->r[0]);
    dual clen = v_norm(chord);
    int j;
    k->deflection = d_const(0.0);
    if (!(clen.v > 0.0)) return;
    for (j = 1; j < k->n; j++) {
        dual dist = d_abs(d_div(v_cross(v_sub(k->r[j], k->r[0]), chord), clen));
        if (dist.v > k->deflection.v) k->deflection = dist;
    }
}

/* Twice the kinetic energy of the masses at velocities v[1..n] in the frame moving at v0. */
static dual twice_kinetic(const Chain *k, const dvec *v, dvec v0)
{
    dual e = d_const(0.0);
    int j;
    for (j = 0; j < k->n; j++) {
        dvec u = v_sub(v[j + 1], v0);
        e = d_add(e, d_mul(k->m[j], v_dot(u, u)));
    }
    return e;
}

/* The impulsive capture of p->m_capture at this state (cable.h). M becomes M+ and
 * G_captured its factor: call after the accelerations are solved. Returns 0 if M+ is
 * singular. */
static int capture(const CableParams *p, Chain *k)
{
    const int n = k->n;
    const double mp = p->m_capture;
    dvec vplus[CABLE_MAX_LINKS + 1], dv[CABLE_MAX_LINKS + 1], P;
    dual *dw = k->omega_captured;
    dual lost;
    int i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j <= i; j++)
            k->M[i][j] = d_add(k->M[i][j], d_scale(d_mul(d_mul(k->L[i], k->L[j]), v_dot(k->e[i], k->e[j])), mp));
        dw[i] = d_scale(d_mul(k->L[i], v_dot(k->ep[i], k->v[n])), mp);
    }
    if (!cholesky_solve(n, k->M, dw, k->G_captured, k->factored)) return 0;
    dv[0] = v_make(d_const(0.0), d_const(0.0));
    vplus[0] = k->v[0];
    for (j = 0; j < n; j++) {
        dv[j + 1] = v_sub(dv[j], v_mul(k->ep[j], d_mul(k->L[j], dw[j])));
        vplus[j + 1] = v_add(k->v[j + 1], dv[j + 1]);
    }
    P = v_scale(vplus[n], mp);
    for (j = n - 1; j >= 0; j--) {
        P = v_add(P, v_mul(dv[j + 1], k->m[j]));
        k->impulse_link[j] = v_dot(k->e[j], P);
    }
    k->impulse_tow = P;
    for (j = 0; j < n; j++) dw[j] = d_add(k->X[CABLE_OMEGA(n) + j], dw[j]);
    /* in the tow point's frame the payload moves at -v0 before and v_tip+ - v0 after */
    lost = d_sub(twice_kinetic(k, k->v, k->v[0]), twice_kinetic(k, vplus, k->v[0]));
    lost = d_add(lost, d_scale(d_sub(v_dot(k->v[0], k->v[0]), v_dot(v_sub(vplus[n], k->v[0]), v_sub(vplus[n], k->v[0]))), mp));
    k->capture_energy_loss = d_sub(d_scale(lost, 0.5), d_mul(k->impulse_link[0], k->X[CABLE_L1_DOT(n)]));
    return 1;
}

/* No capture: the rates held, no impulse. */
static void no_capture(Chain *k)
{
    int j;
    for (j = 0; j < k->n; j++) {
        k->omega_captured[j] = k->X[CABLE_OMEGA(k->n) + j];
        k->impulse_link[j] = d_const(0.0);
    }
    k->impulse_tow = v_make(d_const(0.0), d_const(0.0));
    k->capture_energy_loss = d_const(0.0);
}

/* The equations at the point and seeds loaded in k. */
static CableStatus chain_eval(const CableParams *p, Chain *k)
{
    int i;
    links(p, k);
    kinematics(p, k);
    cable_external_forces(p, k->n, k->m, k->L, k->e, k->va, k->F, k->alpha);
    mass_matrix(k);
    if (!cholesky_solve(k->n, k->M, k->acc, k->G, k->factored)) return CABLE_SINGULAR;
    state_derivatives(k);
    link_tensions(k);
    largest_deflection(k);
    if (!(p->m_capture > 0.0)) no_capture(k);
    else if (!capture(p, k)) return CABLE_SINGULAR;
    for (i = 0; i < CABLE_NX(k->n); i++) {
        if (!isfinite(k->xdot[i].v)) return CABLE_BAD_INPUT;
        EACH_TANGENT(t) if (!isfinite(k->xdot[i].t[t])) return CABLE_BAD_INPUT;
    }
    return CABLE_OK;
}

/* Which part of the results chain_store copies out: the values, or tangent `which`. */
enum { CHAIN_VALUE = -1 };

static double part(const dual *a, int which) { return which == CHAIN_VALUE ? a->v : a->t[which]; }

static void chain_store(const Chain *k, int which, CableOutputs *y)
{
    const int n = k->n;
    int i, j;
    for (i = 0; i < CABLE_NX(n); i++) y->xdot[i] = part(&k->xdot[i], which);
    y->x_tip = part(&k->r[n].x, which);
    y->h_tip = part(&k->r[n].h, which);
    y->vx_tip = part(&k->v[n].x, which);
    y->vh_tip = part(&k->v[n].h, which);
    for (j = 0; j < n; j++) {
        y->x[j] = part(&k->r[j + 1].x, which);
        y->h[j] = part(&k->r[j + 1].h, which);
        y->alpha[j] = part(&k->alpha[j], which);
    }
    y->tension = part(&k->tension_link[0], which);
    y->deflection_max = part(&k->deflection, which);
    for (j = 0; j < n; j++) {
        y->omega_captured[j] = part(&k->omega_captured[j], which);
        y->impulse_link[j] = part(&k->impulse_link[j], which);
        y->tension_link[j] = part(&k->tension_link[j], which);
    }
    y->impulse_winch = part(&k->impulse_link[0], which);
    y->impulse_tow_x = part(&k->impulse_tow.x, which);
    y->impulse_tow_h = part(&k->impulse_tow.h, which);
    y->capture_energy_loss = part(&k->capture_energy_loss, which);
}

#ifdef CABLE_JACOBIAN_TANGENTS /* the pass for the includer (see cable.h) */

/* The equations at (x, u) with a unit seed on each of the knowns first, first + 1, ...
 * (the states, then the inputs): tangent i holds the derivatives by known first + i,
 * and is zero past the last known. `again`: k holds a pass at this same point, whose
 * factors of the mass matrices this one reuses. Compiled for AVX2 too, which takes four
 * tangents at a time (vector_clones.h). */
VECTOR_CLONES static CableStatus cable_jacobian_pass(const CableParams *p, const double *x, const double *u,
                                                   int first, int again, Chain *k)
{
    const int nx = CABLE_NX(p->n);
    int i;
    CableStatus status = load_point(k, p->n, x, u);
    if (status != CABLE_OK) return status;
    k->factored = again;
    for (i = 0; i < DUAL_TANGENTS; i++) {
        int known = first + i;
        if (known < nx) k->X[known].t[i] = 1.0;
        else if (known < nx + CABLE_NU) k->U[known - nx].t[i] = 1.0;
    }
    return chain_eval(p, k);
}

#else /* the functions of cable.h */

const char *cable_params_problem(const CableParams *p)
{
    int i;
    if (p->n < 1 || p->n > CABLE_MAX_LINKS) return "n: the number of links must be in [1, 64]";
    if (p->wind_pulse_A != 0.0 && !(p->wind_pulse_x1 > p->wind_pulse_x0))
        return "wind_pulse_x1: must be greater than wind_pulse_x0 when wind_pulse_A is not 0";
    if (p->wind_table_n < 0 || p->wind_table_n > CABLE_WIND_TABLE_MAX)
        return "wind_table_n: must be in [0, 64]";
    for (i = 1; i < p->wind_table_n; i++)
        if (!(p->wind_table_x[i] > p->wind_table_x[i - 1]))
            return "wind_table_x: must be strictly increasing over its first wind_table_n entries";
    return NULL;
}

CableStatus cable_eval(const CableParams *p, const double *x, const double *u,
                       const double *dx, const double *du,
                       CableOutputs *y, CableOutputs *dy)
{
    Chain k;
    int i;
    CableStatus status = load_point(&k, p->n, x, u);
    if (status != CABLE_OK) return status;
    k.factored = 0;
    for (i = 0; i < CABLE_NX(k.n); i++) k.X[i].t[0] = dx ? dx[i] : 0.0;
    for (i = 0; i < CABLE_NU; i++) k.U[i].t[0] = du ? du[i] : 0.0;
    status = chain_eval(p, &k);
    if (status != CABLE_OK) return status;
    if (y) chain_store(&k, CHAIN_VALUE, y);
    if (dy) chain_store(&k, 0, dy);
    return CABLE_OK;
}

static double angular_residual(const CableParams *p, const double *x, const double *u, double *acc)
{
    CableOutputs y;
    int j;
    double worst = 0.0;
    if (cable_eval(p, x, u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (j = 0; j < p->n; j++) {
        acc[j] = y.xdot[CABLE_OMEGA(p->n) + j];
        if (fabs(acc[j]) > worst) worst = fabs(acc[j]);
    }
    return worst;
}

static CableStatus newton(const CableParams *p, double *x, const double *u, int *iterations, double *residual);

CableStatus cable_equilibrium(const CableParams *p, double *x, const double *u,
                              int *iterations, double *residual)
{
    const int n = p->n;
    int j;
    /* First guesses after the angles given: hanging, then ever more trailing. */
    static const double guesses[] = {0.0, 0.5, 1.0, 1.3};
    double given[CABLE_MAX_LINKS];
    int attempt, total = 0;
    CableStatus status = CABLE_NO_CONVERGENCE;
    double res = INFINITY;

    for (j = 0; j < n; j++) given[j] = x[CABLE_THETA + j];
    for (attempt = 0; attempt <= (int)(sizeof guesses / sizeof guesses[0]); attempt++) {
        int it;
        for (j = 0; j < n; j++) x[CABLE_THETA + j] = attempt == 0 ? given[j] : guesses[attempt - 1];
        status = newton(p, x, u, &it, &res);
        total += it;
        if (status == CABLE_OK) break;
    }
    if (status != CABLE_OK)
        for (j = 0; j < n; j++) x[CABLE_THETA + j] = given[j];
    if (iterations) *iterations = total;
    if (residual) *residual = res;
    return status;
}

/* Damped Newton on the angles from the angles in x, with the exact Jacobian. */
static CableStatus newton(const CableParams *p, double *x, const double *u, int *iterations, double *residual)
{
    const int n = p->n, nx = CABLE_NX(n);
    double acc[CABLE_MAX_LINKS], trial[CABLE_MAX_NX], seed[CABLE_MAX_NX] = {0};
    double J[CABLE_MAX_LINKS][CABLE_MAX_LINKS], step[CABLE_MAX_LINKS];
    CableOutputs y, dy;
    int it = 0, i, j;
    double res = angular_residual(p, x, u, acc);

    *iterations = 0;
    *residual = res;
    if (!isfinite(res)) return CABLE_BAD_INPUT;
    for (it = 0; it < 60 && res > 1e-13; it++) {
        for (j = 0; j < n; j++) {
            seed[CABLE_THETA + j] = 1.0;
            if (cable_eval(p, x, u, seed, NULL, &y, &dy) != CABLE_OK) return CABLE_BAD_INPUT;
            seed[CABLE_THETA + j] = 0.0;
            for (i = 0; i < n; i++) J[i][j] = dy.xdot[CABLE_OMEGA(n) + i];
        }
        for (i = 0; i < n; i++) step[i] = -acc[i];
        if (!dense_lu_solve(n, CABLE_MAX_LINKS, &J[0][0], step)) return CABLE_SINGULAR;
        double lambda = 1.0, res_trial = INFINITY;
        for (; lambda > 1e-6; lambda *= 0.5) {
            memcpy(trial, x, sizeof(double) * nx);
            for (j = 0; j < n; j++) trial[CABLE_THETA + j] += lambda * step[j];
            res_trial = angular_residual(p, trial, u, acc);
            if (res_trial < res) break;
        }
        if (!(res_trial < res)) break; /* no further decrease: at round-off level */
        memcpy(x, trial, sizeof(double) * nx);
        res = res_trial;
    }
    *iterations = it;
    *residual = res;
    return res < 1e-9 ? CABLE_OK : CABLE_NO_CONVERGENCE;
}

#endif /* CABLE_JACOBIAN_TANGENTS */
