/* Damped Newton with the exact Jacobian, for the models' equilibria: the m unknowns
 * x[first .. first + m - 1] of a state x of nx values at which the model's m residuals
 * vanish. Each step is the full Newton step, halved until max |r| decreases; the model
 * comes in as its residuals and their directional derivatives, and each caller gives
 * its own tolerances. */
#ifndef TOWCABLE_DAMPED_NEWTON_H
#define TOWCABLE_DAMPED_NEWTON_H

#include "dense_lu.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NEWTON_SMALLEST_DAMPING 1e-6 /* the smallest fraction of a Newton step tried */

typedef enum {
    NEWTON_CONVERGED = 0,
    NEWTON_NOT_CONVERGED, /* max |r| ended above the acceptance tolerance */
    NEWTON_MODEL_FAILED,  /* the model could not be evaluated at an iterate */
    NEWTON_SINGULAR,      /* the Jacobian at an iterate is singular */
    NEWTON_NO_MEMORY
} NewtonStatus;

typedef struct {
    /* The m residuals at x into r; returns max |r_i|, INFINITY where the model cannot be evaluated. */
    double (*residuals)(const void *model, const double *x, double *r);
    /* Their derivatives along dx (nx values) at x into dr; returns 0 where the model cannot be evaluated. */
    int (*derivatives)(const void *model, const double *x, const double *dx, double *dr);
    const void *model; /* what the two functions evaluate, e.g. the parameters and inputs */
    int nx, first, m;
} NewtonProblem;

typedef struct {
    int max_steps;          /* Newton steps at most */
    double stop_residual;   /* no further step once max |r| is at most this */
    double accept_residual; /* converged if max |r| ends below this */
} NewtonTolerances;

/* Solves from the unknowns in x, leaving the last accepted iterate there. On return
 * *steps is the number of steps taken and *residual max |r| at x (INFINITY where there
 * was no memory for the solve), also when it fails. */
static inline NewtonStatus damped_newton(const NewtonProblem *problem, const NewtonTolerances *tolerances,
                                         double *x, int *steps, double *residual)
{
    const int m = problem->m, nx = problem->nx, first = problem->first;
    double *jacobian = calloc((size_t)m * (size_t)m + 3 * (size_t)m + 2 * (size_t)nx, sizeof(double));
    double *r, *dr, *step, *trial, *seed;
    NewtonStatus status = NEWTON_CONVERGED; /* until something fails */
    int it = 0, i, j;
    double res;

    *steps = 0;
    *residual = INFINITY;
    if (!jacobian) return NEWTON_NO_MEMORY;
    r = jacobian + (size_t)m * (size_t)m;
    dr = r + m;
    step = dr + m;
    trial = step + m;
    seed = trial + nx; /* zero but at the unknown being differentiated by */
    res = problem->residuals(problem->model, x, r);
    if (!isfinite(res)) status = NEWTON_MODEL_FAILED;
    for (; status == NEWTON_CONVERGED && it < tolerances->max_steps && res > tolerances->stop_residual; it++) {
        double lambda = 1.0, res_trial = INFINITY;
        for (j = 0; j < m && status == NEWTON_CONVERGED; j++) {
            seed[first + j] = 1.0;
            if (!problem->derivatives(problem->model, x, seed, dr)) status = NEWTON_MODEL_FAILED;
            seed[first + j] = 0.0;
            for (i = 0; i < m; i++) jacobian[i * m + j] = dr[i];
        }
        if (status != NEWTON_CONVERGED) break;
        for (i = 0; i < m; i++) step[i] = -r[i];
        if (!dense_lu_solve(m, m, jacobian, step)) {
            status = NEWTON_SINGULAR;
            break;
        }
        for (; lambda > NEWTON_SMALLEST_DAMPING; lambda *= 0.5) {
            memcpy(trial, x, sizeof(double) * nx);
            for (j = 0; j < m; j++) trial[first + j] += lambda * step[j];
            res_trial = problem->residuals(problem->model, trial, r);
            if (res_trial < res) break;
        }
        if (!(res_trial < res)) break; /* no further decrease: at round-off level */
        memcpy(x, trial, sizeof(double) * nx);
        res = res_trial;
    }
    free(jacobian);
    *steps = it;
    *residual = res;
    if (status != NEWTON_CONVERGED) return status;
    return res < tolerances->accept_residual ? NEWTON_CONVERGED : NEWTON_NOT_CONVERGED;
}

#endif
