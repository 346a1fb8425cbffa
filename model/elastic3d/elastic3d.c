/* Equations of motion of the cable on elastic links in three dimensions (elastic3d.h),
 * over dual numbers so that one pass gives the model and its exact directional
 * derivatives.
 *
 * With the tow point r_0 and the masses r_1..r_n, link j joins r_(j-1) (upper) to r_j
 * (lower): length s_j = |r_(j-1) - r_j|, unit vector e_j = (r_(j-1) - r_j) / s_j, stretch
 * d_j = s_j - L_j and its rate d'_j = e_j . (v_(j-1) - v_j) - L'_j. Its tension is the
 * Kelvin-Voigt force k_j d_j + c_j d'_j, k_j = EA / L_j, c_j = 2 zeta sqrt(k_j m_j),
 * rounded to tension only (elastic_laws.h). Newton's law on each mass:
 *   m_j a_j = F_j + T_j e_j - T_(j+1) e_(j+1),
 * with the lumped masses and external loads F of the rigid 3-D model (cable3d_loads.h),
 * on the links' stretched lengths. In the x-h plane, with no cross-track wind, these are
 * the planar elastic model's equations term by term. */
#include "elastic3d.h"
#include "dual.h"
#include "dvec3.h"
#include "cable3d_loads.h"
#include "damped_newton.h"
#include "elastic_laws.h"

#include <math.h>

static Shear shear_of(const Elastic3dParams *p)
{
    return (Shear){p->shear_law, p->shear_u_ref, p->shear_h_ref, p->shear_alpha, p->shear_z0};
}

const char *elastic3d_params_problem(const Elastic3dParams *p)
{
    const char *problem = cable3d_params_problem(&p->cable3d);
    if (!problem) problem = field_abscissae_problem(p->field.n, p->field.x);
    return problem ? problem : shear_problem(shear_of(p));
}

/* The working values of one evaluation; r, v, va have index 0 for the tow point. */
typedef struct {
    int n;
    dual X[ELASTIC3D_MAX_NX], U[ELASTIC3D_NU];
    dual L[CABLE_MAX_LINKS], Ldot[CABLE_MAX_LINKS]; /* unstretched lengths and their rates */
    dual s[CABLE_MAX_LINKS];                        /* stretched lengths */
    dvec3 e[CABLE_MAX_LINKS];                       /* lower end -> upper end */
    dvec3 r[CABLE_MAX_LINKS + 1], v[CABLE_MAX_LINKS + 1], va[CABLE_MAX_LINKS + 1];
    dual m[CABLE_MAX_LINKS], T[CABLE_MAX_LINKS], stretch[CABLE_MAX_LINKS];
    dvec3 F[CABLE_MAX_LINKS];
    dual alpha[CABLE_MAX_LINKS];
    dual xdot[ELASTIC3D_MAX_NX];
    dual energy, power_external, power_damping;
} Net3;

static CableStatus load_point(Net3 *net, int n, const double *x, const double *u, const double *dx,
                              const double *du)
{
    int i;
    net->n = n;
    for (i = 0; i < ELASTIC3D_NX(n); i++) {
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
        net->X[i] = d_const(x[i]);
        net->X[i].t[0] = dx ? dx[i] : 0.0;
    }
    for (i = 0; i < ELASTIC3D_NU; i++) {
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
        net->U[i] = d_const(u[i]);
        net->U[i].t[0] = du ? du[i] : 0.0;
    }
    return x[ELASTIC3D_L1(n)] > 0.0 ? CABLE_OK : CABLE_BAD_INPUT;
}

/* The wind at r: the rigid model's, the field's and the shear's. */
static dvec3 air_velocity(const Elastic3dParams *p, dvec3 r, dvec3 v)
{
    const WindField3 *f = &p->field;
    dvec3 field = v3_make(d_add(field_column(f->n, f->x, f->u, r.x), shear_at(shear_of(p), r.h)),
                          field_column(f->n, f->x, f->v, r.x), field_column(f->n, f->x, f->w, r.x));
    return v3_sub(cable3d_air_velocity(&p->cable3d, r, v), field);
}

/* Positions, velocities, the links' geometry and unstretched lengths, the masses. */
static CableStatus geometry(const Elastic3dParams *p, Net3 *net)
{
    const int n = net->n;
    const dual *X = net->X;
    int j;
    net->r[0] = v3_make(X[ELASTIC3D_X_A], X[ELASTIC3D_Y_A], X[ELASTIC3D_H_A]);
    net->v[0] = v3_make(X[ELASTIC3D_VX_A], X[ELASTIC3D_VY_A], X[ELASTIC3D_VH_A]);
    for (j = 0; j < n; j++) {
        net->r[j + 1] = v3_make(X[ELASTIC3D_X + j], X[ELASTIC3D_Y(n) + j], X[ELASTIC3D_H(n) + j]);
        net->v[j + 1] = v3_make(X[ELASTIC3D_VX(n) + j], X[ELASTIC3D_VY(n) + j], X[ELASTIC3D_VH(n) + j]);
        net->L[j] = j == 0 ? X[ELASTIC3D_L1(n)] : d_const(p->cable3d.cable.l);
        net->Ldot[j] = j == 0 ? X[ELASTIC3D_L1_DOT(n)] : d_const(0.0);
    }
    for (j = 0; j < n; j++) {
        dvec3 chord = v3_sub(net->r[j], net->r[j + 1]);
        net->s[j] = v3_norm(chord);
        if (!(net->s[j].v > 0.0)) return CABLE_SINGULAR; /* both ends of a link at one point */
        net->e[j] = v3_mul(chord, d_div(d_const(1.0), net->s[j]));
    }
    for (j = 0; j <= n; j++) net->va[j] = air_velocity(p, net->r[j], net->v[j]);
    cable_lumped_masses(&p->cable3d.cable, n, net->L, net->m);
    return CABLE_OK;
}

/* Each link's tension, and the energy it stores and dissipates. */
static void tensions(const Elastic3dParams *p, Net3 *net)
{
    int j;
    net->energy = d_const(0.0);
    net->power_damping = d_const(0.0);
    for (j = 0; j < net->n; j++) {
        dual stiffness = d_div(d_const(p->EA), net->L[j]);
        dual damping = d_scale(d_sqrt(d_mul(stiffness, net->m[j])), 2.0 * p->damping_ratio);
        dual rate = d_sub(v3_dot(net->e[j], v3_sub(net->v[j], net->v[j + 1])), net->Ldot[j]);
        dual spring;
        net->stretch[j] = d_sub(net->s[j], net->L[j]);
        spring = d_mul(stiffness, net->stretch[j]);
        net->T[j] = tension_only(d_add(spring, d_mul(damping, rate)));
        net->energy = d_add(net->energy, spring_energy(spring, stiffness));
        net->power_damping = d_add(net->power_damping, d_mul(d_sub(net->T[j], tension_only(spring)), rate));
    }
}

/* The accelerations by Newton's law, the energy of the masses and the external power. */
static void motion(const Elastic3dParams *p, Net3 *net)
{
    const int n = net->n;
    const double g = p->cable3d.cable.g;
    const dual *X = net->X, *U = net->U;
    int j;
    cable3d_external_forces(&p->cable3d.cable, n, net->m, net->s, net->e, net->va, net->F, net->alpha);
    net->power_external = d_mul(net->T[0], v3_dot(net->e[0], net->v[0]));
    for (j = 0; j < n; j++) {
        dvec3 gravity = v3_make(d_const(0.0), d_const(0.0), d_scale(net->m[j], -g));
        dvec3 f = v3_add(net->F[j], v3_mul(net->e[j], net->T[j]));
        dvec3 a;
        if (j + 1 < n) f = v3_sub(f, v3_mul(net->e[j + 1], net->T[j + 1]));
        a = v3_mul(f, d_div(d_const(1.0), net->m[j]));
        net->xdot[ELASTIC3D_X + j] = net->v[j + 1].x;
        net->xdot[ELASTIC3D_Y(n) + j] = net->v[j + 1].y;
        net->xdot[ELASTIC3D_H(n) + j] = net->v[j + 1].h;
        net->xdot[ELASTIC3D_VX(n) + j] = a.x;
        net->xdot[ELASTIC3D_VY(n) + j] = a.y;
        net->xdot[ELASTIC3D_VH(n) + j] = a.h;
        net->power_external = d_add(net->power_external, v3_dot(v3_sub(net->F[j], gravity), net->v[j + 1]));
        net->energy = d_add(net->energy, d_mul(net->m[j], d_add(d_scale(v3_dot(net->v[j + 1], net->v[j + 1]), 0.5),
                                                           d_scale(net->r[j + 1].h, g))));
    }
    net->xdot[ELASTIC3D_X_A] = X[ELASTIC3D_VX_A];
    net->xdot[ELASTIC3D_Y_A] = X[ELASTIC3D_VY_A];
    net->xdot[ELASTIC3D_H_A] = X[ELASTIC3D_VH_A];
    net->xdot[ELASTIC3D_VX_A] = U[ELASTIC3D_AX_A];
    net->xdot[ELASTIC3D_VY_A] = U[ELASTIC3D_AY_A];
    net->xdot[ELASTIC3D_VH_A] = U[ELASTIC3D_AH_A];
    net->xdot[ELASTIC3D_L1(n)] = X[ELASTIC3D_L1_DOT(n)];
    net->xdot[ELASTIC3D_L1_DOT(n)] = U[ELASTIC3D_U_REEL];
}

static double part(dual a, int tangent) { return tangent ? a.t[0] : a.v; }

static void store(const Net3 *net, int tangent, Elastic3dOutputs *y)
{
    const int n = net->n;
    int i;
    for (i = 0; i < ELASTIC3D_NX(n); i++) y->xdot[i] = part(net->xdot[i], tangent);
    y->x_tip = part(net->r[n].x, tangent);
    y->y_tip = part(net->r[n].y, tangent);
    y->h_tip = part(net->r[n].h, tangent);
    y->vx_tip = part(net->v[n].x, tangent);
    y->vy_tip = part(net->v[n].y, tangent);
    y->vh_tip = part(net->v[n].h, tangent);
    y->m_tip = part(net->m[n - 1], tangent);
    y->tension = part(net->T[0], tangent);
    for (i = 0; i < n; i++) {
        y->tension_link[i] = part(net->T[i], tangent);
        y->stretch[i] = part(net->stretch[i], tangent);
    }
    y->wind_u_a = part(d_sub(net->v[0].x, net->va[0].x), tangent);
    y->wind_v_a = part(d_sub(net->v[0].y, net->va[0].y), tangent);
    y->wind_w_a = part(d_sub(net->v[0].h, net->va[0].h), tangent);
    y->energy = part(net->energy, tangent);
    y->power_external = part(net->power_external, tangent);
    y->power_damping = part(net->power_damping, tangent);
}

CableStatus elastic3d_eval(const Elastic3dParams *p, const double *x, const double *u, const double *dx,
                           const double *du, Elastic3dOutputs *y, Elastic3dOutputs *dy)
{
    static _Thread_local Net3 net; /* tens of kB at CABLE_MAX_LINKS: off a worker thread's small stack */
    int i;
    CableStatus status = load_point(&net, p->cable3d.cable.n, x, u, dx, du);
    if (status == CABLE_OK) status = geometry(p, &net);
    if (status != CABLE_OK) return status;
    tensions(p, &net);
    motion(p, &net);
    for (i = 0; i < ELASTIC3D_NX(net.n); i++)
        if (!isfinite(net.xdot[i].v) || !isfinite(net.xdot[i].t[0])) return CABLE_BAD_INPUT;
    if (y) store(&net, 0, y);
    if (dy) store(&net, 1, dy);
    return CABLE_OK;
}

/* The towed equilibrium as damped_newton's problem: the unknowns are the positions x, y, h
 * of the masses (states 6 .. 6 + 3n - 1) and the residuals their accelerations, at the
 * parameters and the inputs u. */
typedef struct {
    const Elastic3dParams *p;
    const double *u;
} PositionProblem;

static double acceleration_residual(const void *model, const double *x, double *acc)
{
    const PositionProblem *a = model;
    const int n = a->p->cable3d.cable.n;
    Elastic3dOutputs y;
    double worst = 0.0;
    int i;
    if (elastic3d_eval(a->p, x, a->u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (i = 0; i < 3 * n; i++) {
        acc[i] = y.xdot[ELASTIC3D_VX(n) + i];
        if (fabs(acc[i]) > worst) worst = fabs(acc[i]);
    }
    return worst;
}

static int acceleration_derivative(const void *model, const double *x, const double *dx, double *dacc)
{
    const PositionProblem *a = model;
    const int n = a->p->cable3d.cable.n;
    Elastic3dOutputs y, dy;
    int i;
    if (elastic3d_eval(a->p, x, a->u, dx, NULL, &y, &dy) != CABLE_OK) return 0;
    for (i = 0; i < 3 * n; i++) dacc[i] = dy.xdot[ELASTIC3D_VX(n) + i];
    return 1;
}

/* The tolerances on max |a|, m/s^2, as the planar elastic model's: it steps on to
 * round-off level and has converged below accept_residual. */
static const NewtonTolerances POSITION_TOLERANCES = {.max_steps = 100, .stop_residual = 1e-10,
                                                     .accept_residual = 1e-6};

/* The rigid 3-D equilibrium as the first guess: each link's angles (cable3d.h) from the
 * positions in x, solved by the rigid model for the unstretched lengths, its masses
 * placed back into x. A shear enters the rigid model's uniform wind as its wind halfway
 * down the cable, as in the planar elastic model. */
static CableStatus rigid_guess(const Elastic3dParams *p, double *x, const double *u)
{
    const int n = p->cable3d.cable.n;
    double rigid[CABLE3D_MAX_NX] = {0};
    double up[3] = {x[ELASTIC3D_X_A], x[ELASTIC3D_Y_A], x[ELASTIC3D_H_A]};
    const double mid_h = 0.5 * (x[ELASTIC3D_H_A] + x[ELASTIC3D_H(n) + n - 1]);
    Cable3dParams cable = p->cable3d;
    CableStatus status;
    int j, it;
    double res;
    cable.cable.wind_speed += shear_at(shear_of(p), d_const(mid_h)).v;
    for (j = 0; j < 6; j++) rigid[j] = x[j];
    for (j = 0; j < n; j++) {
        double e[3] = {up[0] - x[ELASTIC3D_X + j], up[1] - x[ELASTIC3D_Y(n) + j], up[2] - x[ELASTIC3D_H(n) + j]};
        rigid[CABLE3D_THETA + j] = atan2(e[0], e[2]);
        rigid[CABLE3D_PHI(n) + j] = atan2(-e[1], hypot(e[0], e[2]));
        up[0] = x[ELASTIC3D_X + j];
        up[1] = x[ELASTIC3D_Y(n) + j];
        up[2] = x[ELASTIC3D_H(n) + j];
    }
    rigid[CABLE3D_L1(n)] = x[ELASTIC3D_L1(n)];
    rigid[CABLE3D_L1_DOT(n)] = x[ELASTIC3D_L1_DOT(n)];
    status = cable3d_equilibrium(&cable, rigid, u, &it, &res);
    if (status != CABLE_OK) return status;
    up[0] = x[ELASTIC3D_X_A];
    up[1] = x[ELASTIC3D_Y_A];
    up[2] = x[ELASTIC3D_H_A];
    for (j = 0; j < n; j++) {
        const double L = j == 0 ? x[ELASTIC3D_L1(n)] : p->cable3d.cable.l;
        const double theta = rigid[CABLE3D_THETA + j], phi = rigid[CABLE3D_PHI(n) + j];
        up[0] -= L * cos(phi) * sin(theta);
        up[1] += L * sin(phi);
        up[2] -= L * cos(phi) * cos(theta);
        x[ELASTIC3D_X + j] = up[0];
        x[ELASTIC3D_Y(n) + j] = up[1];
        x[ELASTIC3D_H(n) + j] = up[2];
    }
    return CABLE_OK;
}

CableStatus elastic3d_equilibrium(const Elastic3dParams *p, double *x, const double *u, int *iterations,
                                  double *residual)
{
    const int n = p->cable3d.cable.n;
    const PositionProblem model = {p, u};
    const NewtonProblem problem = {acceleration_residual, acceleration_derivative, &model, ELASTIC3D_NX(n),
                                   ELASTIC3D_X, 3 * n};
    CableStatus status;
    int j;
    for (j = 0; j < n; j++) {
        x[ELASTIC3D_VX(n) + j] = x[ELASTIC3D_VX_A];
        x[ELASTIC3D_VY(n) + j] = x[ELASTIC3D_VY_A];
        x[ELASTIC3D_VH(n) + j] = x[ELASTIC3D_VH_A];
    }
    status = rigid_guess(p, x, u);
    if (status != CABLE_OK) {
        double acc[3 * CABLE_MAX_LINKS];
        *iterations = 0;
        *residual = acceleration_residual(&model, x, acc);
        return status;
    }
    return cable_status_of_newton(damped_newton(&problem, &POSITION_TOLERANCES, x, iterations, residual));
}
