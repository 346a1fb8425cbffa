"""How a guided flight's loop runs (GuidanceOptions): the re-plan cadence and latency, the
budgets, the truth cable, the capture radius, the measurement noise and the estimator. Light to import:
the CLI takes its options' defaults from here."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

# The end game's default re-plan interval, s: in the paper's head gust faster re-plans catch the tip's
# sink and keep it higher above the ground, but below this more of them fall back to the closest plan
# and the first miss grows again (docs/benchmarks.md, "Guidance").
END_GAME_EVERY_S = 0.15
REPLAN_TIMINGS = ("wall", "latency")
ESTIMATORS = ("truth-map", "ekf")
GNSS_PRESETS = ("standard", "rtk")
UNBOUNDED = ("u_reel_max_mps2", "reel_rate_max_mps", "capture_sink_max_mps")  # limits that may be infinite


@dataclass(frozen=True)
class GuidanceOptions:
    """How the loop runs. latency_s None: half of replan_every_s."""

    replan_every_s: float = 0.5
    # The re-plan interval within END_GAME_S of a capture (None: END_GAME_EVERY_S, or replan_every_s
    # if shorter): there the wind's change shows in the miss and the clearance within a second. Its
    # latency is at most this interval.
    end_game_every_s: float | None = None
    truth_links: int = 20
    capture_radius_m: float = 1.5
    open_loop: bool = False
    latency_s: float | None = None
    replan_intervals: int = 10  # shooting intervals per phase of a re-plan (0: the scenario's)
    # The winch's reel acceleration at most in every plan, m/s^2 (or the scenario's solver.u_reel_max if
    # smaller): near a capture, a short phase could otherwise demand any acceleration.
    u_reel_max_mps2: float = 10.0
    reel_rate_max_mps: float = math.inf  # the winch's reel rate at most in every plan, m/s (or the scenario's)
    # The tip's sink rate just before each capture at most in every plan, m/s (or the scenario's
    # pickup.max_sink_rate): a tip that meets its target sinking sinks on under the payload's weight.
    capture_sink_max_mps: float = math.inf
    replan_iterations: int = 40  # the hard re-plan's IPOPT budget
    fallback_iterations: int = 40  # the fallback's
    noise_m: float = 0.0  # standard deviation of the measured positions of the truth masses, m
    noise_mps: float = 0.0  # and of their velocities, m/s
    noise_seed: int = 0
    # How a re-plan's compute time is counted. "wall": as measured on this machine (the solve is
    # capped by the latency, and its plan takes over after its wall time); "latency": as the latency
    # exactly, the solve capped by the iteration budgets alone (a flight computer that does them in
    # that time): the same flight on any machine, at any load.
    replan_timing: str = "wall"
    # What the planner is handed. "ekf" (the default): the sensors (sensors.default_suite, the tip's
    # GNSS of preset `gnss`, seeded by noise_seed) fused by the extended Kalman filter on the planner's
    # model (filter_estimate.py), noise_m and noise_mps unused; "truth-map": what no flight has, the
    # truth's state with the noise above mapped onto the planner's coordinates, and a wind fitted to how
    # it moves (estimate.py), for studies of the planner apart from the estimate.
    estimator: str = "ekf"
    gnss: str = "rtk"
    gnss_noise: tuple[float, float] | None = None  # the tip GNSS's 1-sigma (m, m/s) in place of its preset's
    # With the filter: the aircraft's air-data wind (sensors.air_data) binned along its track into a wind
    # table that the filter's model and every plan hold on top of the uniform wind (wind_preview.py).
    wind_preview: bool = True
    # In the end game the planner keeps the wind it entered it with (its 1-sigma too), until the
    # capture or until the flown plan's capture leaves END_GAME_S: there the filter's uniform wind
    # swings with the tip's local air (a gust's edge under the tip, the capture's mass), and re-plans
    # chasing it stop short of their budget (docs/guidance.md, "The end game").
    end_game_wind_hold: bool = True
    # The safe abort (a go-around, towcable.flight.abort): the pickup is given up after this many
    # consecutive failed re-plans (0: never) once in the end game (before it, the flown plan still
    # leads to the target and a failed re-plan hands its iterate on), or when the best plan's predicted
    # tip clearance above terrain + terrain.clearance less the margin is negative. The margin:
    # abort_margin_m (None: no clearance check), plus abort_sigmas times the filter's tip-height
    # 1-sigma when the filter flies. last_safe_go_around: after any failed re-plan, the pickup is given
    # up if a go-around begun now keeps the tip above the terrain (by that sigma margin) and one begun
    # a re-plan later would not: the last re-plan from which it goes around safely.
    abort_after_failures: int = 3
    abort_margin_m: float | None = None
    abort_sigmas: float = 3.0
    last_safe_go_around: bool = True

    def __post_init__(self) -> None:
        checks = [("replan_every_s", self.replan_every_s, 0.05, 10.0), ("truth_links", self.truth_links, 2, 30),
                  ("capture_radius_m", self.capture_radius_m, 0.01, 50.0), ("replan_iterations",
                  self.replan_iterations, 1, 1000), ("fallback_iterations", self.fallback_iterations, 1, 1000),
                  ("noise_m", self.noise_m, 0.0, 100.0), ("noise_mps", self.noise_mps, 0.0, 100.0),
                  ("u_reel_max_mps2", self.u_reel_max_mps2, 0.1, math.inf),
                  ("reel_rate_max_mps", self.reel_rate_max_mps, 0.01, math.inf),
                  ("capture_sink_max_mps", self.capture_sink_max_mps, 0.01, math.inf), ("replan_intervals",
                  self.replan_intervals, 0, 1000), ("abort_after_failures", self.abort_after_failures, 0, 1000),
                  ("abort_sigmas", self.abort_sigmas, 0.0, 10.0)]
        if self.replan_timing not in REPLAN_TIMINGS:
            raise ValueError(f"replan_timing = {self.replan_timing!r}: allowed are {', '.join(REPLAN_TIMINGS)}")
        for name, value, allowed in (("estimator", self.estimator, ESTIMATORS), ("gnss", self.gnss, GNSS_PRESETS)):
            if value not in allowed:
                raise ValueError(f"{name} = {value!r}: allowed are {', '.join(allowed)}")
        if self.gnss_noise is not None and not (len(self.gnss_noise) == 2 and all(
                math.isfinite(v) and 0.0 < v <= 100.0 for v in self.gnss_noise)):
            raise ValueError(f"gnss_noise = {self.gnss_noise}: allowed position and velocity 1-sigma in (0, 100] m "
                             "and m/s")
        if self.noise_seed < 0:
            raise ValueError(f"noise_seed = {self.noise_seed}: allowed range is [0, 2^63)")
        if self.latency_s is not None:
            checks.append(("latency_s", self.latency_s, 0.0, self.replan_every_s))
        if self.abort_margin_m is not None:
            checks.append(("abort_margin_m", self.abort_margin_m, -100.0, 100.0))
        if self.end_game_every_s is not None:
            checks.append(("end_game_every_s", self.end_game_every_s, 0.05, self.replan_every_s))
        for name, value, lo, hi in checks:
            if not (lo <= value <= hi):
                raise ValueError(f"{name} = {value:g}: allowed range is [{lo:g}, {hi:g}]")

    @property
    def latency(self) -> float:
        """A re-plan's latency before the end game, s."""
        return 0.5 * self.replan_every_s if self.latency_s is None else self.latency_s

    def cadence(self, end_game: bool) -> tuple[float, float]:
        """The re-plan interval and latency, s, in the end game or before it."""
        if not end_game:
            return self.replan_every_s, self.latency
        every = min(END_GAME_EVERY_S, self.replan_every_s) if self.end_game_every_s is None else self.end_game_every_s
        return every, min(self.latency, every)

    def compute_s(self, wall_s: float, latency: float) -> float:
        """The flight time a re-plan of this wall time took, s (see replan_timing)."""
        return max(latency, wall_s) if self.replan_timing == "wall" else latency

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "GuidanceOptions":
        """The options as to_dict gave them; a limit logged as null (JSON has no infinity) is none."""
        values = {k: math.inf if v is None and k in UNBOUNDED else v for k, v in d.items()}
        if values.get("gnss_noise") is not None:
            values["gnss_noise"] = tuple(values["gnss_noise"])
        return cls(**values)
