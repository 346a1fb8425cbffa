/* The Dormand-Prince 5(4) Runge-Kutta pair: one trial step with its error estimate,
 * the step-size rule, and the cubic Hermite interpolant over an accepted step. Generic
 * (a right-hand side behind a function pointer), so that the compiled integrator
 * (integrate.c) and the FMUs' embedded Co-Simulation solver step alike. */
#ifndef DOPRI5_H
#define DOPRI5_H

#include <math.h>

/* f(t, x) into dx; 0 when it could be evaluated, else a nonzero status of the caller's. */
typedef int (*Dopri5Rhs)(void *context, double t, const double *x, double *dx);

/* Scratch of a system of nx states: the seven stages, the trial state and its error. */
typedef struct {
    int nx;
    double *k[7];
    double *xs;
    double *err;
} Dopri5Work;

static const double DOPRI5_C[7] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
static const double DOPRI5_A[7][6] = {
    {0},
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
/* The error weights: 5th-order less 4th-order. */
static const double DOPRI5_E[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                                   -1.0 / 40};

/* Weighted RMS norm of the error estimate, Hairer's way: scale atol[i] + rtol max(|x|, |xn|). */
static inline double dopri5_error_norm(int nx, const double *err, const double *x, const double *xn, double rtol,
                                       const double *atol)
{
    double s = 0.0;
    int i;
    for (i = 0; i < nx; i++) {
        double scale = atol[i] + rtol * fmax(fabs(x[i]), fabs(xn[i]));
        s += (err[i] / scale) * (err[i] / scale);
    }
    return sqrt(s / nx);
}

/* One trial step of size h from (t, x), with k[0] = f(t, x) given: the 5th-order state in
 * w->xs, f there in k[6] (first same as last), the error estimate in w->err. Returns f's
 * status if a stage could not be evaluated. */
static inline int dopri5_try(Dopri5Rhs f, void *context, double t, const double *x, double h, Dopri5Work *w)
{
    const int nx = w->nx;
    int i, s, j, status;
    for (s = 1; s < 7; s++) {
        for (i = 0; i < nx; i++) {
            double acc = 0.0;
            for (j = 0; j < s; j++) acc += DOPRI5_A[s][j] * w->k[j][i];
            w->xs[i] = x[i] + h * acc;
        }
        if ((status = f(context, t + DOPRI5_C[s] * h, w->xs, w->k[s]))) return status;
    }
    for (i = 0; i < nx; i++) {
        double acc = 0.0;
        for (j = 0; j < 7; j++) acc += DOPRI5_E[j] * w->k[j][i];
        w->err[i] = h * acc;
    }
    return 0;
}

/* The next step to try after a step h whose error norm was `norm` (accepted if <= 1). */
static inline double dopri5_next_step(double h, double norm)
{
    return h * fmin(5.0, fmax(0.2, 0.9 * pow(norm > 1e-300 ? norm : 1e-300, -0.2)));
}

/* The cubic Hermite interpolant at t + theta h (0 <= theta <= 1) of an accepted step from
 * x0 (slope f0) to x1 (slope f1), into out: third order, for locating events. */
static inline void dopri5_hermite(int nx, double theta, double h, const double *x0, const double *x1,
                                  const double *f0, const double *f1, double *out)
{
    const double t2 = theta * theta, t3 = t2 * theta;
    const double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + theta, h01 = -2 * t3 + 3 * t2, h11 = t3 - t2;
    int i;
    for (i = 0; i < nx; i++) out[i] = h00 * x0[i] + h * h10 * f0[i] + h01 * x1[i] + h * h11 * f1[i];
}

#endif
