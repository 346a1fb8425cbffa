/* The kinematics of an aircraft's tow point flown by its flight path: from its speed,
 * track angle and climb rate, and their rates, to the Cartesian velocity and
 * acceleration that the cable's equations (cable3d.h) take, and the exact tangent of
 * that map. Pure kinematics: it knows no cable and no FMI.
 *
 * Conventions: the axes of cable3d.h (x, y horizontal, h up, right-handed, so +y is to
 * the left of +x). The flight path is
 *   V   >= 0  the tow point's horizontal ground speed, m/s,
 *   psi       its track angle, from +x toward +y, rad (psi > 0 turns left of +x),
 *   vh        its climb rate, m/s,
 * and the aircraft's controls are their rates
 *   a = V' (m/s^2), r = psi' (turn rate, rad/s), a_h = vh' (m/s^2).
 *
 * Derivation. With R(psi) the rotation by psi in the x-y plane and J = R(pi/2), so that
 * R' = psi' R J:
 *   (vx, vy) = R(psi) (V, 0),                 vh = vh,
 *   (ax, ay) = (vx, vy)' = R(psi) (a, V r),   ah = a_h,
 * the speed change along the track and the centripetal acceleration V r across it. Their
 * tangents along (dV, dpsi, dvh; da, dr, da_h), by d(R w) = R (dw + dpsi J w):
 *   d(vx, vy) = R(psi) (dV, V dpsi),                         dvh = dvh,
 *   d(ax, ay) = R(psi) (da - V r dpsi, r dV + V dr + a dpsi),  dah = da_h.
 * Flown at constant V and r the tow point circles with radius V / |r| about the centre
 * (x, y) + (V / r) (-sin psi, cos psi); a coordinated turn banks the aircraft by
 *   bank = atan(V r / g)   (positive: left wing down, turning left),
 *   dbank = (r dV + V dr) / (g (1 + (V r / g)^2)).
 * Every vector below is of three: (V, psi, vh) for the flight path, (a, r, a_h) for the
 * controls, (x, y, h) components for the Cartesian ones. */
#ifndef TOWCABLE_AIRCRAFT_H
#define TOWCABLE_AIRCRAFT_H

#include <math.h>

enum { AIRCRAFT_SPEED = 0, AIRCRAFT_TRACK = 1, AIRCRAFT_CLIMB = 2 };

/* R(psi) (p, q) into out[0], out[1]. */
static inline void aircraft_rotate(double psi, double p, double q, double *out)
{
    const double c = cos(psi), s = sin(psi);
    out[0] = c * p - s * q;
    out[1] = s * p + c * q;
}

/* The Cartesian velocity and acceleration of the flight path `path` flown by `controls`. */
static inline void aircraft_cartesian(const double path[3], const double controls[3], double velocity[3],
                                      double acceleration[3])
{
    const double V = path[AIRCRAFT_SPEED], psi = path[AIRCRAFT_TRACK];
    aircraft_rotate(psi, V, 0.0, velocity);
    velocity[2] = path[AIRCRAFT_CLIMB];
    aircraft_rotate(psi, controls[AIRCRAFT_SPEED], V * controls[AIRCRAFT_TRACK], acceleration);
    acceleration[2] = controls[AIRCRAFT_CLIMB];
}

/* Their tangents along (dpath, dcontrols) at (path, controls). */
static inline void aircraft_cartesian_tangent(const double path[3], const double controls[3], const double dpath[3],
                                              const double dcontrols[3], double dvelocity[3],
                                              double dacceleration[3])
{
    const double V = path[AIRCRAFT_SPEED], psi = path[AIRCRAFT_TRACK];
    const double a = controls[AIRCRAFT_SPEED], r = controls[AIRCRAFT_TRACK];
    const double dV = dpath[AIRCRAFT_SPEED], dpsi = dpath[AIRCRAFT_TRACK];
    const double da = dcontrols[AIRCRAFT_SPEED], dr = dcontrols[AIRCRAFT_TRACK];
    aircraft_rotate(psi, dV, V * dpsi, dvelocity);
    dvelocity[2] = dpath[AIRCRAFT_CLIMB];
    aircraft_rotate(psi, da - V * r * dpsi, r * dV + V * dr + a * dpsi, dacceleration);
    dacceleration[2] = dcontrols[AIRCRAFT_CLIMB];
}

/* The bank angle of a coordinated turn at speed V and turn rate r under gravity g, rad. */
static inline double aircraft_bank(double V, double r, double g) { return atan(V * r / g); }

/* Its tangent along (dV, dr). */
static inline double aircraft_bank_tangent(double V, double r, double g, double dV, double dr)
{
    const double load = V * r / g;
    return (r * dV + V * dr) / (g * (1.0 + load * load));
}

#endif
