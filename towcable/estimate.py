"""The state estimate of a guided flight: the truth cable's state mapped onto the planner's
coordinates. The planner's nodes sit at material coordinates (unstretched arc length from
the tow point) l1, l1 + l, ..., l1 + (n-1) l; the truth's masses at l1, l1 + l', ...
Positions and velocities are interpolated linearly in material coordinate between the
truth masses at the planner's nodes; each planner link's angle is that of the chord
between its end nodes, and its rate the chord's rate of turn."""

from __future__ import annotations

import numpy as np

AIRCRAFT = ("x_a", "h_a", "vx_a", "vh_a")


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
    links (2..n of length planner_l), the reeled first link shared."""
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
