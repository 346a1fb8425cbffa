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
#include "damped_newton.h"
#include "elastic_laws.h"

#include <math.h>

static Shear shear_of(const ElasticParams *p)
{
    return (Shear){p->shear_law, p->shear_u_ref, p->shear_h_ref, p->shear_alpha, p->shear_z0};
}

/* The field's wind at x, linear between its points, zero beyond them. */
static dvec field_at(const WindField *f, dual x)
{
    return v_make(field_column(f->n, f->x, f->u, x), field_column(f->n, f->x, f->w, x));
}

const char *elastic_field_problem(const WindField *f) { return field_abscissae_problem(f->n, f->x); }

const char *elastic_shear_problem(const ElasticParams *p) { return shear_problem(shear_of(p)); }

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

static CableStatus load_point(Net *net, int n, const double *x, const double *u, const double *dx, const double *du)
{
    int i;
    net->n = n;
    for (i = 0; i < ELASTIC_NX(n); i++) {
        if (!isfinite(x[i])) return CABLE_BAD_INPUT;
        net->X[i] = d_const(x[i]);
        net->X[i].t[0] = dx ? dx[i] : 0.0;
    }
    for (i = 0; i < ELASTIC_NU; i++) {
        if (!isfinite(u[i])) return CABLE_BAD_INPUT;
        net->U[i] = d_const(u[i]);
        net->U[i].t[0] = du ? du[i] : 0.0;
    }
    return x[ELASTIC_L1(n)] > 0.0 ? CABLE_OK : CABLE_BAD_INPUT;
}

/* Positions, velocities, the links' geometry and unstretched lengths, the masses. */
static CableStatus geometry(const ElasticParams *p, Net *net)
{
    const int n = net->n;
    const dual *X = net->X;
    int j;
    net->r[0] = v_make(X[ELASTIC_X_A], X[ELASTIC_H_A]);
    net->v[0] = v_make(X[ELASTIC_VX_A], X[ELASTIC_VH_A]);
    for (j = 0; j < n; j++) {
        net->r[j + 1] = v_make(X[ELASTIC_X + j], X[ELASTIC_H(n) + j]);
        net->v[j + 1] = v_make(X[ELASTIC_VX(n) + j], X[ELASTIC_VH(n) + j]);
        net->L[j] = j == 0 ? X[ELASTIC_L1(n)] : d_const(p->cable.l);
        net->Ldot[j] = j == 0 ? X[ELASTIC_L1_DOT(n)] : d_const(0.0);
    }
    for (j = 0; j < n; j++) {
        dvec chord = v_sub(net->r[j], net->r[j + 1]);
        net->s[j] = v_norm(chord);
        if (!(net->s[j].v > 0.0)) return CABLE_SINGULAR; /* both ends of a link at one point */
        net->e[j] = v_mul(chord, d_div(d_const(1.0), net->s[j]));
    }
    for (j = 0; j <= n; j++) {
        dvec wind = field_at(&p->field, net->r[j].x);
        wind.x = d_add(wind.x, shear_at(shear_of(p), net->r[j].h));
        net->va[j] = v_sub(cable_air_velocity(&p->cable, net->r[j], net->v[j]), wind);
    }
    cable_lumped_masses(&p->cable, n, net->L, net->m);
    return CABLE_OK;
}

/* Each link's tension, and the energy it stores and dissipates. */
static void tensions(const ElasticParams *p, Net *net)
{
    int j;
    net->energy = d_const(0.0);
    net->power_damping = d_const(0.0);
    for (j = 0; j < net->n; j++) {
        dual stiffness = d_div(d_const(p->EA), net->L[j]);
        dual damping = d_scale(d_sqrt(d_mul(stiffness, net->m[j])), 2.0 * p->damping_ratio);
        dual rate = d_sub(v_dot(net->e[j], v_sub(net->v[j], net->v[j + 1])), net->Ldot[j]);
        dual spring, spring_only;
        net->stretch[j] = d_sub(net->s[j], net->L[j]);
        spring = d_mul(stiffness, net->stretch[j]);
        net->T[j] = tension_only(d_add(spring, d_mul(damping, rate)));
        spring_only = tension_only(spring);
        net->energy = d_add(net->energy, spring_energy(spring, stiffness));
        net->power_damping = d_add(net->power_damping, d_mul(d_sub(net->T[j], spring_only), rate));
    }
}

/* The accelerations by Newton's law, the energy of the masses and the external power. */
static void motion(const ElasticParams *p, Net *net)
{
    const int n = net->n;
    const dual *X = net->X, *U = net->U;
    int j;
    cable_external_forces(&p->cable, n, net->m, net->s, net->e, net->va, net->F, net->alpha);
    net->power_external = d_mul(net->T[0], v_dot(net->e[0], net->v[0]));
    for (j = 0; j < n; j++) {
        dvec gravity = v_make(d_const(0.0), d_scale(net->m[j], -p->cable.g));
        dvec f = v_add(net->F[j], v_mul(net->e[j], net->T[j]));
        dvec a;
        if (j + 1 < n) f = v_sub(f, v_mul(net->e[j + 1], net->T[j + 1]));
        a = v_mul(f, d_div(d_const(1.0), net->m[j]));
        net->xdot[ELASTIC_X + j] = net->v[j + 1].x;
        net->xdot[ELASTIC_H(n) + j] = net->v[j + 1].h;
        net->xdot[ELASTIC_VX(n) + j] = a.x;
        net->xdot[ELASTIC_VH(n) + j] = a.h;
        net->power_external = d_add(net->power_external, v_dot(v_sub(net->F[j], gravity), net->v[j + 1]));
        net->energy = d_add(net->energy, d_mul(net->m[j], d_add(d_scale(v_dot(net->v[j + 1], net->v[j + 1]), 0.5),
                                                           d_scale(net->r[j + 1].h, p->cable.g))));
    }
    net->xdot[ELASTIC_X_A] = X[ELASTIC_VX_A];
    net->xdot[ELASTIC_H_A] = X[ELASTIC_VH_A];
    net->xdot[ELASTIC_VX_A] = U[ELASTIC_AX_A];
    net->xdot[ELASTIC_VH_A] = U[ELASTIC_AH_A];
    net->xdot[ELASTIC_L1(n)] = X[ELASTIC_L1_DOT(n)];
    net->xdot[ELASTIC_L1_DOT(n)] = U[ELASTIC_U_REEL];
}

static double part(dual a, int tangent) { return tangent ? a.t[0] : a.v; }

static void store(const Net *net, int tangent, ElasticOutputs *y)
{
    const int n = net->n;
    int i;
    for (i = 0; i < ELASTIC_NX(n); i++) y->xdot[i] = part(net->xdot[i], tangent);
    y->x_tip = part(net->r[n].x, tangent);
    y->h_tip = part(net->r[n].h, tangent);
    y->vx_tip = part(net->v[n].x, tangent);
    y->vh_tip = part(net->v[n].h, tangent);
    y->m_tip = part(net->m[n - 1], tangent);
    y->tension = part(net->T[0], tangent);
    for (i = 0; i < n; i++) {
        y->tension_link[i] = part(net->T[i], tangent);
        y->stretch[i] = part(net->stretch[i], tangent);
    }
    y->wind_u_a = part(d_sub(net->v[0].x, net->va[0].x), tangent);
    y->wind_w_a = part(d_sub(net->v[0].h, net->va[0].h), tangent);
    y->energy = part(net->energy, tangent);
    y->power_external = part(net->power_external, tangent);
    y->power_damping = part(net->power_damping, tangent);
}

CableStatus elastic_eval(const ElasticParams *p, const double *x, const double *u, const double *dx,
                         const double *du, ElasticOutputs *y, ElasticOutputs *dy)
{
    Net net;
    int i;
    CableStatus status = load_point(&net, p->cable.n, x, u, dx, du);
    if (status == CABLE_OK) status = geometry(p, &net);
    if (status != CABLE_OK) return status;
    tensions(p, &net);
    motion(p, &net);
    for (i = 0; i < ELASTIC_NX(net.n); i++)
        if (!isfinite(net.xdot[i].v) || !isfinite(net.xdot[i].t[0])) return CABLE_BAD_INPUT;
    if (y) store(&net, 0, y);
    if (dy) store(&net, 1, dy);
    return CABLE_OK;
}

/* The towed equilibrium as damped_newton's problem: the unknowns are the positions x[1..n],
 * h[1..n] (states 4 .. 4 + 2n - 1) and the residuals their accelerations, at the
 * parameters and the inputs u. */
typedef struct {
    const ElasticParams *p;
    const double *u;
} PositionProblem;

static double acceleration_residual(const void *model, const double *x, double *acc)
{
    const PositionProblem *a = model;
    const int n = a->p->cable.n;
    ElasticOutputs y;
    double worst = 0.0;
    int i;
    if (elastic_eval(a->p, x, a->u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (i = 0; i < 2 * n; i++) {
        acc[i] = y.xdot[ELASTIC_VX(n) + i];
        if (fabs(acc[i]) > worst) worst = fabs(acc[i]);
    }
    return worst;
}

static int acceleration_derivative(const void *model, const double *x, const double *dx, double *dacc)
{
    const PositionProblem *a = model;
    const int n = a->p->cable.n;
    ElasticOutputs y, dy;
    int i;
    if (elastic_eval(a->p, x, a->u, dx, NULL, &y, &dy) != CABLE_OK) return 0;
    for (i = 0; i < 2 * n; i++) dacc[i] = dy.xdot[ELASTIC_VX(n) + i];
    return 1;
}

/* The elastic model's tolerances on max |a|, m/s^2: it steps on to round-off level and has
 * converged below accept_residual. */
static const NewtonTolerances POSITION_TOLERANCES = {.max_steps = 100, .stop_residual = 1e-10,
                                                     .accept_residual = 1e-6};

/* The rigid-link equilibrium as the first guess: the links' angles from the positions in
 * x, solved by the rigid model (cable.h) for the unstretched lengths, its masses placed
 * back into x. The elastic equilibrium is near it (stretched by tension / stiffness). The
 * rigid model's wind is uniform: a shear's enters it as its wind halfway down the cable. */
static CableStatus rigid_guess(const ElasticParams *p, double *x, const double *u)
{
    const int n = p->cable.n;
    double rigid[CABLE_MAX_NX] = {0}, up_x = x[ELASTIC_X_A], up_h = x[ELASTIC_H_A];
    int j, it;
    double res;
    CableStatus status;
    CableParams cable = p->cable;
    cable.wind_speed += shear_at(shear_of(p), d_const(0.5 * (x[ELASTIC_H_A] + x[ELASTIC_H(n) + n - 1]))).v;
    for (j = 0; j < 4; j++) rigid[j] = x[j];
    for (j = 0; j < n; j++) {
        rigid[CABLE_THETA + j] = atan2(up_x - x[ELASTIC_X + j], up_h - x[ELASTIC_H(n) + j]);
        up_x = x[ELASTIC_X + j];
        up_h = x[ELASTIC_H(n) + j];
    }
    rigid[CABLE_L1(n)] = x[ELASTIC_L1(n)];
    rigid[CABLE_L1_DOT(n)] = x[ELASTIC_L1_DOT(n)];
    status = cable_equilibrium(&cable, rigid, u, &it, &res);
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
    const int n = p->cable.n;
    const PositionProblem model = {p, u};
    const NewtonProblem problem = {acceleration_residual, acceleration_derivative, &model, ELASTIC_NX(n), ELASTIC_X,
                                   2 * n};
    CableStatus status;
    int j;
    for (j = 0; j < n; j++) {
        x[ELASTIC_VX(n) + j] = x[ELASTIC_VX_A];
        x[ELASTIC_VH(n) + j] = x[ELASTIC_VH_A];
    }
    status = rigid_guess(p, x, u);
    if (status != CABLE_OK) {
        double acc[2 * CABLE_MAX_LINKS];
        *iterations = 0;
        *residual = acceleration_residual(&model, x, acc);
        return status;
    }
    return cable_status_of_newton(damped_newton(&problem, &POSITION_TOLERANCES, x, iterations, residual));
}
