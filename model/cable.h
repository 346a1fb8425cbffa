/* Lumped-mass model of an aircraft-towed cable (Williams, Sgarioto, Trivailo 2006).
 *
 * n point masses joined by rigid links; link j has angle theta_j from the downward
 * vertical, positive when its lower end trails behind its upper end. Link 1 is reeled
 * (length l1, control u_reel = l1''), links 2..n have the fixed length l. The aircraft
 * tow point is a state driven by its accelerations, so the equations are autonomous.
 *
 * State layout (nx = 2n + 6):
 *   x_a, h_a, vx_a, vh_a, theta[1..n], omega[1..n], l1, l1_dot
 * Input layout (nu = 3):
 *   u_reel, ax_a, ah_a
 * SI units throughout. This module knows nothing of FMI. */
#ifndef TOWCABLE_CABLE_H
#define TOWCABLE_CABLE_H

#include "damped_newton.h"
#include "glibc_versions.h"
#include "towcable_sizes.h"

#include <stddef.h>

/* The arrays' capacities, from the variable table (max_n and the wind table's size). */
#define CABLE_MAX_LINKS TABLE_MAX_N
#define CABLE_WIND_TABLE_MAX TABLE_SIZE_wind_table_x
#define CABLE_QUOTE(macro) CABLE_QUOTED(macro) /* a macro's value as a string literal */
#define CABLE_QUOTED(text) #text
#define CABLE_NX(n) (2 * (n) + 6)
#define CABLE_MAX_NX CABLE_NX(CABLE_MAX_LINKS)
#define CABLE_NU 3

enum { CABLE_X_A = 0, CABLE_H_A = 1, CABLE_VX_A = 2, CABLE_VH_A = 3, CABLE_THETA = 4 };
#define CABLE_OMEGA(n) (4 + (n))
#define CABLE_L1(n) (4 + 2 * (n))
#define CABLE_L1_DOT(n) (5 + 2 * (n))
enum { CABLE_U_REEL = 0, CABLE_AX_A = 1, CABLE_AH_A = 2 };

typedef struct {
    int n;            /* number of links (= masses) */
    double m_end;     /* towed body plus payload mass, kg */
    double d;         /* cable diameter, m */
    double rho_cable; /* cable material density, kg/m^3 */
    double A_end;     /* towed body projected area, m^2 */
    double CD_end;    /* towed body drag coefficient */
    double rho_air;   /* air density, kg/m^3 */
    double g;         /* gravitational acceleration, m/s^2 */
    double l;         /* length of links 2..n, m */
    double CD_f;      /* skin-friction drag coefficient of the cable */
    double CD_basic;  /* cross-flow drag coefficient of the cable */
    /* Horizontal wind along +x (tail wind positive), the sum of three profiles: */
    double wind_speed;    /* constant part, m/s */
    double wind_pulse_A;  /* half-sine pulse amplitude, m/s ... */
    double wind_pulse_x0; /* ... between x0 ... */
    double wind_pulse_x1; /* ... and x1, m */
    int wind_table_n;     /* tabulated profile: number of points (0 = none) */
    double wind_table_x[CABLE_WIND_TABLE_MAX]; /* strictly increasing, m */
    double wind_table_v[CABLE_WIND_TABLE_MAX]; /* m/s, held constant outside the table */
    double m_capture;     /* payload at rest an impulsive capture joins to the tip, kg (0: none) */
} CableParams;

/* Everything the model computes at one state. */
typedef struct {
    double xdot[CABLE_MAX_NX];   /* state derivatives, same layout as the state */
    double x_tip, h_tip;         /* towed body position, m */
    double vx_tip, vh_tip;       /* towed body velocity, m/s */
    double x[CABLE_MAX_LINKS];   /* mass positions, m */
    double h[CABLE_MAX_LINKS];
    double tension;              /* tension of link 1 at the tow point, N */
    double tension_link[CABLE_MAX_LINKS]; /* tension of each link, N (tension_link[0] = tension) */
    double deflection_max;       /* largest distance of a mass from the tow point-tip line, m */
    double alpha[CABLE_MAX_LINKS]; /* angle of attack of each link, rad */
    /* An impulsive capture of m_capture at rest by the tip at this state (all 0 and
     * omega_captured = omega when m_capture is 0): */
    double omega_captured[CABLE_MAX_LINKS]; /* link rates just after it, rad/s */
    double impulse_link[CABLE_MAX_LINKS];   /* tension impulse of each link, N s */
    double impulse_winch;                   /* the winch's: link 1's at the tow point, N s */
    double impulse_tow_x, impulse_tow_h;    /* the tow point's on the cable, N s */
    double capture_energy_loss;             /* kinetic energy lost in the tow point's frame plus the
                                               winch's work on the cable, J */
} CableOutputs;

typedef enum {
    CABLE_OK = 0,
    CABLE_BAD_INPUT,   /* non-finite state or input, or l1 <= 0 */
    CABLE_SINGULAR,    /* mass matrix not positive definite */
    CABLE_NO_CONVERGENCE
} CableStatus;

/* The status of an equilibrium solve (cable_equilibrium, elastic.h's) by damped_newton. */
static inline CableStatus cable_status_of_newton(NewtonStatus s)
{
    if (s == NEWTON_CONVERGED) return CABLE_OK;
    if (s == NEWTON_MODEL_FAILED) return CABLE_BAD_INPUT;
    if (s == NEWTON_SINGULAR) return CABLE_SINGULAR;
    return CABLE_NO_CONVERGENCE;
}

/* Problems a parameter set can have beyond simple ranges (which the caller checks):
 * returns NULL when consistent, else a message naming the parameter. */
const char *cable_params_problem(const CableParams *p);

/* Impulsive capture (the capture outputs of CableOutputs). A payload m_p at rest joins
 * the tip; the tow point's velocity and the reel rate are held (the aircraft and the
 * winch take their impulses), and the link rates jump so that the generalised momentum
 * conjugate to the angles is conserved with the payload joined:
 *   M+ (omega+ - omega) = m_p [L_k e'_k . v_tip]_k,  M+ = M with m_p added to every tail mass.
 * The payload's impulse on the tip is -m_p v_tip+, and link k carries the tension impulse
 * e_k . (sum_{i>=k} m_i dv_i + m_p v_tip+) that changes the momentum outboard of it. */

/* Evaluate the model at state x and input u. With dx/du (either may be NULL = zero)
 * and dy non-NULL, also returns in dy the exact directional derivative of every
 * output and state derivative along (dx, du). */
CableStatus cable_eval(const CableParams *p, const double *x, const double *u,
                       const double *dx, const double *du,
                       CableOutputs *y, CableOutputs *dy);

/* Towed equilibrium: replaces the angles in x by those at which every angular
 * acceleration vanishes for the other states and the inputs u as given (with
 * omega = 0, l1_dot = 0 and u = 0 this is the steady towed configuration in the
 * aircraft frame; the FMU calls it so at initialization).
 * Damped Newton with the exact Jacobian, starting from the angles in x.
 * On return *residual is max |theta''| (rad/s^2). */
CableStatus cable_equilibrium(const CableParams *p, double *x, const double *u,
                              int *iterations, double *residual);

/* Jacobians, several columns per pass. A translation unit that defines
 * CABLE_JACOBIAN_TANGENTS (the columns per pass) and then includes cable_equations.inc
 * gets the same equations over that many tangents, as static functions:
 *   CableStatus cable_jacobian_pass(const CableParams *p, const double *x, const double *u,
 *                                   int first, int again, Chain *chain)
 *     evaluates at x and u into chain, with a unit seed on each of the knowns first,
 *     first + 1, ... (the states, then the inputs); again: chain holds a pass at this
 *     same point already, whose factors of the mass matrices it reuses; chain is large:
 *     keep it off the stack;
 *   void chain_store(const Chain *chain, int which, CableOutputs *y)
 *     copies out the values (which = CHAIN_VALUE) or the derivatives by known
 *     first + which.
 * Those derivatives are bit for bit what cable_eval gives for a unit seed on that known. */

#endif
