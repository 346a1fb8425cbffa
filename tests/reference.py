"""An independent implementation of the cable model, for checking the C one.

Cartesian throughout: mass positions r(q) are written down directly, the Jacobian
J = dr/dtheta and the velocity-dependent accelerations come from complex-step
differentiation, M = J^T diag(m) J and B = J^T (F - m a_rest). The aerodynamic
forces follow the paper's drag and lift form (eqs 36-43) with the lift direction
-((v x l) x v)/|(v x l) x v| and the lumping of the model notes."""

from __future__ import annotations

import numpy as np

H = 1e-30  # complex step


def params(**over) -> dict:
    p = dict(n=6, m_end=100.0, d=0.002, rho_cable=7850.0, A_end=0.5, CD_end=0.5, rho_air=1.225, g=9.81,
             l=100.0, CD_f=0.022, CD_basic=1.1, wind_speed=0.0, pulse=(0.0, 0.0, 1.0), table=None)
    p.update(over)
    return p


def unpack(p: dict, x: np.ndarray):
    n = p["n"]
    return x[0], x[1], x[2], x[3], x[4:4 + n], x[4 + n:4 + 2 * n], x[4 + 2 * n], x[5 + 2 * n]


def lengths(p: dict, l1):
    return np.concatenate([[l1], np.full(p["n"] - 1, p["l"])])


def positions(p: dict, xa, ha, theta, l1) -> np.ndarray:
    """(n+1, 2) positions of tow point and masses."""
    L = lengths(p, l1)
    steps = np.stack([-L * np.sin(theta), -L * np.cos(theta)], axis=1)
    return np.vstack([[xa, ha], np.array([xa, ha]) + np.cumsum(steps, axis=0)])


def velocities(p: dict, x: np.ndarray) -> np.ndarray:
    """(n+1, 2) velocities, by complex-step differentiation of the positions in time."""
    xa, ha, vx, vh, th, om, l1, l1d = unpack(p, x)
    r = positions(p, xa + 1j * H * vx, ha + 1j * H * vh, th + 1j * H * om, l1 + 1j * H * l1d)
    return r.imag / H


def masses(p: dict, l1) -> np.ndarray:
    mu = p["rho_cable"] * np.pi * p["d"] ** 2 / 4
    L = lengths(p, l1)
    m = mu * L / 2
    m[:-1] += mu * L[1:] / 2
    m[-1] += p["m_end"]
    return m


def wind(p: dict, x: float) -> float:
    w = p["wind_speed"]
    A, x0, x1 = p["pulse"]
    if A != 0 and x0 <= x <= x1:
        w += A * np.sin(np.pi * (x - x0) / (x1 - x0))
    if p["table"] is not None:
        tx, tv = p["table"]
        w += np.interp(x, tx, tv)
    return w


def _cross_z(a, b):
    return a[0] * b[1] - a[1] * b[0]


def forces(p: dict, x: np.ndarray) -> np.ndarray:
    """(n, 2) external forces on the masses."""
    n = p["n"]
    xa, ha, vx, vh, th, om, l1, l1d = unpack(p, x)
    r = positions(p, xa, ha, th, l1)
    v = velocities(p, x)
    va = v - np.array([[wind(p, xi), 0.0] for xi in r[:, 0]])
    m = masses(p, l1)
    L = lengths(p, l1)
    F = np.zeros((n, 2))
    F[:, 1] = -m * p["g"]
    for j in range(n):
        vc = (va[j] + va[j + 1]) / 2
        lvec = r[j + 1] - r[j]
        speed = np.linalg.norm(vc)
        if speed == 0:
            continue
        cos_a = -lvec @ vc / (np.linalg.norm(lvec) * speed)
        sin_a = np.sqrt(max(0.0, 1 - cos_a ** 2))
        CD = p["CD_f"] + p["CD_basic"] * sin_a ** 3
        CL = p["CD_basic"] * sin_a ** 2 * cos_a
        q = 0.5 * p["rho_air"] * p["d"] * L[j] * speed ** 2
        drag = -q * CD * vc / speed
        # e_L = -((v x l) x v)/|.|: in the plane, (v x l) = k (v x l)_z and k x v = (-v_h, v_x).
        c = _cross_z(vc, lvec)
        eL_raw = -c * np.array([-vc[1], vc[0]])
        lift = q * CL * eL_raw / np.linalg.norm(eL_raw) if np.linalg.norm(eL_raw) > 0 else 0.0
        F[j] += (drag + lift) / 2
        if j > 0:
            F[j - 1] += (drag + lift) / 2
    vb = va[n]
    F[n - 1] += -0.5 * p["rho_air"] * p["CD_end"] * p["A_end"] * np.linalg.norm(vb) * vb
    return F


def jacobian_theta(p: dict, x: np.ndarray) -> np.ndarray:
    """(2n, n) derivative of the mass positions with respect to the angles."""
    n = p["n"]
    xa, ha, _, _, th, _, l1, _ = unpack(p, x)
    J = np.zeros((2 * n, n))
    for k in range(n):
        dth = np.zeros(n, dtype=complex)
        dth[k] = 1j * H
        J[:, k] = (positions(p, xa, ha, th + dth, l1)[1:].imag / H).reshape(-1)
    return J


def rest_acceleration(p: dict, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(n, 2) accelerations of the masses with all angular accelerations zero."""
    n = p["n"]
    xa, ha, vx, vh, th, om, l1, l1d = unpack(p, x)
    u_reel, ax, ah = u

    def vel(s):
        xs = x.astype(complex)
        xs[0] += s * vx
        xs[1] += s * vh
        xs[2] += s * ax
        xs[3] += s * ah
        xs[4:4 + n] += s * om
        xs[4 + 2 * n] += s * l1d
        xs[5 + 2 * n] += s * u_reel
        return _velocities_complex(p, xs)

    return (vel(1j * H)[1:].imag / H)


def _velocities_complex(p: dict, xs: np.ndarray) -> np.ndarray:
    # v = d r / dt written out (complex-safe): v_j = v_{j-1} - L' e - L w e'
    n = p["n"]
    th, om, l1, l1d = xs[4:4 + n], xs[4 + n:4 + 2 * n], xs[4 + 2 * n], xs[5 + 2 * n]
    L = np.concatenate([[l1], np.full(n - 1, p["l"])]).astype(complex)
    Ld = np.zeros(n, dtype=complex)
    Ld[0] = l1d
    e = np.stack([np.sin(th), np.cos(th)], axis=1)
    ep = np.stack([np.cos(th), -np.sin(th)], axis=1)
    steps = -(Ld[:, None] * e + (L * om)[:, None] * ep)
    v0 = np.array([xs[2], xs[3]])
    return np.vstack([v0, v0 + np.cumsum(steps, axis=0)])


def mass_matrix_and_forces(p: dict, x: np.ndarray, u: np.ndarray):
    """M (n, n) and B (n,) with M theta'' = B."""
    J = jacobian_theta(p, x)
    m = np.repeat(masses(p, x[4 + 2 * p["n"]]), 2)
    M = J.T @ (m[:, None] * J)
    rhs = (forces(p, x) - masses(p, x[4 + 2 * p["n"]])[:, None] * rest_acceleration(p, x, u)).reshape(-1)
    return M, J.T @ rhs


def link_forces(p: dict, x: np.ndarray, u: np.ndarray, theta_dd: np.ndarray) -> np.ndarray:
    """(n, 2) force of each link on the masses outboard of it, from Newton's law on them."""
    n = p["n"]
    J = jacobian_theta(p, x)
    a = rest_acceleration(p, x, u) + (J @ theta_dd).reshape(n, 2)
    net = masses(p, x[4 + 2 * n])[:, None] * a - forces(p, x)
    return np.cumsum(net[::-1], axis=0)[::-1]


def link_directions(p: dict, x: np.ndarray) -> np.ndarray:
    """(n, 2) unit vectors from each link's lower end up to its upper end."""
    th = x[4:4 + p["n"]]
    return np.column_stack([np.sin(th), np.cos(th)])


def link_tensions(p: dict, x: np.ndarray, u: np.ndarray, theta_dd: np.ndarray) -> np.ndarray:
    """Tension along every link from Newton's law on the masses outboard of it."""
    return np.sum(link_forces(p, x, u, theta_dd) * link_directions(p, x), axis=1)


def tow_tension(p: dict, x: np.ndarray, u: np.ndarray, theta_dd: np.ndarray) -> float:
    """Tension along link 1 from Newton's law on the whole chain."""
    return float(link_tensions(p, x, u, theta_dd)[0])


def energy(p: dict, x: np.ndarray) -> float:
    """Kinetic energy in the aircraft frame plus potential energy (vacuum check)."""
    xa, ha, vx, vh, th, om, l1, l1d = unpack(p, x)
    r = positions(p, xa, ha, th, l1)[1:]
    v = velocities(p, x)[1:] - np.array([vx, vh])
    m = masses(p, l1)
    return float(0.5 * np.sum(m * np.sum(v ** 2, axis=1)) + p["g"] * np.sum(m * r[:, 1]))



def capture(p: dict, x: np.ndarray, m_p: float) -> dict:
    """An impulsive capture of m_p at rest by the tip, by Gauss's principle for impulses
    in Cartesian velocities: the masses' velocities after it are the nearest, in the
    kinetic metric, to their momenta before over their masses after (the tip's shared with
    the payload) that hold every link's length rate (link 1's at l1_dot) and the tow
    point's velocity. The link constraints' multipliers are the tension impulses; the link
    rates after follow from the velocities through the Jacobian dr/dtheta."""
    n = p["n"]
    xa, ha, vx, vh, th, om, l1, l1d = unpack(p, x)
    r, v = positions(p, xa, ha, th, l1), velocities(p, x)
    m = masses(p, l1)
    mass = m.copy()
    mass[-1] += m_p
    target = v[1:] * (m / mass)[:, None]
    e = (r[:-1] - r[1:]) / np.linalg.norm(r[:-1] - r[1:], axis=1)[:, None]  # lower end -> upper end
    A = np.zeros((n, 2 * n))  # row j: (v_j - v_{j-1}) . e_j, the length rate of link j, negated
    b = np.zeros(n)
    for j in range(n):
        A[j, 2 * j:2 * j + 2] = e[j]
        if j > 0:
            A[j, 2 * j - 2:2 * j] = -e[j]
    b[0] = v[0] @ e[0] - l1d
    W = np.diag(np.repeat(mass, 2))
    K = np.block([[W, A.T], [A, np.zeros((n, n))]])
    sol = np.linalg.solve(K, np.concatenate([W @ target.ravel(), b]))
    v_after = sol[:2 * n].reshape(n, 2)
    tension = sol[2 * n:]  # W (v - target) = -A^T sol: link j pulls its lower mass along e_j by -sol_j
    J = np.stack([(positions(p, xa, ha, th + 1j * H * np.eye(n)[k], l1)[1:].imag / H).ravel() for k in range(n)],
                 axis=1)
    still = velocities(p, np.concatenate([x[:4 + n], np.zeros(n), x[4 + 2 * n:]]))[1:].ravel()
    omega = np.linalg.lstsq(J, v_after.ravel() - still, rcond=None)[0]
    return {"omega": omega, "v_before": v[1:], "v_after": v_after, "v_tow": v[0], "impulse_link": -tension,
            "impulse_tow": -tension[0] * e[0], "masses": m}
