"""The steady orbit: the cable settled under an aircraft circling a target in still air.

In a steady left turn at speed V and radius R the cable turns with the aircraft at
V / R, its shape still in the turning frame once the pendulum swings of the roll-in have
died out in the air's drag. The tip then circles the orbit's centre at a radius of its own,
smaller than R when the turn is slow against the cable's swing, larger when the tip is
flung out, and how still it hangs is that radius and the tip's ground speed. The settled
state is found by flying the model's orbit, a turn at a time, from the straight towed
equilibrium until the tip's radius changes by less than ORBIT_TOLERANCE_M in a turn."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from towcable.fmi.integrator import ControlTable, integrate
from towcable.model.cable3d_fmu import Cable3dFMU
from towcable.problem.pickup import held_inputs
from towcable.problem.scenario import Scenario, ScenarioError, orbit_bank_deg

ORBIT_TOLERANCE_M = 1e-3  # the tip's radius about the centre changing less than this over a turn: settled
MAX_TURNS = 60  # turns flown at most before the orbit is declared unsettled
RTOL = 1e-9  # of the orbit's integration: the settled state starts a plan


@dataclass(frozen=True)
class SteadyOrbit:
    """The settled orbit: the aircraft's circle and the tip's, m, m/s, s and N."""

    radius_m: float  # the aircraft's orbit
    bank_deg: float
    period_s: float
    tip_radius_m: float  # the tip's distance from the orbit's centre
    tip_speed_mps: float  # the tip's ground speed
    tip_height_m: float
    tension_N: float  # at the tow point
    settle_s: float  # flown until settled
    turns: int
    state: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)  # the settled state

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k != "state"}

    @classmethod
    def from_dict(cls, d: dict) -> "SteadyOrbit":
        return cls(**d)


def steady_orbit(fmu: Cable3dFMU, scenario: Scenario) -> SteadyOrbit:
    """The orbit of the scenario's aircraft settled from the model's start (its straight
    towed equilibrium on the orbit, due south of the target), flown a turn at a time.
    Raises ScenarioError if it has not settled within MAX_TURNS."""
    a, centre = scenario.aircraft, np.array([scenario.pickup[0].x, scenario.pickup[0].y])
    period = 2.0 * math.pi * a.orbit_radius / a.speed
    u = held_inputs(scenario, fmu)
    reel = ControlTable(("u_reel",), np.array([0.0, period]), np.zeros((2, 1)))
    x, radius = fmu.x0.copy(), math.inf
    for turn in range(1, MAX_TURNS + 1):
        x = integrate(fmu, x, np.array([0.0, period]), reel, u, RTOL)[0][-1]
        tip = fmu.tip(x, u)
        before, radius = radius, float(np.hypot(tip["x_tip"] - centre[0], tip["y_tip"] - centre[1]))
        if abs(radius - before) < ORBIT_TOLERANCE_M:
            return SteadyOrbit(a.orbit_radius, orbit_bank_deg(scenario), period, radius,
                               float(math.hypot(tip["vx_tip"], tip["vy_tip"])), tip["h_tip"],
                               float(fmu.outputs_at(x, u, ["tension"])[0]), turn * period, turn, x)
    raise ScenarioError(f"aircraft.orbit_radius = {a.orbit_radius:g} m: the cable settles into no steady orbit within "
                        f"{MAX_TURNS} turns ({MAX_TURNS * period:.0f} s; the tip's radius still changed by "
                        f"{abs(radius - before):.3g} m in the last)")
