/* Lumped-mass model of an aircraft-towed cable in three dimensions: the rigid-link model
 * of cable.h (Williams, Sgarioto, Trivailo 2006) with each link free to leave the
 * vertical plane of the flight path.
 *
 * Axes: x along track (the flight direction), y cross-track, h vertical up; x, y, h is
 * right-handed, so +y is to the left of the flight direction. n point masses joined by
 * rigid links; link 1 is reeled (length l1, control u_reel = l1''), links 2..n have the
 * fixed length l; the tow point is a state driven by its accelerations.
 *
 * Link j has two angles. theta_j is the in-plane angle of cable.h: from the downward
 * vertical, positive when its lower end trails behind its upper end. phi_j is its angle
 * out of the vertical x-h plane, positive when its lower end lies toward +y (downwind of
 * a wind along +y). The link's unit direction, lower end -> upper end, is
 *   e_j = (cos phi_j sin theta_j, -sin phi_j, cos phi_j cos theta_j):
 * theta_j is the angle of the link's projection on the x-h plane (its shadow there has
 * cable.h's angle) and phi_j the angle between the link and that plane. With every
 * phi_j = 0 this is cable.h's e_j and the model is the planar one.
 *
 * Why these angles: the pair is singular only where cos phi_j = 0, a link along the
 * cross-track axis, where theta_j no longer moves it. A towed cable hangs near the x-h
 * plane, vertical in still air and trailing back at speed, and both of those are regular
 * points of this pair (de/dtheta and de/dphi are orthogonal, of lengths cos phi and 1). The
 * spherical angles about the vertical would be singular at the hanging cable, and those
 * about the flight direction at the cable trailing straight back.
 *
 * State layout (nx = 4n + 8):
 *   x_a, y_a, h_a, vx_a, vy_a, vh_a, theta[1..n], phi[1..n], omega[1..n], omega_phi[1..n],
 *   l1, l1_dot          (omega = theta', omega_phi = phi')
 * Input layout (nu = 4):
 *   u_reel, ax_a, ay_a, ah_a
 * SI units throughout. This module knows nothing of FMI. */
#ifndef TOWCABLE_CABLE3D_H
#define TOWCABLE_CABLE3D_H

#include "cable.h"

#define CABLE3D_NX(n) (4 * (n) + 8)
#define CABLE3D_MAX_NX CABLE3D_NX(CABLE_MAX_LINKS)
#define CABLE3D_NU 4
#define CABLE3D_MAX_Q (2 * CABLE_MAX_LINKS) /* generalised coordinates: theta and phi of each link */

/* The cross-track and vertical wind columns share the abscissae of cable.h's wind table. */
#if defined(TABLE_SIZE_wind_table_cross) && TABLE_SIZE_wind_table_cross != TABLE_SIZE_wind_table_x
#error "wind_table_cross must have as many entries as wind_table_x"
#endif
#if defined(TABLE_SIZE_wind_table_vertical) && TABLE_SIZE_wind_table_vertical != TABLE_SIZE_wind_table_x
#error "wind_table_vertical must have as many entries as wind_table_x"
#endif

enum {
    CABLE3D_X_A = 0, CABLE3D_Y_A = 1, CABLE3D_H_A = 2,
    CABLE3D_VX_A = 3, CABLE3D_VY_A = 4, CABLE3D_VH_A = 5, CABLE3D_THETA = 6
};
#define CABLE3D_PHI(n) (6 + (n))
#define CABLE3D_OMEGA(n) (6 + 2 * (n))
#define CABLE3D_OMEGA_PHI(n) (6 + 3 * (n))
#define CABLE3D_L1(n) (6 + 4 * (n))
#define CABLE3D_L1_DOT(n) (7 + 4 * (n))
enum { CABLE3D_U_REEL = 0, CABLE3D_AX_A = 1, CABLE3D_AY_A = 2, CABLE3D_AH_A = 3 };

typedef struct {
    CableParams cable; /* masses, geometry, aerodynamics and the along-track wind, as cable.h's */
    /* Wind across the track (+y) and vertical (+up), each a constant plus a column over
     * the abscissae of cable.wind_table_x (its first cable.wind_table_n entries, linear in
     * between, held beyond the ends): */
    double wind_cross;    /* m/s */
    double wind_vertical; /* m/s */
    double wind_table_cross[CABLE_WIND_TABLE_MAX];    /* m/s */
    double wind_table_vertical[CABLE_WIND_TABLE_MAX]; /* m/s */
} Cable3dParams;

/* Everything the model computes at one state. */
typedef struct {
    double xdot[CABLE3D_MAX_NX];        /* state derivatives, same layout as the state */
    double x_tip, y_tip, h_tip;         /* towed body position, m */
    double vx_tip, vy_tip, vh_tip;      /* towed body velocity, m/s */
    double x[CABLE_MAX_LINKS];          /* mass positions, m */
    double y[CABLE_MAX_LINKS];
    double h[CABLE_MAX_LINKS];
    double tension;                     /* tension of link 1 at the tow point, N */
    double tension_link[CABLE_MAX_LINKS]; /* tension of each link, N (tension_link[0] = tension) */
    double deflection_max;              /* largest distance of a mass from the tow point-tip line, m */
    double alpha[CABLE_MAX_LINKS];      /* angle of attack of each link, rad */
    /* An impulsive capture of cable.m_capture at rest by the tip at this state (all 0 and
     * the rates as they are when m_capture is 0): */
    double omega_captured[CABLE_MAX_LINKS];     /* theta rates just after it, rad/s */
    double omega_phi_captured[CABLE_MAX_LINKS]; /* phi rates just after it, rad/s */
    double impulse_link[CABLE_MAX_LINKS];       /* tension impulse of each link, N s */
    double impulse_winch;                       /* the winch's: link 1's at the tow point, N s */
    double impulse_tow_x, impulse_tow_y, impulse_tow_h; /* the tow point's on the cable, N s */
    double capture_energy_loss; /* kinetic energy lost in the tow point's frame plus the
                                   winch's work on the cable, J */
} Cable3dOutputs;

/* Problems a parameter set can have beyond simple ranges (which the caller checks):
 * returns NULL when consistent, else a message naming the parameter. */
const char *cable3d_params_problem(const Cable3dParams *p);

/* Impulsive capture, as cable.h's in three dimensions: a payload m_p at rest joins the
 * tip, the tow point's velocity and the reel rate are held, and the rates of both angles
 * jump so that the generalised momentum conjugate to them is conserved:
 *   M+ (q'+ - q') = m_p [L_k d_a e_k . v_tip]_(k,a),  M+ = M with m_p added to every tail mass,
 * q = (theta, phi), d_a e_k = de_k/dtheta_k or de_k/dphi_k. Link k carries the tension
 * impulse e_k . (sum_{i>=k} m_i dv_i + m_p v_tip+). */

/* Evaluate the model at state x and input u. With dx/du (either may be NULL = zero) and
 * dy non-NULL, also returns in dy the exact directional derivative of every output and
 * state derivative along (dx, du). Non-finite x or u, or l1 <= 0: CABLE_BAD_INPUT; a
 * link along the cross-track axis (cos phi = 0): CABLE_SINGULAR. The working values, about
 * 0.6 MB at CABLE_MAX_LINKS = 64, are thread-local, not on the stack: one evaluation at a
 * time per thread. */
CableStatus cable3d_eval(const Cable3dParams *p, const double *x, const double *u,
                         const double *dx, const double *du,
                         Cable3dOutputs *y, Cable3dOutputs *dy);

/* Towed equilibrium: replaces theta and phi in x by angles at which every angular
 * acceleration (theta'' and phi'') vanishes for the other states and the inputs u as
 * given (with omega = omega_phi = 0, l1_dot = 0 and u = 0 the steady towed configuration
 * in the aircraft frame). Damped Newton with the exact Jacobian, starting from the angles
 * in x. On return *residual is max |q''| (rad/s^2). */
CableStatus cable3d_equilibrium(const Cable3dParams *p, double *x, const double *u,
                                int *iterations, double *residual);

/* Jacobians, several columns per pass, as cable.h's: a translation unit that defines
 * CABLE3D_JACOBIAN_TANGENTS and then includes cable3d_equations.inc gets, as static
 * functions,
 *   CableStatus cable3d_jacobian_pass(const Cable3dParams *p, const double *x, const double *u,
 *                                     int first, int again, Chain3 *chain)
 *   void chain3_store(const Chain3 *chain, int which, Cable3dOutputs *y)
 * with the meanings of cable_jacobian_pass and chain_store (the knowns are the 4n + 8
 * states, then the 4 inputs). Their derivatives are bit for bit cable3d_eval's for a unit
 * seed on that known. */

#endif
