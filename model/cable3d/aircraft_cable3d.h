/* The three-dimensional cable FMU's model: the cable of cable3d.h towed by an aircraft
 * flown along its flight path (aircraft.h). The cable's equations are unchanged; only the
 * tow point's coordinates differ. Where cable3d.h's tow point has the Cartesian velocity
 * (vx_a, vy_a, vh_a) driven by the accelerations (ax_a, ay_a, ah_a), this model's has
 * the flight path (V_a, psi_a, vh_a), its ground speed, track angle and climb rate,
 * driven by their rates (a_speed, turn_rate, a_climb). The FMU's adapter
 * (cable3d_adapter.c) evaluates it by aircraft_cartesian's change of coordinates into the
 * cable's point, with the seeds of its directional derivatives carried along by the
 * map's tangent.
 *
 * State layout (nx = 4n + 8), the cable's states at cable3d.h's indices:
 *   x_a, y_a, h_a, V_a, psi_a, vh_a, theta[1..n], phi[1..n], omega[1..n], omega_phi[1..n],
 *   l1, l1_dot
 * with x_a' = V_a cos psi_a, y_a' = V_a sin psi_a, h_a' = vh_a, V_a' = a_speed,
 * psi_a' = turn_rate, vh_a' = a_climb and the cable's derivatives cable3d_eval's.
 * Input layout (nu = 4):
 *   u_reel, a_speed, turn_rate, a_climb
 * Straight and level flight at constant speed along +x (psi_a = 0, vh_a = 0, every
 * aircraft input 0) is cable3d.h's tow point at (V_a, 0, 0) unaccelerated. */
#ifndef TOWCABLE_AIRCRAFT_CABLE3D_H
#define TOWCABLE_AIRCRAFT_CABLE3D_H

#include "aircraft.h"
#include "cable3d.h"

/* aircraft.h's vectors of three lie where cable3d.h's tow-point velocity and acceleration do. */
_Static_assert(CABLE3D_VY_A == CABLE3D_VX_A + 1 && CABLE3D_VH_A == CABLE3D_VX_A + 2,
               "cable3d.h: the tow point's velocity is not (vx_a, vy_a, vh_a) in a row");
_Static_assert(CABLE3D_AY_A == CABLE3D_AX_A + 1 && CABLE3D_AH_A == CABLE3D_AX_A + 2,
               "cable3d.h: the tow point's acceleration is not (ax_a, ay_a, ah_a) in a row");

#define AIRCRAFT_CABLE3D_NX(n) CABLE3D_NX(n)
#define AIRCRAFT_CABLE3D_NU CABLE3D_NU
#define AIRCRAFT_CABLE3D_PATH CABLE3D_VX_A     /* (V_a, psi_a, vh_a) in the state */
#define AIRCRAFT_CABLE3D_CONTROLS CABLE3D_AX_A /* (a_speed, turn_rate, a_climb) in the input */

enum {
    AIRCRAFT_CABLE3D_X_A = CABLE3D_X_A, AIRCRAFT_CABLE3D_Y_A = CABLE3D_Y_A, AIRCRAFT_CABLE3D_H_A = CABLE3D_H_A,
    AIRCRAFT_CABLE3D_V_A = AIRCRAFT_CABLE3D_PATH + AIRCRAFT_SPEED,
    AIRCRAFT_CABLE3D_PSI_A = AIRCRAFT_CABLE3D_PATH + AIRCRAFT_TRACK,
    AIRCRAFT_CABLE3D_VH_A = AIRCRAFT_CABLE3D_PATH + AIRCRAFT_CLIMB,
    AIRCRAFT_CABLE3D_THETA = CABLE3D_THETA
};
#define AIRCRAFT_CABLE3D_PHI(n) CABLE3D_PHI(n)
#define AIRCRAFT_CABLE3D_OMEGA(n) CABLE3D_OMEGA(n)
#define AIRCRAFT_CABLE3D_OMEGA_PHI(n) CABLE3D_OMEGA_PHI(n)
#define AIRCRAFT_CABLE3D_L1(n) CABLE3D_L1(n)
#define AIRCRAFT_CABLE3D_L1_DOT(n) CABLE3D_L1_DOT(n)
enum {
    AIRCRAFT_CABLE3D_U_REEL = CABLE3D_U_REEL,
    AIRCRAFT_CABLE3D_A_SPEED = AIRCRAFT_CABLE3D_CONTROLS + AIRCRAFT_SPEED,
    AIRCRAFT_CABLE3D_TURN_RATE = AIRCRAFT_CABLE3D_CONTROLS + AIRCRAFT_TRACK,
    AIRCRAFT_CABLE3D_A_CLIMB = AIRCRAFT_CABLE3D_CONTROLS + AIRCRAFT_CLIMB
};

typedef Cable3dParams AircraftCable3dParams; /* the cable's parameters; g also banks the turns */

/* Everything the model computes at one state. */
typedef struct {
    double xdot[CABLE3D_MAX_NX]; /* state derivatives, in this model's state layout */
    Cable3dOutputs cable;        /* the cable's outputs at the Cartesian tow point (its xdot: that point's) */
    double bank;                 /* the coordinated-turn bank angle atan(V_a turn_rate / g), rad */
    double vx_a, vy_a;           /* the tow point's ground velocity, m/s */
} AircraftCable3dOutputs;

#endif
