/* The functions of cable3d.h: the three-dimensional cable's equations
 * (cable3d_equations.inc) over one tangent, and the towed equilibrium by damped Newton
 * (damped_newton.h) on them. */
#include "cable3d_equations.inc"
#include "damped_newton.h"

const char *cable3d_params_problem(const Cable3dParams *p)
{
    int i;
    const char *problem = cable_params_problem(&p->cable);
    if (problem) return problem;
    if (!isfinite(p->wind_cross)) return "wind_cross: must be finite";
    if (!isfinite(p->wind_vertical)) return "wind_vertical: must be finite";
    for (i = 0; i < p->cable.wind_table_n; i++) {
        if (!isfinite(p->wind_table_cross[i]))
            return "wind_table_cross: must be finite over its first wind_table_n entries";
        if (!isfinite(p->wind_table_vertical[i]))
            return "wind_table_vertical: must be finite over its first wind_table_n entries";
    }
    return NULL;
}

CableStatus cable3d_eval(const Cable3dParams *p, const double *x, const double *u,
                         const double *dx, const double *du,
                         Cable3dOutputs *y, Cable3dOutputs *dy)
{
    /* ~0.6 MB at CABLE_MAX_LINKS = 64: one per thread rather than on the stack, which an
     * FMU's importer may give a small one (co-simulation masters run FMUs on threads) */
    static _Thread_local Chain3 chain;
    int i;
    CableStatus status = load_point3(&chain, p->cable.n, x, u);
    if (status != CABLE_OK) return status;
    chain.factored = 0;
    for (i = 0; i < CABLE3D_NX(chain.n); i++) chain.X[i].t[0] = dx ? dx[i] : 0.0;
    for (i = 0; i < CABLE3D_NU; i++) chain.U[i].t[0] = du ? du[i] : 0.0;
    status = chain3_eval(p, &chain);
    if (status != CABLE_OK) return status;
    if (y) chain3_store(&chain, CHAIN3_VALUE, y);
    if (dy) chain3_store(&chain, 0, dy);
    return CABLE_OK;
}

/* The towed equilibrium as damped_newton's problem: theta and phi (contiguous in the
 * state) are the unknowns and their accelerations the residuals, at the parameters and
 * the inputs u. */
typedef struct {
    const Cable3dParams *p;
    const double *u;
} AngularProblem3;

static double angular_residual3(const void *model, const double *x, double *acc)
{
    const AngularProblem3 *a = model;
    const int n = a->p->cable.n;
    Cable3dOutputs y;
    int j;
    double worst = 0.0;
    if (cable3d_eval(a->p, x, a->u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (j = 0; j < 2 * n; j++) {
        acc[j] = y.xdot[CABLE3D_OMEGA(n) + j];
        if (fabs(acc[j]) > worst) worst = fabs(acc[j]);
    }
    return worst;
}

static int angular_derivative3(const void *model, const double *x, const double *dx, double *dacc)
{
    const AngularProblem3 *a = model;
    const int n = a->p->cable.n;
    Cable3dOutputs y, dy;
    int j;
    if (cable3d_eval(a->p, x, a->u, dx, NULL, &y, &dy) != CABLE_OK) return 0;
    for (j = 0; j < 2 * n; j++) dacc[j] = dy.xdot[CABLE3D_OMEGA(n) + j];
    return 1;
}

/* The tolerances on max |q''|, rad/s^2, as the planar model's. */
static const NewtonTolerances ANGLE_TOLERANCES3 = {.max_steps = 60, .stop_residual = 1e-13, .accept_residual = 1e-9};

/* Damped Newton on the angles, from the angles in x. */
static CableStatus newton3(const Cable3dParams *p, double *x, const double *u, int *iterations, double *residual)
{
    const AngularProblem3 model = {p, u};
    const NewtonProblem problem = {angular_residual3, angular_derivative3, &model,
                                   CABLE3D_NX(p->cable.n), CABLE3D_THETA, 2 * p->cable.n};
    return cable_status_of_newton(damped_newton(&problem, &ANGLE_TOLERANCES3, x, iterations, residual));
}

CableStatus cable3d_equilibrium(const Cable3dParams *p, double *x, const double *u,
                                int *iterations, double *residual)
{
    const int n = p->cable.n;
    /* First guesses after the angles given, as cable_equilibrium's: in the vertical plane,
     * hanging, then ever more trailing. */
    static const double guesses[] = {0.0, 0.5, 1.0, 1.3};
    double given[CABLE3D_MAX_Q];
    int attempt, total = 0, j;
    CableStatus status = CABLE_NO_CONVERGENCE;
    double res = INFINITY;

    for (j = 0; j < 2 * n; j++) given[j] = x[CABLE3D_THETA + j];
    for (attempt = 0; attempt <= (int)(sizeof guesses / sizeof guesses[0]); attempt++) {
        int it;
        for (j = 0; j < n; j++) {
            x[CABLE3D_THETA + j] = attempt == 0 ? given[j] : guesses[attempt - 1];
            x[CABLE3D_PHI(n) + j] = attempt == 0 ? given[n + j] : 0.0;
        }
        status = newton3(p, x, u, &it, &res);
        total += it;
        if (status == CABLE_OK) break;
    }
    if (status != CABLE_OK)
        for (j = 0; j < 2 * n; j++) x[CABLE3D_THETA + j] = given[j];
    if (iterations) *iterations = total;
    if (residual) *residual = res;
    return status;
}
