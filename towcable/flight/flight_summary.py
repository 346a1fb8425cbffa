"""A guided flight in numbers: what is measured on the truth as it flies (FlightTally) and
how it ended (FlightSummary, what `towcable fly --json` writes; schemas/flight_summary.json)."""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields
from typing import Collection, Sequence

import numpy as np

from towcable.flight.filter_estimate import TipTrack
from towcable.flight.guidance_options import GuidanceOptions
from towcable.flight.replan import Replan, ReplanOutcome
from towcable.problem.scenario import Scenario
from towcable.problem.terrain import ground_height
from towcable.flight.truth_plant import GroundStrike, TargetPass, TruthPlant


@dataclass(frozen=True)
class FlightSummary:
    """How a flight ended: per target whether it was captured, the miss (m; at the pass,
    else the closest approach) and the time (s); the tip's lowest clearance (m), the ground
    strike that ended the flight (when, where, how fast), the flown cost (m^2/s^3), the peak
    tension (N, when, in which link), the re-plans by outcome and their wall times (s), the
    flight's length and its computing time (s); with the filter, its tip's error against the
    truth's; per target whether a safe abort gave it up."""

    scenario: str
    open_loop: bool
    captured: tuple[bool, ...]
    miss_m: tuple[float | None, ...]
    capture_time_s: tuple[float | None, ...]
    min_clearance_m: float | None
    ground_strike: bool
    ground_strike_s: float | None
    J_flown: float
    peak_tension_N: float
    peak_tension_s: float | None
    peak_tension_link: int
    replans: int
    replan_failures: int
    replan_fallbacks: int
    replan_feasible_only: int
    replan_s_median: float | None
    replan_s_p95: float | None
    replan_s_max: float | None
    realtime_ok: bool
    truth_links: int
    flight_s: float
    wall_s: float
    ground_strike_x_m: float | None = None  # the tip where it struck, m (None: no strike)
    ground_strike_h_m: float | None = None
    ground_strike_speed_mps: float | None = None  # its speed there, m/s
    # The filter's tip against the truth's over the flight (None: no filter flew): the largest
    # distance, m, and the largest |error| / its 1-sigma on either axis.
    estimate_tip_error_max_m: float | None = None
    estimate_tip_error_sigma_max: float | None = None
    # Per target: given up by a safe abort (a go-around) before its pass; () in a summary from before aborts.
    aborted: tuple[bool, ...] = ()
    # Per target: given up by a go-around, then aimed at again by a rejoin; () in a summary from before rejoins.
    rejoined: tuple[bool, ...] = ()

    @property
    def all_captured(self) -> bool:
        return all(self.captured)

    def to_dict(self) -> dict:
        return {f.name: list(value) if isinstance(value := getattr(self, f.name), tuple) else value
                for f in fields(self)}

    @classmethod
    def from_dict(cls, d: dict) -> "FlightSummary":
        missing = [f.name for f in fields(cls) if f.name not in d and f.default is MISSING]
        if missing:
            raise ValueError(f"a flight summary needs {', '.join(missing)} (written by another version?)")
        return cls(**{name: tuple(value) if isinstance(value, list) else value for name, value in d.items()})


class FlightTally:
    """What is measured on the truth as the flight goes, at each call of record: the flown
    cost, the peak tension, each target's closest approach, the lowest clearance and the
    logged trajectory rows (in 3-D the tip's y too)."""

    def __init__(self, scenario: Scenario, truth_links: int, truth_states: list[str]):
        spatial = scenario.cable.dims == 3
        self.targets = [(p.x, p.y, p.h) if spatial else (p.x, p.h) for p in scenario.pickup]
        self.ground = ground_height(scenario.terrain, scenario.cable.dims)
        self.axes = 3 if spatial else 2  # the tip's position components
        self.columns = trajectory_columns(truth_states)
        self.sampled = [*tip_position(truth_states), "tension",
                        *[f"tension_link[{j}]" for j in range(1, truth_links + 1)]]
        self.samples: list[np.ndarray] = []
        self.peak_tension = (0.0, math.nan, 0)  # N, s, link
        self.closest = [math.inf] * len(scenario.pickup)
        self.J_flown = 0.0
        self.min_clearance = math.inf
        self.last_control: tuple[float, float] | None = None  # (t s, u_reel m/s^2) at the last record

    def record(self, plant: TruthPlant, u_reel: float, log: bool) -> dict | None:
        """At the plant's time, under the control u_reel (m/s^2): the flown cost since the
        last call, the peak tension, the closest approach to the next target and (log) a
        trajectory row, which it returns by column."""
        if self.last_control is not None:
            t0, u0 = self.last_control
            self.J_flown += 0.5 * (u0 * u0 + u_reel * u_reel) * (plant.t - t0)
        self.last_control = (plant.t, u_reel)
        y = plant.outputs(self.sampled)
        k = self.axes
        links = y[k + 1:]
        link = int(np.argmax(links))
        if links[link] > self.peak_tension[0]:
            self.peak_tension = (float(links[link]), plant.t, link + 1)
        if plant.target < len(self.targets):
            target = self.targets[plant.target]
            self.closest[plant.target] = min(self.closest[plant.target],
                                             math.hypot(*(a - b for a, b in zip(y[:k], target))))
        clearance = y[k - 1] - self.ground(y[0], y[1] if k == 3 else 0.0)
        self.min_clearance = min(self.min_clearance, clearance)
        if not log:
            return None
        self.samples.append(np.concatenate([[plant.t, u_reel, clearance, plant.mass], y[:k + 1], plant.x]))
        return dict(zip(self.columns, map(float, self.samples[-1])))

    def trajectory(self) -> dict[str, list[float]]:
        """The logged rows by column."""
        rows = np.array(self.samples)
        return {name: rows[:, i].tolist() for i, name in enumerate(self.columns)}


def tip_position(truth_states: list[str]) -> list[str]:
    """The tip's position outputs of the truth whose states these are (in 3-D, with y)."""
    return ["x_tip", "y_tip", "h_tip"] if "y_a" in truth_states else ["x_tip", "h_tip"]


def trajectory_columns(truth_states: list[str]) -> list[str]:
    """A flight's trajectory columns: time, u_reel, the tip's clearance, the tip's mass (kg)
    with its payloads, its position, the tow-point tension and the truth's states."""
    return ["time", "u_reel", "clearance", "mass", *tip_position(truth_states), "tension", *truth_states]


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def summarise(scenario: Scenario, options: GuidanceOptions, tally: FlightTally, captures: Sequence[TargetPass],
              strike: GroundStrike | None, replans: Sequence[Replan], wall_s: float,
              track: TipTrack | None = None, aborted: Collection[int] = (),
              rejoined: Collection[int] = ()) -> FlightSummary:
    """The flight's summary from its tally, the targets passed, the ground strike (None:
    none), the re-plans recorded (every one attempted: "committed" ones are not recorded)
    the filter's tip track (None: no filter flew), the targets given up and those aimed at
    again by a rejoin after a go-around."""
    passed = {c.target: c for c in captures}
    attempted = [replan for replan in replans if replan.outcome != ReplanOutcome.ABORTED]  # a go-around solves none
    walls = [replan.wall_s for replan in attempted if replan.outcome != ReplanOutcome.REJOINED]  # its own budget
    targets = range(len(scenario.pickup))
    return FlightSummary(
        scenario=scenario.name,
        open_loop=options.open_loop,
        captured=tuple(bool(k in passed and passed[k].captured) for k in targets),
        miss_m=tuple(passed[k].miss_m if k in passed else tally.closest[k] for k in targets),
        capture_time_s=tuple(passed[k].time_s if k in passed else None for k in targets),
        min_clearance_m=tally.min_clearance,
        ground_strike=strike is not None,
        ground_strike_s=None if strike is None else strike.time_s,
        J_flown=tally.J_flown,
        peak_tension_N=tally.peak_tension[0],
        peak_tension_s=tally.peak_tension[1],
        peak_tension_link=tally.peak_tension[2],
        replans=len(attempted),
        replan_failures=sum(replan.outcome == ReplanOutcome.FAILED for replan in attempted),
        replan_fallbacks=sum(replan.outcome == ReplanOutcome.FALLBACK for replan in attempted),
        replan_feasible_only=sum(replan.outcome == ReplanOutcome.FEASIBLE for replan in attempted),
        replan_s_median=_percentile(walls, 50),
        replan_s_p95=_percentile(walls, 95),
        replan_s_max=max(walls, default=math.nan),
        realtime_ok=all(w <= options.replan_every_s for w in walls),
        truth_links=options.truth_links,
        flight_s=float(tally.samples[-1][0]) if tally.samples else 0.0,
        wall_s=wall_s,
        ground_strike_x_m=None if strike is None else strike.x_m,
        ground_strike_h_m=None if strike is None else strike.h_m,
        ground_strike_speed_mps=None if strike is None else strike.speed_mps,
        estimate_tip_error_max_m=None if track is None else track.error_max_m,
        estimate_tip_error_sigma_max=None if track is None else track.error_sigma_max,
        aborted=tuple(k in aborted for k in targets),
        rejoined=tuple(k in rejoined for k in targets),
    )
