/* Equations of motion of the three-dimensional towed cable by Kane's method, written
 * over dual numbers so one pass gives the model and its exact directional derivatives.
 *
 * Derivation (see cable3d.h for the conventions). Link j has the generalised coordinates
 * q_j = (th_j, ph_j), rates (w_j, v_j) = (omega_j, omega_phi_j), direction
 *   e_j = (cos ph sin th, -sin ph, cos ph cos th)
 * and the partial derivatives
 *   e_t  = de/dth  = (cos ph cos th, 0, -cos ph sin th)
 *   e_p  = de/dph  = (-sin ph sin th, -cos ph, -sin ph cos th)
 *   e_tt = (-cos ph sin th, 0, -cos ph cos th) = (-e.x, 0, -e.h)
 *   e_tp = (-sin ph cos th, 0, sin ph sin th)  = (e_p.h, 0, -e_p.x)
 *   e_pp = -e
 * so e'_j = e_t w + e_p v and e''_j = e_t w' + e_p v' + k_j with the velocity-product
 * terms k_j = e_tt w^2 + 2 e_tp w v + e_pp v^2. With link lengths L_j and the tow point r_0:
 *   r_i = r_0 - sum_{j<=i} L_j e_j
 *   v_i = v_0 - sum_{j<=i} (L'_j e_j + L_j e'_j)
 *   a_i = c_i - sum_{j<=i} L_j (e_t,j w'_j + e_p,j v'_j),
 *   c_i = a_0 - sum_{j<=i} (L''_j e_j + 2 L'_j e'_j + L_j k_j).
 * The partial velocities of mass i (i >= k) along w_k and v_k are -L_k e_t,k and -L_k e_p,k,
 * so Kane's equations sum_{i>=k} (F_i - m_i a_i) . d_a e_k = 0 (d_a e = e_t or e_p) give
 * M q'' = B over the 2n unknowns q'' = (th''_1..th''_n, ph''_1..ph''_n) with
 *   M_(a,k),(b,j) = (sum_{i>=max(j,k)} m_i) L_j L_k (d_a e_k . d_b e_j)
 *   B_(a,k)       = L_k d_a e_k . S_k,  S_k = sum_{i>=k} (m_i c_i - F_i).
 * M = J^T diag(m) J for the Jacobian J of the mass velocities by the rates, whose columns
 * are independent unless some cos ph_j = 0: there M is positive definite. With every
 * ph_j = v_j = 0, e_p = (0, -1, 0) is normal to the x-h plane, e_t is cable.h's e', k_j =
 * -w^2 e_j, M has no th-ph coupling, B's ph part vanishes for in-plane loads, and the th
 * part is cable.h's: the planar model exactly.
 *
 * Included by the file that compiles it: cable3d.c, over one tangent, for the functions
 * of cable3d.h; and, after defining CABLE3D_JACOBIAN_TANGENTS (see cable3d.h), by a
 * translation unit that takes a Jacobian in passes of that many columns. */
#include "cable3d.h"

#ifdef CABLE3D_JACOBIAN_TANGENTS
#define DUAL_TANGENTS CABLE3D_JACOBIAN_TANGENTS
#endif
#include "dvec3.h"
#include "cable3d_loads.h"
#include "vector_clones.h"

#include <math.h>

/* The Cholesky factor of the value of M (lower triangle given) into G; 0 if M is not
 * positive definite. */
static int cholesky3_factor(int n, dual M[][CABLE3D_MAX_Q], double G[][CABLE3D_MAX_Q])
{
    int i, j, k;
    for (j = 0; j < n; j++) {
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
    return 1;
}

/* Solve M z = b in place (b -> z), M symmetric positive definite with its lower triangle
 * given, as cable_equations.inc's cholesky_solve: the values by the Cholesky factor G
 * (computed here, or as given when `factored`), the tangents from M z' = b' - M' z by the
 * same factor. Returns 0 if M is not positive definite. */
static int cholesky3_solve(int n, dual M[][CABLE3D_MAX_Q], dual *b, double G[][CABLE3D_MAX_Q], int factored)
{
    double z[CABLE3D_MAX_Q], r[CABLE3D_MAX_Q][DUAL_TANGENTS];
    int i, j, k;
    if (!factored && !cholesky3_factor(n, M, G)) return 0;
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
 * is the tow point and index i = 1..n mass i; the other per-link arrays are per link
 * j = 0..n-1; the arrays over q (M, acc, omega_captured) hold theta's n entries, then phi's. */
typedef struct {
    int n;
    dual X[CABLE3D_MAX_NX], U[CABLE3D_NU];  /* state and input, with the seed directions */
    dual L[CABLE_MAX_LINKS];                /* link lengths */
    dvec3 e[CABLE_MAX_LINKS];               /* link directions, lower end -> upper end */
    dvec3 et[CABLE_MAX_LINKS];              /* their derivatives by theta ... */
    dvec3 ep[CABLE_MAX_LINKS];              /* ... and by phi */
    dvec3 de[CABLE_MAX_LINKS];              /* their time derivatives e' */
    dual m[CABLE_MAX_LINKS];                /* lumped masses */
    dual mtail[CABLE_MAX_LINKS + 1];        /* sum of the masses from each one to the tip */
    dvec3 r[CABLE_MAX_LINKS + 1];           /* positions */
    dvec3 v[CABLE_MAX_LINKS + 1];           /* velocities */
    dvec3 c[CABLE_MAX_LINKS + 1];           /* accelerations without the angular-acceleration terms */
    dvec3 va[CABLE_MAX_LINKS + 1];          /* velocities relative to the air */
    dvec3 F[CABLE_MAX_LINKS];               /* external forces on the masses */
    dual alpha[CABLE_MAX_LINKS];            /* angles of attack of the links */
    dvec3 S[CABLE_MAX_LINKS + 1];           /* S_k of the derivation above */
    dual M[CABLE3D_MAX_Q][CABLE3D_MAX_Q];   /* mass matrix, lower triangle */
    double G[CABLE3D_MAX_Q][CABLE3D_MAX_Q]; /* the Cholesky factor of its value */
    double G_captured[CABLE3D_MAX_Q][CABLE3D_MAX_Q]; /* that of M+ (the capture below) */
    int factored; /* G and G_captured are those of this point already (a Jacobian's later passes) */
    dual acc[CABLE3D_MAX_Q];                /* B, then the angular accelerations M^-1 B */
    dual xdot[CABLE3D_MAX_NX];
    dual tension_link[CABLE_MAX_LINKS], deflection;
    dual omega_captured[CABLE3D_MAX_Q];     /* the impulsive capture of m_capture (cable3d.h) */
    dual impulse_link[CABLE_MAX_LINKS];
    dvec3 impulse_tow;
    dual capture_energy_loss;
} Chain3;

/* Loads the state and input with zero tangents; refuses points outside the model's domain. */
static CableStatus load_point3(Chain3 *chain, int n, const double *x, const double *u)
{
    int i;
    chain->n = n;
    for (i = 0; i < CABLE3D_NX(n); i++) {
        chain->X[i] = d_const(x[i]);
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
    }
    for (i = 0; i < CABLE3D_NU; i++) {
        chain->U[i] = d_const(u[i]);
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
    }
    if (!(x[CABLE3D_L1(n)] > 0.0)) return CABLE_BAD_INPUT;
    return CABLE_OK;
}

/* The partial derivative of link j's direction by generalised coordinate a (0: theta, 1: phi). */
static dvec3 partial3(const Chain3 *chain, int a, int j) { return a == 0 ? chain->et[j] : chain->ep[j]; }

/* Link lengths, directions, their derivatives by the angles and by time, and the lumped
 * masses (cable_lumped_masses). */
static void links3(const CableParams *p, Chain3 *chain)
{
    const int n = chain->n;
    int j;
    for (j = 0; j < n; j++) {
        dual th = chain->X[CABLE3D_THETA + j], ph = chain->X[CABLE3D_PHI(n) + j];
        dual st = d_sin(th), ct = d_cos(th), sp = d_sin(ph), cp = d_cos(ph);
        chain->L[j] = j == 0 ? chain->X[CABLE3D_L1(n)] : d_const(p->l);
        chain->e[j] = v3_make(d_mul(cp, st), d_neg(sp), d_mul(cp, ct));
        chain->et[j] = v3_make(d_mul(cp, ct), d_const(0.0), d_neg(d_mul(cp, st)));
        chain->ep[j] = v3_make(d_neg(d_mul(sp, st)), d_neg(cp), d_neg(d_mul(sp, ct)));
        chain->de[j] = v3_add(v3_mul(chain->et[j], chain->X[CABLE3D_OMEGA(n) + j]),
                              v3_mul(chain->ep[j], chain->X[CABLE3D_OMEGA_PHI(n) + j]));
    }
    cable_lumped_masses(p, n, chain->L, chain->m);
    chain->mtail[n] = d_const(0.0);
    for (j = n - 1; j >= 0; j--) chain->mtail[j] = d_add(chain->mtail[j + 1], chain->m[j]);
}

/* The velocity-product terms k_j = e_tt w^2 + 2 e_tp w v + e_pp v^2 of e''_j. */
static dvec3 velocity_products(const Chain3 *chain, int j)
{
    const int n = chain->n;
    dual w = chain->X[CABLE3D_OMEGA(n) + j], nu = chain->X[CABLE3D_OMEGA_PHI(n) + j];
    dvec3 e = chain->e[j], ep = chain->ep[j];
    dvec3 ett = v3_make(d_neg(e.x), d_const(0.0), d_neg(e.h));
    dvec3 etp = v3_make(ep.h, d_const(0.0), d_neg(ep.x));
    return v3_sub(v3_add(v3_mul(ett, d_mul(w, w)), v3_mul(etp, d_scale(d_mul(w, nu), 2.0))),
                  v3_mul(e, d_mul(nu, nu)));
}

/* Positions, velocities and accelerations (less the angular-acceleration terms) from
 * the tow point down the chain, and the velocities relative to the air. */
static void kinematics3(const Cable3dParams *p, Chain3 *chain)
{
    const int n = chain->n;
    const dual *X = chain->X, *U = chain->U;
    int j;
    chain->r[0] = v3_make(X[CABLE3D_X_A], X[CABLE3D_Y_A], X[CABLE3D_H_A]);
    chain->v[0] = v3_make(X[CABLE3D_VX_A], X[CABLE3D_VY_A], X[CABLE3D_VH_A]);
    chain->c[0] = v3_make(U[CABLE3D_AX_A], U[CABLE3D_AY_A], U[CABLE3D_AH_A]);
    for (j = 0; j < n; j++) {
        dual Ld = j == 0 ? X[CABLE3D_L1_DOT(n)] : d_const(0.0);
        dual Ldd = j == 0 ? U[CABLE3D_U_REEL] : d_const(0.0);
        dual L = chain->L[j];
        dvec3 e = chain->e[j], de = chain->de[j];
        chain->r[j + 1] = v3_sub(chain->r[j], v3_mul(e, L));
        chain->v[j + 1] = v3_sub(chain->v[j], v3_add(v3_mul(e, Ld), v3_mul(de, L)));
        chain->c[j + 1] = v3_sub(chain->c[j], v3_add(v3_add(v3_mul(e, Ldd), v3_mul(de, d_scale(Ld, 2.0))),
                                                     v3_mul(velocity_products(chain, j), L)));
    }
    for (j = 0; j <= n; j++) chain->va[j] = cable3d_air_velocity(p, chain->r[j], chain->v[j]);
}

/* L_k L_j d_a e_k . d_b e_j at row = a n + k and column col = b n + j of the arrays over q:
 * the mass matrix's entry over its tail mass. */
static dual metric3(const Chain3 *chain, int row, int col)
{
    const int n = chain->n, k = row % n, j = col % n;
    return d_mul(d_mul(chain->L[k], chain->L[j]), v3_dot(partial3(chain, row / n, k), partial3(chain, col / n, j)));
}

/* Kane's equations M q'' = B: S_k, B (into acc) and the lower triangle of M. */
static void mass_matrix3(Chain3 *chain)
{
    const int n = chain->n;
    int j, row, col;
    chain->S[n] = v3_zero();
    for (j = n - 1; j >= 0; j--)
        chain->S[j] = v3_add(chain->S[j + 1], v3_sub(v3_mul(chain->c[j + 1], chain->m[j]), chain->F[j]));
    for (row = 0; row < 2 * n; row++) {
        const int k = row % n;
        chain->acc[row] = d_mul(chain->L[k], v3_dot(partial3(chain, row / n, k), chain->S[k]));
        for (col = 0; col <= row; col++) {
            j = col % n;
            chain->M[row][col] = d_mul(chain->mtail[j > k ? j : k], metric3(chain, row, col));
        }
    }
}

/* The state derivatives, in the state layout, once q'' is known. */
static void state_derivatives3(Chain3 *chain)
{
    const int n = chain->n;
    const dual *X = chain->X, *U = chain->U;
    int j;
    chain->xdot[CABLE3D_X_A] = X[CABLE3D_VX_A];
    chain->xdot[CABLE3D_Y_A] = X[CABLE3D_VY_A];
    chain->xdot[CABLE3D_H_A] = X[CABLE3D_VH_A];
    chain->xdot[CABLE3D_VX_A] = U[CABLE3D_AX_A];
    chain->xdot[CABLE3D_VY_A] = U[CABLE3D_AY_A];
    chain->xdot[CABLE3D_VH_A] = U[CABLE3D_AH_A];
    for (j = 0; j < 2 * n; j++) {
        chain->xdot[CABLE3D_THETA + j] = X[CABLE3D_OMEGA(n) + j];
        chain->xdot[CABLE3D_OMEGA(n) + j] = chain->acc[j];
    }
    chain->xdot[CABLE3D_L1(n)] = X[CABLE3D_L1_DOT(n)];
    chain->xdot[CABLE3D_L1_DOT(n)] = U[CABLE3D_U_REEL];
}

/* Tension of every link k by Newton's law on the masses outboard of it, as
 * cable_equations.inc's: T_k = S_k - sum_i q_i mtail_max(i,k), q_i = L_i (e_t,i th''_i +
 * e_p,i ph''_i), whose component along the link is the tension. */
static void link_tensions3(Chain3 *chain)
{
    const int n = chain->n;
    dvec3 inboard = v3_zero();  /* sum_{i<k} q_i */
    dvec3 outboard = v3_zero(); /* sum_{i>=k} q_i mtail_i */
    dvec3 q[CABLE_MAX_LINKS];
    int j;
    for (j = 0; j < n; j++)
        q[j] = v3_mul(v3_add(v3_mul(chain->et[j], chain->acc[j]), v3_mul(chain->ep[j], chain->acc[n + j])),
                      chain->L[j]);
    for (j = 0; j < n; j++) outboard = v3_add(outboard, v3_mul(q[j], chain->mtail[j]));
    for (j = 0; j < n; j++) {
        dvec3 T = v3_sub(v3_sub(chain->S[j], v3_mul(inboard, chain->mtail[j])), outboard);
        chain->tension_link[j] = v3_dot(T, chain->e[j]);
        inboard = v3_add(inboard, q[j]);
        outboard = v3_sub(outboard, v3_mul(q[j], chain->mtail[j]));
    }
}

/* Largest distance of a mass from the straight line tow point -> tip. */
static void largest_deflection3(Chain3 *chain)
{
    dvec3 chord = v3_sub(chain->r[chain->n], chain->r[0]);
    dual clen = v3_norm(chord);
    int j;
    chain->deflection = d_const(0.0);
    if (!(clen.v > 0.0)) return;
    for (j = 1; j < chain->n; j++) {
        dual dist = d_div(v3_norm(v3_cross(v3_sub(chain->r[j], chain->r[0]), chord)), clen);
        if (dist.v > chain->deflection.v) chain->deflection = dist;
    }
}

/* Twice the kinetic energy of the masses at velocities v[1..n] in the frame moving at v0. */
static dual twice_kinetic3(const Chain3 *chain, const dvec3 *v, dvec3 v0)
{
    dual e = d_const(0.0);
    int j;
    for (j = 0; j < chain->n; j++) {
        dvec3 u = v3_sub(v[j + 1], v0);
        e = d_add(e, d_mul(chain->m[j], v3_dot(u, u)));
    }
    return e;
}

/* M+ = M with m_p added to every tail mass (in place), and the right side
 * m_p [L_k d_a e_k . v_tip] of the capture's rate jumps into dq. */
static void captured_mass_matrix(Chain3 *chain, double mp, dual *dq)
{
    const int n = chain->n;
    int row, col;
    for (row = 0; row < 2 * n; row++) {
        const int k = row % n;
        for (col = 0; col <= row; col++)
            chain->M[row][col] = d_add(chain->M[row][col], d_scale(metric3(chain, row, col), mp));
        dq[row] = d_scale(d_mul(chain->L[k], v3_dot(partial3(chain, row / n, k), chain->v[n])), mp);
    }
}

/* The impulsive capture of m_capture at this state (cable3d.h). M becomes M+ and
 * G_captured its factor: call after the accelerations are solved. Returns 0 if M+ is
 * singular. */
static int capture3(const CableParams *p, Chain3 *chain)
{
    const int n = chain->n;
    const double mp = p->m_capture;
    dvec3 vplus[CABLE_MAX_LINKS + 1], dv[CABLE_MAX_LINKS + 1], P;
    dual *dq = chain->omega_captured;
    dual lost;
    int j;
    captured_mass_matrix(chain, mp, dq);
    if (!cholesky3_solve(2 * n, chain->M, dq, chain->G_captured, chain->factored)) return 0;
    dv[0] = v3_zero();
    vplus[0] = chain->v[0];
    for (j = 0; j < n; j++) {
        dvec3 jump = v3_add(v3_mul(chain->et[j], dq[j]), v3_mul(chain->ep[j], dq[n + j]));
        dv[j + 1] = v3_sub(dv[j], v3_mul(jump, chain->L[j]));
        vplus[j + 1] = v3_add(chain->v[j + 1], dv[j + 1]);
    }
    P = v3_scale(vplus[n], mp);
    for (j = n - 1; j >= 0; j--) {
        P = v3_add(P, v3_mul(dv[j + 1], chain->m[j]));
        chain->impulse_link[j] = v3_dot(chain->e[j], P);
    }
    chain->impulse_tow = P;
    for (j = 0; j < 2 * n; j++) dq[j] = d_add(chain->X[CABLE3D_OMEGA(n) + j], dq[j]);
    /* in the tow point's frame the payload moves at -v0 before and v_tip+ - v0 after */
    lost = d_sub(twice_kinetic3(chain, chain->v, chain->v[0]), twice_kinetic3(chain, vplus, chain->v[0]));
    lost = d_add(lost, d_scale(d_sub(v3_dot(chain->v[0], chain->v[0]),
                                     v3_dot(v3_sub(vplus[n], chain->v[0]), v3_sub(vplus[n], chain->v[0]))),
                               mp));
    chain->capture_energy_loss = d_sub(d_scale(lost, 0.5),
                                       d_mul(chain->impulse_link[0], chain->X[CABLE3D_L1_DOT(n)]));
    return 1;
}

/* No capture: the rates held, no impulse. */
static void no_capture3(Chain3 *chain)
{
    int j;
    for (j = 0; j < 2 * chain->n; j++) chain->omega_captured[j] = chain->X[CABLE3D_OMEGA(chain->n) + j];
    for (j = 0; j < chain->n; j++) chain->impulse_link[j] = d_const(0.0);
    chain->impulse_tow = v3_zero();
    chain->capture_energy_loss = d_const(0.0);
}

/* The equations at the point and seeds loaded in chain. */
static CableStatus chain3_eval(const Cable3dParams *p, Chain3 *chain)
{
    const CableParams *c = &p->cable;
    int i;
    links3(c, chain);
    kinematics3(p, chain);
    cable3d_external_forces(c, chain->n, chain->m, chain->L, chain->e, chain->va, chain->F, chain->alpha);
    mass_matrix3(chain);
    if (!cholesky3_solve(2 * chain->n, chain->M, chain->acc, chain->G, chain->factored)) return CABLE_SINGULAR;
    state_derivatives3(chain);
    link_tensions3(chain);
    largest_deflection3(chain);
    if (!(c->m_capture > 0.0)) no_capture3(chain);
    else if (!capture3(c, chain)) return CABLE_SINGULAR;
    for (i = 0; i < CABLE3D_NX(chain->n); i++) {
        if (!isfinite(chain->xdot[i].v)) return CABLE_BAD_INPUT;
        EACH_TANGENT(t) if (!isfinite(chain->xdot[i].t[t])) return CABLE_BAD_INPUT;
    }
    return CABLE_OK;
}

/* Which part of the results chain3_store copies out: the values, or tangent `which`. */
enum { CHAIN3_VALUE = -1 };

static double part3(const dual *a, int which) { return which == CHAIN3_VALUE ? a->v : a->t[which]; }

static void chain3_store(const Chain3 *chain, int which, Cable3dOutputs *y)
{
    const int n = chain->n;
    int i, j;
    for (i = 0; i < CABLE3D_NX(n); i++) y->xdot[i] = part3(&chain->xdot[i], which);
    y->x_tip = part3(&chain->r[n].x, which);
    y->y_tip = part3(&chain->r[n].y, which);
    y->h_tip = part3(&chain->r[n].h, which);
    y->vx_tip = part3(&chain->v[n].x, which);
    y->vy_tip = part3(&chain->v[n].y, which);
    y->vh_tip = part3(&chain->v[n].h, which);
    for (j = 0; j < n; j++) {
        y->x[j] = part3(&chain->r[j + 1].x, which);
        y->y[j] = part3(&chain->r[j + 1].y, which);
        y->h[j] = part3(&chain->r[j + 1].h, which);
        y->alpha[j] = part3(&chain->alpha[j], which);
        y->tension_link[j] = part3(&chain->tension_link[j], which);
        y->omega_captured[j] = part3(&chain->omega_captured[j], which);
        y->omega_phi_captured[j] = part3(&chain->omega_captured[n + j], which);
        y->impulse_link[j] = part3(&chain->impulse_link[j], which);
    }
    y->tension = part3(&chain->tension_link[0], which);
    y->deflection_max = part3(&chain->deflection, which);
    y->impulse_winch = part3(&chain->impulse_link[0], which);
    y->impulse_tow_x = part3(&chain->impulse_tow.x, which);
    y->impulse_tow_y = part3(&chain->impulse_tow.y, which);
    y->impulse_tow_h = part3(&chain->impulse_tow.h, which);
    y->capture_energy_loss = part3(&chain->capture_energy_loss, which);
}

#ifdef CABLE3D_JACOBIAN_TANGENTS /* the pass for the includer (see cable3d.h) */

/* The equations at (x, u) with a unit seed on each of the knowns first, first + 1, ...
 * (the states, then the inputs): tangent i holds the derivatives by known first + i,
 * and is zero past the last known. `again`: chain holds a pass at this same point, whose
 * factors of the mass matrices this one reuses. */
VECTOR_CLONES static CableStatus cable3d_jacobian_pass(const Cable3dParams *p, const double *x, const double *u,
                                                     int first, int again, Chain3 *chain)
{
    const int nx = CABLE3D_NX(p->cable.n);
    int i;
    CableStatus status = load_point3(chain, p->cable.n, x, u);
    if (status != CABLE_OK) return status;
    chain->factored = again;
    for (i = 0; i < DUAL_TANGENTS; i++) {
        int known = first + i;
        if (known < nx) chain->X[known].t[i] = 1.0;
        else if (known < nx + CABLE3D_NU) chain->U[known - nx].t[i] = 1.0;
    }
    return chain3_eval(p, chain);
}

#endif /* CABLE3D_JACOBIAN_TANGENTS */
