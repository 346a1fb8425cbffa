/* Lumped-mass model of an aircraft-towed cable on elastic links in three dimensions: the
 * planar elastic model (elastic.h) with the masses free in space, on the loads of the
 * three-dimensional rigid model (cable3d_loads.h, whose Cable3dParams it shares).
 *
 * Axes as cable3d.h's: x along track, y cross-track, h up, right-handed. Each link j is an
 * axial spring-damper between its ends, stiffness EA / L_j on its unstretched length L_j
 * (l1 for link 1, reeled; l for the others), a damper giving the mass at its lower end
 * the damping ratio damping_ratio on it, tension only. The wind is the rigid model's
 * (along-track profile, cross-track and vertical constants and table columns) plus a
 * frozen field of x with three components and the steady wind's shear with altitude
 * along +x, as the planar elastic model's.
 *
 * State layout (nx = 6n + 8):
 *   x_a, y_a, h_a, vx_a, vy_a, vh_a, x[1..n], y[1..n], h[1..n], vx[1..n], vy[1..n], vh[1..n],
 *   l1, l1_dot
 * Input layout (nu = 4): u_reel, ax_a, ay_a, ah_a (the tow point's acceleration).
 * SI units throughout; no FMI here. */
#ifndef TOWCABLE_ELASTIC3D_H
#define TOWCABLE_ELASTIC3D_H

#include "cable3d.h"

#define ELASTIC3D_NX(n) (6 * (n) + 8)
#define ELASTIC3D_MAX_NX ELASTIC3D_NX(CABLE_MAX_LINKS)
#define ELASTIC3D_NU 4

enum {
    ELASTIC3D_X_A = 0, ELASTIC3D_Y_A = 1, ELASTIC3D_H_A = 2,
    ELASTIC3D_VX_A = 3, ELASTIC3D_VY_A = 4, ELASTIC3D_VH_A = 5, ELASTIC3D_X = 6
};
#define ELASTIC3D_Y(n) (6 + (n))
#define ELASTIC3D_H(n) (6 + 2 * (n))
#define ELASTIC3D_VX(n) (6 + 3 * (n))
#define ELASTIC3D_VY(n) (6 + 4 * (n))
#define ELASTIC3D_VH(n) (6 + 5 * (n))
#define ELASTIC3D_L1(n) (6 + 6 * (n))
#define ELASTIC3D_L1_DOT(n) (7 + 6 * (n))
enum { ELASTIC3D_U_REEL = 0, ELASTIC3D_AX_A = 1, ELASTIC3D_AY_A = 2, ELASTIC3D_AH_A = 3 };

/* A frozen wind field: n points at strictly increasing x, the wind along +x (u), +y (v)
 * and up (w) there, linear in between and zero beyond the ends. */
typedef struct {
    int n;
    const double *x, *u, *v, *w;
} WindField3;

typedef struct {
    Cable3dParams cable3d; /* the masses, loads, geometry and wind, as the rigid 3-D model's */
    double EA;             /* axial stiffness, N */
    double damping_ratio;  /* of each link's lower mass on its spring */
    int shear_law;         /* SHEAR_NONE, SHEAR_POWER or SHEAR_LOG (elastic.h) */
    double shear_u_ref;    /* m/s, along +x */
    double shear_h_ref;    /* m */
    double shear_alpha;    /* the power law's exponent */
    double shear_z0;       /* the log law's roughness length, m */
    WindField3 field;      /* held by the caller (n = 0: none) */
} Elastic3dParams;

typedef struct {
    double xdot[ELASTIC3D_MAX_NX];
    double x_tip, y_tip, h_tip, vx_tip, vy_tip, vh_tip;
    double m_tip;                         /* the tip's lumped mass, kg */
    double tension;                       /* link 1's, at the tow point, N */
    double tension_link[CABLE_MAX_LINKS]; /* N, never negative */
    double stretch[CABLE_MAX_LINKS];      /* length less unstretched length, m */
    double wind_u_a, wind_v_a, wind_w_a;  /* the wind at the tow point, along +x, +y and up, m/s */
    double energy;                        /* kinetic + gravitational + elastic, J */
    double power_external;                /* of the tow point's force and the aerodynamic forces, W */
    double power_damping;                 /* dissipated by the dampers, W */
} Elastic3dOutputs;

/* Problems a parameter set has beyond simple ranges (NULL when it can be used), naming
 * the parameter: the rigid 3-D model's, the field's abscissae and the shear's. */
const char *elastic3d_params_problem(const Elastic3dParams *p);

/* Evaluate at state x and input u; with dx/du (either may be NULL = zero) and dy
 * non-NULL, also the exact directional derivative of every output along (dx, du).
 * Non-finite x or u, or l1 <= 0: CABLE_BAD_INPUT; two adjacent masses at one point:
 * CABLE_SINGULAR. */
CableStatus elastic3d_eval(const Elastic3dParams *p, const double *x, const double *u, const double *dx,
                           const double *du, Elastic3dOutputs *y, Elastic3dOutputs *dy);

/* Towed equilibrium: every mass moving with the tow point (velocities set to its own), at
 * the positions where the accelerations vanish with the inputs u; damped Newton with the
 * exact Jacobian from the rigid 3-D model's equilibrium nearest the positions in x. On
 * return *residual is the largest |a| (m/s^2). */
CableStatus elastic3d_equilibrium(const Elastic3dParams *p, double *x, const double *u, int *iterations,
                                  double *residual);

#endif
