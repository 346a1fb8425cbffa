/* The spring-mass equations and their exact directional derivative (see spring_mass.h). */
#include "spring_mass.h"

#include <math.h>

enum { X = SPRING_MASS_X, Y = SPRING_MASS_Y, VX = SPRING_MASS_VX, VY = SPRING_MASS_VY };
enum { UX = SPRING_MASS_UX, UY = SPRING_MASS_UY, A_G = SPRING_MASS_A_G };

static void values(double k, double kick, const double *x, const double *u, SpringMassOutputs *y)
{
    double v2 = x[VX] * x[VX] + x[VY] * x[VY];
    y->xdot[X] = x[VX];
    y->xdot[Y] = x[VY];
    y->xdot[VX] = -k * x[X] + u[UX];
    y->xdot[VY] = -k * x[Y] + u[UY] - u[A_G];
    y->speed = sqrt(v2);
    y->energy = 0.5 * v2 + 0.5 * k * (x[X] * x[X] + x[Y] * x[Y]);
    y->vx_kicked = x[VX] + kick * u[UX];
}

/* The equations are linear in (x, u) but for speed and energy. */
static void tangents(double k, double kick, const double *x, const double *dx, const double *du, double speed,
                     SpringMassOutputs *dy)
{
    double power = x[VX] * dx[VX] + x[VY] * dx[VY]; /* d(v^2 / 2) */
    dy->xdot[X] = dx[VX];
    dy->xdot[Y] = dx[VY];
    dy->xdot[VX] = -k * dx[X] + du[UX];
    dy->xdot[VY] = -k * dx[Y] + du[UY] - du[A_G];
    dy->speed = speed > 0.0 ? power / speed : 0.0;
    dy->energy = power + k * (x[X] * dx[X] + x[Y] * dx[Y]);
    dy->vx_kicked = dx[VX] + kick * du[UX];
}

static int finite(const SpringMassOutputs *y)
{
    int i;
    for (i = 0; i < SPRING_MASS_NX; i++)
        if (!isfinite(y->xdot[i])) return 0;
    return isfinite(y->speed) && isfinite(y->energy) && isfinite(y->vx_kicked);
}

int spring_mass_eval(const SpringMassParams *p, const double *x, const double *u,
                     const double *dx, const double *du,
                     SpringMassOutputs *y, SpringMassOutputs *dy)
{
    static const double zero[SPRING_MASS_NX] = {0.0};
    values(p->k, p->kick, x, u, y);
    if (!finite(y)) return 0;
    if (!dy) return 1;
    tangents(p->k, p->kick, x, dx ? dx : zero, du ? du : zero, y->speed, dy);
    return finite(dy);
}
