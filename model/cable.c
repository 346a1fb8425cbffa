/* The functions of cable.h: the cable's equations (cable_equations.inc) over one tangent,
 * and the towed equilibrium by damped Newton (damped_newton.h) on them. */
#include "cable_equations.inc"
#include "damped_newton.h"

const char *cable_params_problem(const CableParams *p)
{
    int i;
    if (p->n < 1 || p->n > CABLE_MAX_LINKS)
        return "n: the number of links must be in [1, " CABLE_QUOTE(CABLE_MAX_LINKS) "]";
    if (p->wind_pulse_A != 0.0 && !(p->wind_pulse_x1 > p->wind_pulse_x0))
        return "wind_pulse_x1: must be greater than wind_pulse_x0 when wind_pulse_A is not 0";
    if (p->wind_table_n < 0 || p->wind_table_n > CABLE_WIND_TABLE_MAX)
        return "wind_table_n: must be in [0, " CABLE_QUOTE(CABLE_WIND_TABLE_MAX) "]";
    for (i = 1; i < p->wind_table_n; i++)
        if (!(p->wind_table_x[i] > p->wind_table_x[i - 1]))
            return "wind_table_x: must be strictly increasing over its first wind_table_n entries";
    return NULL;
}

CableStatus cable_eval(const CableParams *p, const double *x, const double *u,
                       const double *dx, const double *du,
                       CableOutputs *y, CableOutputs *dy)
{
    Chain chain;
    int i;
    CableStatus status = load_point(&chain, p->n, x, u);
    if (status != CABLE_OK) return status;
    chain.factored = 0;
    for (i = 0; i < CABLE_NX(chain.n); i++) chain.X[i].t[0] = dx ? dx[i] : 0.0;
    for (i = 0; i < CABLE_NU; i++) chain.U[i].t[0] = du ? du[i] : 0.0;
    status = chain_eval(p, &chain);
    if (status != CABLE_OK) return status;
    if (y) chain_store(&chain, CHAIN_VALUE, y);
    if (dy) chain_store(&chain, 0, dy);
    return CABLE_OK;
}

/* The towed equilibrium as damped_newton's problem: the angles are the unknowns and their
 * accelerations the residuals, at the parameters and the inputs u. */
typedef struct {
    const CableParams *p;
    const double *u;
} AngularProblem;

static double angular_residual(const void *model, const double *x, double *acc)
{
    const AngularProblem *a = model;
    CableOutputs y;
    int j;
    double worst = 0.0;
    if (cable_eval(a->p, x, a->u, NULL, NULL, &y, NULL) != CABLE_OK) return INFINITY;
    for (j = 0; j < a->p->n; j++) {
        acc[j] = y.xdot[CABLE_OMEGA(a->p->n) + j];
        if (fabs(acc[j]) > worst) worst = fabs(acc[j]);
    }
    return worst;
}

static int angular_derivative(const void *model, const double *x, const double *dx, double *dacc)
{
    const AngularProblem *a = model;
    CableOutputs y, dy;
    int j;
    if (cable_eval(a->p, x, a->u, dx, NULL, &y, &dy) != CABLE_OK) return 0;
    for (j = 0; j < a->p->n; j++) dacc[j] = dy.xdot[CABLE_OMEGA(a->p->n) + j];
    return 1;
}

/* The cable's tolerances on max |theta''|, rad/s^2: it steps on to round-off level and
 * has converged below accept_residual. */
static const NewtonTolerances ANGLE_TOLERANCES = {.max_steps = 60, .stop_residual = 1e-13, .accept_residual = 1e-9};

/* Damped Newton on the angles, from the angles in x. */
static CableStatus newton(const CableParams *p, double *x, const double *u, int *iterations, double *residual)
{
    const AngularProblem model = {p, u};
    const NewtonProblem problem = {angular_residual, angular_derivative, &model, CABLE_NX(p->n), CABLE_THETA, p->n};
    return cable_status_of_newton(damped_newton(&problem, &ANGLE_TOLERANCES, x, iterations, residual));
}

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
