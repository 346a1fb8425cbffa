/* A point mass on a linear spring in the vertical plane, per unit mass:
 *   x'' = -k x + ux,   y'' = -k y + uy - a_g
 * with the control accelerations ux, uy and a fixed downward acceleration a_g.
 *
 * State layout: x, y, vx, vy. Input layout: ux, uy, a_g.
 * SI units throughout. This module knows nothing of FMI. */
#ifndef SPRING_MASS_H
#define SPRING_MASS_H

#define SPRING_MASS_NX 4
#define SPRING_MASS_NU 3

enum { SPRING_MASS_X = 0, SPRING_MASS_Y = 1, SPRING_MASS_VX = 2, SPRING_MASS_VY = 3 };
enum { SPRING_MASS_UX = 0, SPRING_MASS_UY = 1, SPRING_MASS_A_G = 2 };

typedef struct {
    double k;    /* spring stiffness per unit mass, 1/s^2 */
    double kick; /* how long a kick of the control ux lasts, s (vx_kicked) */
} SpringMassParams;

typedef struct {
    double xdot[SPRING_MASS_NX]; /* state derivatives, same layout as the state */
    double speed;                /* m/s */
    double energy;               /* kinetic plus spring energy per unit mass, m^2/s^2 */
    double vx_kicked;            /* vx after the control ux acted alone for kick seconds, m/s */
} SpringMassOutputs;

/* Evaluates the model at state x and input u. With dx/du (either may be NULL = zero)
 * and dy non-NULL, also returns in dy the exact directional derivative of every result
 * along (dx, du); that of the speed is taken as 0 at rest, where it has none.
 * Returns 0 if a result is not finite, else 1. */
int spring_mass_eval(const SpringMassParams *p, const double *x, const double *u,
                     const double *dx, const double *du,
                     SpringMassOutputs *y, SpringMassOutputs *dy);

#endif
