"""The safe abort of a pickup (a go-around): when to give up the current target (Abort says
why) and the go-around flown instead (go_around): the reel brought back to the towed length
the flight started from, at the winch's limits (its acceleration halved while the predicted
tensions leave their bounds), then held. The towed equilibrium at that length is where the
flight began, clear of the terrain; the go-around's states are the planner's prediction, so
its record says what tip clearance and peak tension the planner's model expects."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from towcable.fmi.integrator import ControlTable
from towcable.flight.planner import Planner
from towcable.optimizer.plan import PhasePlan, Plan

GO_AROUND_HOLD_S = 5.0  # the reel held at the towed length this long after it gets there
NODES_PER_SEGMENT = 4  # the predicted states per segment of constant reel acceleration
GO_AROUND_HALVINGS = 4  # the reel acceleration is halved at most this often to keep the tensions in bounds
ABORT_REASONS = ("failures", "clearance", "last-safe", "unsafe-plan")


@dataclass(frozen=True)
class Abort:
    """Why a pickup was given up: the reason (ABORT_REASONS), the consecutive failed re-plans,
    the best plan's predicted tip clearance above terrain + terrain.clearance (m; None: no
    plan) and the margin it was held to (m); on the go-around, the lowest tip height above
    the terrain the planner's model expects (m), its highest link tension (N) and the reel
    acceleration flown (m/s^2)."""

    reason: str
    failures: int
    predicted_clearance_m: float | None
    margin_m: float | None
    go_around_clearance_m: float | None = None
    go_around_peak_tension_N: float | None = None
    go_around_u_reel_mps2: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Abort":
        return cls(**d)


def reel_in_profile(l1: float, l1_dot: float, l1_target: float, accel: float,
                    rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The fastest reel-in profile (|u| <= accel m/s^2, |reel rate| <= rate m/s) from length
    l1 (m) and rate l1_dot (m/s) to l1_target at rest: its switch times from 0 (s) and the
    constant u_reel between them (m/s^2). It never reels out: a cable already no longer than
    the target, or reeling in too fast to stop at it, is stopped at once (the cable ends
    shorter, the tip higher)."""
    d, w0 = l1 - l1_target, -l1_dot  # the length to reel in and the rate of reeling in
    if d <= 0.0 or (w0 > 0.0 and d < w0 * w0 / (2.0 * accel)):
        return np.array([0.0, abs(w0) / accel]), np.array([math.copysign(accel, w0)])
    peak = min(rate, math.sqrt(accel * d + 0.5 * w0 * w0))
    cruise = (d - (2.0 * peak * peak - w0 * w0) / (2.0 * accel)) / peak if peak > 0.0 else 0.0
    durations = np.array([(peak - w0) / accel, max(cruise, 0.0), peak / accel])
    return np.concatenate([[0.0], np.cumsum(durations)]), np.array([-accel, 0.0, accel])


@dataclass(frozen=True)
class GoAround:
    """A go-around's plan, its highest predicted link tension (N) and its reel acceleration (m/s^2)."""

    plan: Plan
    peak_tension_N: float
    u_reel_mps2: float


def go_around(planner: Planner, x: np.ndarray, t0: float, mass: float, wind_mps: float, l1_target: float,
              limits: tuple[float, float], tension_bounds: tuple[float, float]) -> GoAround:
    """The go-around from state x at t0 (s) (see reel_back) within the limits (reel
    acceleration m/s^2, reel rate m/s), its acceleration halved, at most GO_AROUND_HALVINGS
    times, while the link tensions predicted at its nodes (each segment's ends) leave
    tension_bounds (N): the gentlest tried if none keeps within them."""
    accel, rate = limits
    for halving in range(GO_AROUND_HALVINGS + 1):
        plan = reel_back(planner, x, t0, mass, wind_mps, l1_target, (accel, rate))
        phase = plan.phases[0]
        tensions = np.array([planner.tensions(xk, float(uk), mass, wind_mps) for k, uk in enumerate(phase.u[:, 0])
                             for xk in phase.x[k:k + 2]])  # each segment at both its ends, under its own u_reel
        if (tension_bounds[0] <= tensions.min() and tensions.max() <= tension_bounds[1]) or halving == GO_AROUND_HALVINGS:
            return GoAround(plan, float(tensions.max()), accel)
        accel *= 0.5


def reel_back(planner: Planner, x: np.ndarray, t0: float, mass: float, wind_mps: float, l1_target: float,
              limits: tuple[float, float]) -> Plan:
    """The reel from state x at t0 (s) back to l1_target (m) within the limits (reel
    acceleration m/s^2, reel rate m/s), then held for GO_AROUND_HOLD_S; its states
    predicted on the planner's model for the tip mass (kg) in the uniform extra wind (m/s)."""
    names = planner.state_names
    times, u = reel_in_profile(float(x[names.index("l1")]), float(x[names.index("l1_dot")]), l1_target, *limits)
    t, u = t0 + np.append(times, times[-1] + GO_AROUND_HOLD_S), np.append(u, 0.0)
    kept = np.append(np.diff(t) > 1e-9, True)  # the segments of no length dropped
    t, u = t[kept], u[kept[:-1]]
    node_t = np.unique(np.concatenate([np.linspace(a, b, NODES_PER_SEGMENT + 1) for a, b in zip(t[:-1], t[1:])]))
    table = ControlTable(("u_reel",), t, u[:, None], constant=True)
    states = [x]
    for a, b in zip(node_t[:-1], node_t[1:]):
        states.append(planner.predict(states[-1], table, float(a), float(b), mass, wind_mps))
    node_u = u[np.searchsorted(t, node_t[:-1], side="right") - 1]
    return Plan((PhasePlan(node_t, np.array(states), node_u[:, None]),), "constant", None, ("u_reel",))
