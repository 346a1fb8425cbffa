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
 * Included by the file that compiles it: cable.c, over one tangent, for the functions
 * of cable.h; and, after defining CABLE_JACOBIAN_TANGENTS (see cable.h), the cable
 * adapter, over that many tangents, each the derivatives by one state or input: a
 * Jacobian in passes of that many columns. */
#include "cable.h"

#ifdef CABLE_JACOBIAN_TANGENTS
#define DUAL_TANGENTS CABLE_JACOBIAN_TANGENTS
#endif
#include "dual.h"
#include "cable_loads.h"
#include "vector_clones.h"

#include <math.h>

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
static CableStatus load_point(Chain *chain, int n, const double *x, const double *u)
{
    int i;
    chain->n = n;
    for (i = 0; i < CABLE_NX(n); i++) {
        chain->X[i] = d_const(x[i]);
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
    }
    for (i = 0; i < CABLE_NU; i++) {
        chain->U[i] = d_const(u[i]);
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
    }
    if (!(x[CABLE_L1(n)] > 0.0)) return CABLE_BAD_INPUT;
    return CABLE_OK;
}

/* Link lengths and directions, and the cable mass lumped half to each end of every
 * link; the tip mass also carries the towed body. */
static void links(const CableParams *p, Chain *chain)
{
    const int n = chain->n;
    int j;
    for (j = 0; j < n; j++) {
        dual th = chain->X[CABLE_THETA + j];
        chain->L[j] = j == 0 ? chain->X[CABLE_L1(n)] : d_const(p->l);
        chain->e[j] = v_make(d_sin(th), d_cos(th));
        chain->ep[j] = v_make(chain->e[j].h, d_neg(chain->e[j].x));
    }
    cable_lumped_masses(p, n, chain->L, chain->m);
    chain->mtail[n] = d_const(0.0);
    for (j = n - 1; j >= 0; j--) chain->mtail[j] = d_add(chain->mtail[j + 1], chain->m[j]);
}

/* Positions, velocities and accelerations (less the angular-acceleration terms) from
 * the tow point down the chain, and the velocities relative to the air. */
static void kinematics(const CableParams *p, Chain *chain)
{
    const int n = chain->n;
    const dual *X = chain->X, *U = chain->U;
    int j;
    chain->r[0] = v_make(X[CABLE_X_A], X[CABLE_H_A]);
    chain->v[0] = v_make(X[CABLE_VX_A], X[CABLE_VH_A]);
    chain->c[0] = v_make(U[CABLE_AX_A], U[CABLE_AH_A]);
    for (j = 0; j < n; j++) {
        dual Ld = j == 0 ? X[CABLE_L1_DOT(n)] : d_const(0.0);
        dual Ldd = j == 0 ? U[CABLE_U_REEL] : d_const(0.0);
        dual w = X[CABLE_OMEGA(n) + j];
        dual L = chain->L[j];
        dvec e = chain->e[j], ep = chain->ep[j];
        chain->r[j + 1] = v_sub(chain->r[j], v_mul(e, L));
        chain->v[j + 1] = v_sub(chain->v[j], v_add(v_mul(e, Ld), v_mul(ep, d_mul(L, w))));
        chain->c[j + 1] = v_sub(chain->c[j], v_add(v_mul(e, d_sub(Ldd, d_mul(L, d_mul(w, w)))),
                                           v_mul(ep, d_scale(d_mul(Ld, w), 2.0))));
    }
    for (j = 0; j <= n; j++) chain->va[j] = cable_air_velocity(p, chain->r[j], chain->v[j]);
}

/* Kane's equations M th'' = B: S_k, B (into acc) and the lower triangle of M. */
static void mass_matrix(Chain *chain)
{
    const int n = chain->n;
    int j, i;
    chain->S[n] = v_make(d_const(0.0), d_const(0.0));
    for (j = n - 1; j >= 0; j--)
        chain->S[j] = v_add(chain->S[j + 1], v_sub(v_mul(chain->c[j + 1], chain->m[j]), chain->F[j]));
    for (i = 0; i < n; i++) {
        chain->acc[i] = d_mul(chain->L[i], v_dot(chain->ep[i], chain->S[i]));
        for (j = 0; j <= i; j++)
            chain->M[i][j] = d_mul(d_mul(chain->mtail[i], d_mul(chain->L[j], chain->L[i])),
                                   v_dot(chain->e[j], chain->e[i]));
    }
}

/* The state derivatives, in the state layout, once th'' is known. */
static void state_derivatives(Chain *chain)
{
    const int n = chain->n;
    const dual *X = chain->X, *U = chain->U;
    int j;
    chain->xdot[CABLE_X_A] = X[CABLE_VX_A];
    chain->xdot[CABLE_H_A] = X[CABLE_VH_A];
    chain->xdot[CABLE_VX_A] = U[CABLE_AX_A];
    chain->xdot[CABLE_VH_A] = U[CABLE_AH_A];
    for (j = 0; j < n; j++) {
        chain->xdot[CABLE_THETA + j] = X[CABLE_OMEGA(n) + j];
        chain->xdot[CABLE_OMEGA(n) + j] = chain->acc[j];
    }
    chain->xdot[CABLE_L1(n)] = X[CABLE_L1_DOT(n)];
    chain->xdot[CABLE_L1_DOT(n)] = U[CABLE_U_REEL];
}

/* Tension of every link k by Newton's law on the masses outboard of it:
 * T_k = sum_{j>=k} (m_j a_j - F_j), with a_j = c_j - sum_{i<=j} e'_i L_i th''_i, so
 * T_k = S_k - sum_i e'_i L_i th''_i mtail_max(i,k); the tension is its component along the
 * link (it is along the link by Kane's equation k). */
static void link_tensions(Chain *chain)
{
    const int n = chain->n;
    dvec inboard = v_make(d_const(0.0), d_const(0.0));  /* sum_{i<k} e'_i L_i th''_i */
    dvec outboard = v_make(d_const(0.0), d_const(0.0)); /* sum_{i>=k} e'_i L_i th''_i mtail_i */
    dvec q[CABLE_MAX_LINKS];
    int j;
    for (j = 0; j < n; j++) q[j] = v_mul(chain->ep[j], d_mul(chain->L[j], chain->acc[j]));
    for (j = 0; j < n; j++) outboard = v_add(outboard, v_mul(q[j], chain->mtail[j]));
    for (j = 0; j < n; j++) {
        dvec T = v_sub(v_sub(chain->S[j], v_mul(inboard, chain->mtail[j])), outboard);
        chain->tension_link[j] = v_dot(T, chain->e[j]);
        inboard = v_add(inboard, q[j]);
        outboard = v_sub(outboard, v_mul(q[j], chain->mtail[j]));
    }
}

/* Largest distance of a mass from the straight line tow point -> tip. */
static void largest_deflection(Chain *chain)
{
    dvec chord = v_sub(chain->r[chain->n], chain->r[0]);
    dual clen = v_norm(chord);
    int j;
    chain->deflection = d_const(0.0);
    if (!(clen.v > 0.0)) return;
    for (j = 1; j < chain->n; j++) {
        dual dist = d_abs(d_div(v_cross(v_sub(chain->r[j], chain->r[0]), chord), clen));
        if (dist.v > chain->deflection.v) chain->deflection = dist;
    }
}

/* Twice the kinetic energy of the masses at velocities v[1..n] in the frame moving at v0. */
static dual twice_kinetic(const Chain *chain, const dvec *v, dvec v0)
{
    dual e = d_const(0.0);
    int j;
    for (j = 0; j < chain->n; j++) {
        dvec u = v_sub(v[j + 1], v0);
        e = d_add(e, d_mul(chain->m[j], v_dot(u, u)));
    }
    return e;
}

/* The impulsive capture of p->m_capture at this state (cable.h). M becomes M+ and
 * G_captured its factor: call after the accelerations are solved. Returns 0 if M+ is
 * singular. */
static int capture(const CableParams *p, Chain *chain)
{
    const int n = chain->n;
    const double mp = p->m_capture;
    dvec vplus[CABLE_MAX_LINKS + 1], dv[CABLE_MAX_LINKS + 1], P;
    dual *dw = chain->omega_captured;
    dual lost;
    int i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j <= i; j++)
            chain->M[i][j] = d_add(chain->M[i][j], d_scale(d_mul(d_mul(chain->L[i], chain->L[j]),
                                                                 v_dot(chain->e[i], chain->e[j])), mp));
        dw[i] = d_scale(d_mul(chain->L[i], v_dot(chain->ep[i], chain->v[n])), mp);
    }
    if (!cholesky_solve(n, chain->M, dw, chain->G_captured, chain->factored)) return 0;
    dv[0] = v_make(d_const(0.0), d_const(0.0));
    vplus[0] = chain->v[0];
    for (j = 0; j < n; j++) {
        dv[j + 1] = v_sub(dv[j], v_mul(chain->ep[j], d_mul(chain->L[j], dw[j])));
        vplus[j + 1] = v_add(chain->v[j + 1], dv[j + 1]);
    }
    P = v_scale(vplus[n], mp);
    for (j = n - 1; j >= 0; j--) {
        P = v_add(P, v_mul(dv[j + 1], chain->m[j]));
        chain->impulse_link[j] = v_dot(chain->e[j], P);
    }
    chain->impulse_tow = P;
    for (j = 0; j < n; j++) dw[j] = d_add(chain->X[CABLE_OMEGA(n) + j], dw[j]);
    /* in the tow point's frame the payload moves at -v0 before and v_tip+ - v0 after */
    lost = d_sub(twice_kinetic(chain, chain->v, chain->v[0]), twice_kinetic(chain, vplus, chain->v[0]));
    lost = d_add(lost, d_scale(d_sub(v_dot(chain->v[0], chain->v[0]),
                                     v_dot(v_sub(vplus[n], chain->v[0]), v_sub(vplus[n], chain->v[0]))),
                               mp));
    chain->capture_energy_loss = d_sub(d_scale(lost, 0.5), d_mul(chain->impulse_link[0], chain->X[CABLE_L1_DOT(n)]));
    return 1;
}

/* No capture: the rates held, no impulse. */
static void no_capture(Chain *chain)
{
    int j;
    for (j = 0; j < chain->n; j++) {
        chain->omega_captured[j] = chain->X[CABLE_OMEGA(chain->n) + j];
        chain->impulse_link[j] = d_const(0.0);
    }
    chain->impulse_tow = v_make(d_const(0.0), d_const(0.0));
    chain->capture_energy_loss = d_const(0.0);
}

/* The equations at the point and seeds loaded in chain. */
static CableStatus chain_eval(const CableParams *p, Chain *chain)
{
    int i;
    links(p, chain);
    kinematics(p, chain);
    cable_external_forces(p, chain->n, chain->m, chain->L, chain->e, chain->va, chain->F, chain->alpha);
    mass_matrix(chain);
    if (!cholesky_solve(chain->n, chain->M, chain->acc, chain->G, chain->factored)) return CABLE_SINGULAR;
    state_derivatives(chain);
    link_tensions(chain);
    largest_deflection(chain);
    if (!(p->m_capture > 0.0)) no_capture(chain);
    else if (!capture(p, chain)) return CABLE_SINGULAR;
    for (i = 0; i < CABLE_NX(chain->n); i++) {
        if (!isfinite(chain->xdot[i].v)) return CABLE_BAD_INPUT;
        EACH_TANGENT(t) if (!isfinite(chain->xdot[i].t[t])) return CABLE_BAD_INPUT;
    }
    return CABLE_OK;
}

/* Which part of the results chain_store copies out: the values, or tangent `which`. */
enum { CHAIN_VALUE = -1 };

static double part(const dual *a, int which) { return which == CHAIN_VALUE ? a->v : a->t[which]; }

static void chain_store(const Chain *chain, int which, CableOutputs *y)
{
    const int n = chain->n;
    int i, j;
    for (i = 0; i < CABLE_NX(n); i++) y->xdot[i] = part(&chain->xdot[i], which);
    y->x_tip = part(&chain->r[n].x, which);
    y->h_tip = part(&chain->r[n].h, which);
    y->vx_tip = part(&chain->v[n].x, which);
    y->vh_tip = part(&chain->v[n].h, which);
    for (j = 0; j < n; j++) {
        y->x[j] = part(&chain->r[j + 1].x, which);
        y->h[j] = part(&chain->r[j + 1].h, which);
        y->alpha[j] = part(&chain->alpha[j], which);
    }
    y->tension = part(&chain->tension_link[0], which);
    y->deflection_max = part(&chain->deflection, which);
    for (j = 0; j < n; j++) {
        y->omega_captured[j] = part(&chain->omega_captured[j], which);
        y->impulse_link[j] = part(&chain->impulse_link[j], which);
        y->tension_link[j] = part(&chain->tension_link[j], which);
    }
    y->impulse_winch = part(&chain->impulse_link[0], which);
    y->impulse_tow_x = part(&chain->impulse_tow.x, which);
    y->impulse_tow_h = part(&chain->impulse_tow.h, which);
    y->capture_energy_loss = part(&chain->capture_energy_loss, which);
}

#ifdef CABLE_JACOBIAN_TANGENTS /* the pass for the includer (see cable.h) */

/* The equations at (x, u) with a unit seed on each of the knowns first, first + 1, ...
 * (the states, then the inputs): tangent i holds the derivatives by known first + i,
 * and is zero past the last known. `again`: chain holds a pass at this same point, whose
 * factors of the mass matrices this one reuses. Compiled for AVX2 too, which takes four
 * tangents at a time (vector_clones.h). */
VECTOR_CLONES static CableStatus cable_jacobian_pass(const CableParams *p, const double *x, const double *u,
                                                   int first, int again, Chain *chain)
{
    const int nx = CABLE_NX(p->n);
    int i;
    CableStatus status = load_point(chain, p->n, x, u);
    if (status != CABLE_OK) return status;
    chain->factored = again;
    for (i = 0; i < DUAL_TANGENTS; i++) {
        int known = first + i;
        if (known < nx) chain->X[known].t[i] = 1.0;
        else if (known < nx + CABLE_NU) chain->U[known - nx].t[i] = 1.0;
    }
    return chain_eval(p, chain);
}

#endif /* CABLE_JACOBIAN_TANGENTS */
