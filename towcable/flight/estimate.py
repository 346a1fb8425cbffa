"""The estimates of a guided flight: the truth cable's state, measured, mapped onto the
planner's coordinates (StateEstimator), and the wind the planner assumes, fitted to how
that estimate moves (WindFit).

The planner's nodes sit at material coordinates (unstretched arc length from the tow
point) l1, l1 + l, ..., l1 + (n-1) l; the truth's masses at l1, l1 + l', ... Positions and
velocities are interpolated linearly in material coordinate between the truth masses at
the planner's nodes; each planner link's angle is that of the chord between its end
nodes, and its rate the chord's rate of turn. In three dimensions the chord gives both
of the link's angles (theta in the vertical x-h plane, phi out of it) and the rotational
part of its rate both of their rates, and the tow point's velocity its ground speed and
track."""

from __future__ import annotations

import numpy as np

from towcable.fmi.integrator import ControlTable
from towcable.flight.guidance_options import GuidanceOptions
from towcable.flight.planner import Planner
from towcable.problem.scenario import Scenario
from towcable.flight.truth_plant import Measurement, truth_parameters

AIRCRAFT = ("x_a", "h_a", "vx_a", "vh_a")
WIND_STEP_MPS = 1.0  # the wind fit's finite-difference step
WIND_GAIN = 0.5  # the share of the last interval's wind correction taken
WIND_MAX_MPS = 40.0  # the planner model's range of wind (variables.toml plan_range)


def _nodes(values: dict, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n + 1, 2) and velocities of the tow point and the n masses."""
    r = np.array([[values["x_a"], values["h_a"]]] + [[values[f"x[{j}]"], values[f"h[{j}]"]] for j in range(1, n + 1)])
    v = np.array([[values["vx_a"], values["vh_a"]]] + [[values[f"vx[{j}]"], values[f"vh[{j}]"]]
                                                       for j in range(1, n + 1)])
    return r, v


def planner_state(truth: dict, truth_links: int, truth_l: float, planner_links: int, planner_l: float,
                  planner_states: list[str]) -> np.ndarray:
    """The planner's state vector (in the order of planner_states) from the truth's states
    by name: a cable of truth_links links (2..n of length truth_l) onto planner_links
    links (2..n of length planner_l), the reeled first link shared; a planner in three
    dimensions (its states have psi_a) from a truth in three."""
    if "psi_a" in planner_states:
        return _spatial_state(truth, truth_links, truth_l, planner_links, planner_l, planner_states)
    l1 = truth["l1"]
    r, v = _nodes(truth, truth_links)
    s_truth = np.concatenate([[0.0], l1 + truth_l * np.arange(truth_links)])
    s_plan = np.concatenate([[0.0], l1 + planner_l * np.arange(planner_links)])
    if s_plan[-1] > s_truth[-1] * (1 + 1e-9):
        raise ValueError(f"the planner's cable ({s_plan[-1]:.3f} m) is longer than the truth's ({s_truth[-1]:.3f} m)")
    R = np.column_stack([np.interp(s_plan, s_truth, r[:, k]) for k in range(2)])
    V = np.column_stack([np.interp(s_plan, s_truth, v[:, k]) for k in range(2)])
    d, dv = R[:-1] - R[1:], V[:-1] - V[1:]  # each link's chord, upper end minus lower end
    theta = np.arctan2(d[:, 0], d[:, 1])  # from the downward vertical, positive trailing
    e_perp = np.column_stack([np.cos(theta), -np.sin(theta)])
    omega = np.sum(e_perp * dv, axis=1) / np.hypot(d[:, 0], d[:, 1])
    values = {**{name: truth[name] for name in (*AIRCRAFT, "l1", "l1_dot")}}
    values.update({f"theta[{j + 1}]": theta[j] for j in range(planner_links)})
    values.update({f"omega[{j + 1}]": omega[j] for j in range(planner_links)})
    return np.array([values[name] for name in planner_states])


def _chords(truth: dict, truth_links: int, truth_l: float, planner_links: int,
            planner_l: float) -> tuple[np.ndarray, np.ndarray]:
    """In 3-D, each planner link's chord (upper end less lower, x y h; m) and its rate (m/s)."""
    s_truth = np.concatenate([[0.0], truth["l1"] + truth_l * np.arange(truth_links)])
    s_plan = np.concatenate([[0.0], truth["l1"] + planner_l * np.arange(planner_links)])
    if s_plan[-1] > s_truth[-1] * (1 + 1e-9):
        raise ValueError(f"the planner's cable ({s_plan[-1]:.3f} m) is longer than the truth's ({s_truth[-1]:.3f} m)")
    nodes = [[truth[f"{c}_a"]] + [truth[f"{c}[{j}]"] for j in range(1, truth_links + 1)]
             for c in ("x", "y", "h", "vx", "vy", "vh")]
    at = np.column_stack([np.interp(s_plan, s_truth, along) for along in nodes])
    return at[:-1, :3] - at[1:, :3], at[:-1, 3:] - at[1:, 3:]


def _spatial_state(truth: dict, truth_links: int, truth_l: float, planner_links: int, planner_l: float,
                   planner_states: list[str]) -> np.ndarray:
    """planner_state for a 3-D planner: each link's direction e = (cos phi sin theta,
    -sin phi, cos phi cos theta) the chord's, and its rates from the chord's rate of turn
    de/dt = e_theta omega + e_phi omega_phi, the two partials orthogonal (|e_theta| = cos phi)."""
    d, dd = _chords(truth, truth_links, truth_l, planner_links, planner_l)
    length = np.linalg.norm(d, axis=1)
    e = d / length[:, None]
    theta, phi = np.arctan2(e[:, 0], e[:, 2]), np.arctan2(-e[:, 1], np.hypot(e[:, 0], e[:, 2]))
    turn = (dd - e * np.sum(e * dd, axis=1)[:, None]) / length[:, None]
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    e_theta = np.column_stack([cp * ct, np.zeros_like(cp), -cp * st])
    e_phi = np.column_stack([-sp * st, -cp, -sp * ct])
    values = {name: truth[name] for name in ("x_a", "y_a", "h_a", "vh_a", "l1", "l1_dot")}
    values.update(V_a=float(np.hypot(truth["vx_a"], truth["vy_a"])), psi_a=float(np.arctan2(truth["vy_a"], truth["vx_a"])))
    rates = (np.sum(turn * e_theta, axis=1) / cp**2, np.sum(turn * e_phi, axis=1))
    for name, column in (("theta", theta), ("phi", phi), ("omega", rates[0]), ("omega_phi", rates[1])):
        values.update({f"{name}[{j + 1}]": float(column[j]) for j in range(planner_links)})
    return np.array([values[name] for name in planner_states])


class StateEstimator:
    """The flight's sensors and state estimate: the truth's states measured, each mass's
    position and velocity (in 3-D, y and vy too) with Gaussian noise (options.noise_m, m;
    noise_mps, m/s; seeded by options.noise_seed), and mapped onto the planner's state
    (planner_state)."""

    def __init__(self, scenario: Scenario, options: GuidanceOptions, truth_states: list[str],
                 planner_states: list[str]):
        self.links, self.truth_l = options.truth_links, truth_parameters(scenario, options.truth_links)["l"]
        self.planner_links, self.planner_l = scenario.cable.n_links, scenario.cable.link_length
        self.truth_states, self.planner_states = truth_states, planner_states
        self.rng = np.random.default_rng(options.noise_seed)
        axes = "xyh" if scenario.cable.dims == 3 else "xh"
        sigmas = [(c, options.noise_m) for c in axes] + [(f"v{c}", options.noise_mps) for c in axes]
        self.noise = [([truth_states.index(f"{name}[{j}]") for j in range(1, self.links + 1)], sigma)
                      for name, sigma in sigmas if sigma > 0]
        self.tip = [truth_states.index(f"{name}[{self.links}]") for name, _ in sigmas]  # the last mass

    def estimate(self, truth_x: np.ndarray) -> np.ndarray:
        """The planner's state from the truth's state vector, measured with the noise."""
        return self._mapped(self._noisy(truth_x))

    def measure(self, truth_x: np.ndarray) -> Measurement:
        """The truth's state measured once: the planner's state from it, and the tip (the
        last mass) as measured."""
        x = self._noisy(truth_x)
        return Measurement(self._mapped(x), x[self.tip])

    def _noisy(self, truth_x: np.ndarray) -> np.ndarray:
        """The truth's state vector as the sensors read it."""
        x = np.array(truth_x, dtype=float)
        for idx, sigma in self.noise:
            x[idx] += self.rng.normal(0.0, sigma, self.links)
        return x

    def _mapped(self, x: np.ndarray) -> np.ndarray:
        return planner_state(dict(zip(self.truth_states, x)), self.links, self.truth_l, self.planner_links,
                             self.planner_l, self.planner_states)


class WindFit:
    """The uniform wind (m/s, on top of the planner's nominal one) that best explains how
    the estimate moved between re-plans: the planner's prediction over that interval from
    the last estimate under the control flown, against the estimate now (the model's tips
    compared, so the geometric offset cancels), by least squares in the wind, moved towards
    by WIND_GAIN. Across a capture it is left as it is."""

    def __init__(self, planner: Planner):
        self.planner = planner
        self.mps = 0.0
        self.last: tuple[float, np.ndarray, int] | None = None  # (t, estimate, target) at the last update
        self.applied: list[tuple[float, float]] = []  # (t s, u_reel m/s^2) flown since then

    def flown(self, t: float, u_reel: float) -> None:
        """The control flown at time t (s): what the next update predicts with."""
        self.applied.append((t, u_reel))

    def update(self, t: float, x_hat: np.ndarray, target: int, mass: float) -> None:
        """The fit at time t (s) to the estimate x_hat, the tip before `target` carrying
        `mass` (kg)."""
        last, applied = self.last, self.applied
        self.last, self.applied = (t, x_hat, target), applied[-1:]
        if last is None or last[2] != target or len(applied) < 2 or t - last[0] < 1e-6:
            return
        times, u = np.array(applied).T
        table = ControlTable(("u_reel",), times, u[:, None])
        w = self.mps
        tips = [self.planner.tip_motion(self.planner.predict(last[1], table, last[0], t, mass, wind), mass)
                for wind in (w, w + WIND_STEP_MPS)]
        axes = len(tips[0]) // 2  # positions, then velocities (x, h; in 3-D x, y, h)
        weight = np.concatenate([np.ones(axes), np.full(axes, t - last[0])])
        sensitivity = (tips[1] - tips[0]) / WIND_STEP_MPS * weight
        innovation = (self.planner.tip_motion(x_hat, mass) - tips[0]) * weight
        dw = float(sensitivity @ innovation / max(sensitivity @ sensitivity, 1e-12))
        self.mps = float(np.clip(w + WIND_GAIN * dw, -WIND_MAX_MPS, WIND_MAX_MPS))
