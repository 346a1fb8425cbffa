"""Monte Carlo flights: N flights over seeds, each open loop and closed loop through its
own wind (Dryden turbulence from the seed and, optionally, the paper's gust of an
amplitude and a position and a steady along-track wind drawn from given ranges), on its own
truth (physical keys drawn about the plan's, optionally) and with its own sensor noise (the
seed's), with a row per flight, the miss
distribution, the tip paths of all flights and percentiles. The flights are tasks on a
Dask cluster (towcable.base.cluster); each one's result is a file of its own, written by the
client when it ends, so an interrupted campaign resumes where it stopped."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np
from distributed import as_completed

from towcable.base import cluster
from towcable.logs import runlog
from towcable.flight.actual_wind import GUST_MAX_MPS, ActualWind, numbers
from towcable.flight.flight_summary import FlightSummary
from towcable.fmu_build import build_elastic_fmu, build_fmu
from towcable.flight.guidance import GuidanceOptions, fly
from towcable.flight.truth_plant import check_truth_key
from towcable.problem.paper import GUST_X_M
from towcable.problem.scenario import Scenario

LOOPS = ("open", "closed")
TIP_EVERY = 4  # of the 20 Hz truth samples, every this many are kept for the paths figure
GUST_X_MAX_M = 1e6  # where a drawn gust may start, either side of x = 0: beyond, no flight meets it
RANGE_BOUNDS = {"gust_range": (GUST_MAX_MPS, "m/s"), "gust_x_range": (GUST_X_MAX_M, "m"),
                "steady_range": (GUST_MAX_MPS, "m/s")}  # |low|, |high| at most
SPREAD_MAX = 0.9  # a truth key's relative spread at most: the drawn value keeps its sign


def check_spread(spread: tuple[tuple[str, float], ...], name: str = "truth_spread") -> None:
    """Refuses, by `name`, a truth spread that is not (key, fraction) pairs of distinct
    physical truth keys (truth_plant.TRUTH_KEYS), each fraction in (0, SPREAD_MAX]."""
    keys = [key for key, _ in spread]
    if len(set(keys)) != len(keys):
        raise ValueError(f"{name}: a key is given twice ({', '.join(keys)})")
    for key, fraction in spread:
        check_truth_key(key)
        if not (math.isfinite(fraction) and 0.0 < fraction <= SPREAD_MAX):
            raise ValueError(f"{name} {key} = {fraction:g}: allowed range is (0, {SPREAD_MAX:g}] (a fraction of the "
                             "plan's value)")


def check_range(field: str, r: tuple[float, ...] | None, name: str | None = None) -> None:
    """Refuses, by `name` (default: the field's), a range of the Campaign's `field` that is not
    (low, high) with low <= high, both finite and within RANGE_BOUNDS."""
    if r is None:
        return
    bound, unit = RANGE_BOUNDS[field]
    if not (len(r) == 2 and all(math.isfinite(v) and abs(v) <= bound for v in r) and r[0] <= r[1]):
        raise ValueError(f"{name or field} = {numbers(r)}: allowed LO,HI with LO <= HI, both in "
                         f"[-{bound:g}, {bound:g}] {unit}")


@dataclass(frozen=True)
class Campaign:
    """The flights: seeds seed0 .. seed0 + flights - 1; gust_range (m/s), gust_x_range
    (m, where the paper's gust starts, as long as its span paper.GUST_X_M) and steady_range
    (m/s, a steady wind along +x) drawn uniformly per flight when given (else none, and
    where the paper's starts); truth_spread: (key, fraction) pairs, each truth key drawn
    uniformly within that fraction of the planning scenario's value, apart for each flight."""

    flights: int
    turbulence: str = "moderate"
    seed0: int = 0
    gust_range: tuple[float, float] | None = None
    gust_x_range: tuple[float, float] | None = None
    steady_range: tuple[float, float] | None = None
    truth_spread: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        if not 1 <= self.flights <= 100_000:
            raise ValueError(f"flights = {self.flights}: allowed range is [1, 100000]")
        if not 0 <= self.seed0 <= 2**63 - self.flights:
            raise ValueError(f"seed = {self.seed0}: allowed range is [0, 2^63 - {self.flights}] for {self.flights} "
                             f"flights (their seeds run from seed to seed + {self.flights - 1}, each in [0, 2^63))")
        for name in RANGE_BOUNDS:
            check_range(name, getattr(self, name))
        check_spread(self.truth_spread)

    def check(self, scenario: Scenario, name: str = "gust_range") -> None:
        """Refuses, by `name`, drawn gusts that the scenario's own wind pulse would clash with
        (the truth FMU has one pulse), before anything is flown or written."""
        if scenario.wind.pulse_amplitude and self.gust_range and any(self.gust_range):
            raise ValueError(f"{name}: the scenario already has a wind pulse (wind.pulse_amplitude); the drawn "
                             "gusts would replace it")

    def wind(self, k: int) -> ActualWind:
        """Flight k's wind."""
        seed = self.seed0 + k
        rng = np.random.default_rng([seed, 1])
        gust = float(rng.uniform(*self.gust_range)) if self.gust_range else 0.0
        x0 = float(rng.uniform(*self.gust_x_range)) if self.gust_x_range else GUST_X_M[0]
        steady = float(rng.uniform(*self.steady_range)) if self.steady_range else 0.0
        return ActualWind(gust=gust, gust_x=(x0, x0 + GUST_X_M[1] - GUST_X_M[0]), turbulence=self.turbulence,
                          seed=seed, steady=(steady, 0.0))

    def truth(self, k: int, scenario: Scenario) -> dict[str, float]:
        """Flight k's truth keys (truth_spread), each the scenario's value by a factor drawn
        within its fraction of 1 (pickup.payload_mass: every pickup's by one factor)."""
        rng = np.random.default_rng([self.seed0 + k, 2])
        drawn: dict[str, float] = {}
        for key, fraction in self.truth_spread:
            drawn.update(_scaled(scenario, key, 1.0 + float(rng.uniform(-fraction, fraction))))
        return drawn


def _scaled(scenario: Scenario, key: str, factor: float) -> dict[str, float]:
    """The dotted key(s) of `key` at the scenario's values times factor."""
    raw = scenario.to_dict()
    parts = key.split(".")
    if parts[0] != "pickup":
        return {key: raw[parts[0]][parts[1]] * factor}
    indices = [int(parts[1])] if len(parts) == 3 else range(len(raw["pickup"]))
    return {f"pickup.{i}.{parts[-1]}": raw["pickup"][i][parts[-1]] * factor for i in indices}


def _flight_path(out: Path, k: int, loop: str) -> Path:
    return out / "flights" / f"{k:05d}_{loop}.json"


def _write_atomically(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial")
    partial.write_text(json.dumps(runlog.json_safe(data)))
    os.replace(partial, path)


def _claim(out: Path, settings: dict) -> None:
    """Marks the folder as this campaign's, or checks that it is."""
    path = out / "campaign.json"
    settings = json.loads(json.dumps(runlog.json_safe(settings)))
    if path.is_file():
        if json.loads(path.read_text()) != settings:
            raise ValueError(f"{out} holds the flights of another campaign (see {path}): give another --out")
        return
    _write_atomically(path, settings)


def run(scenario: Scenario, campaign: Campaign, options: GuidanceOptions, out: Path,
        progress: Callable[[str], None] = print, scheduler: str | None = None,
        workers: int | None = None) -> list[dict]:
    """Flies every flight not already on file, on the cluster (see towcable.base.cluster);
    returns the records of all, in flight order. A folder that holds another campaign's
    flights is refused, as are gusts the scenario's wind pulse would clash with, before the
    folder is claimed."""
    campaign.check(scenario)
    _claim(out, {"scenario": scenario.to_dict(), "campaign": asdict(campaign), "options": options.to_dict()})
    records, todo = {}, []
    for k in range(campaign.flights):
        for loop in LOOPS:
            path = _flight_path(out, k, loop)
            if path.is_file():
                records[k, loop] = json.loads(path.read_text())
            else:
                todo.append((k, loop))
    if todo:
        with cluster.client(scheduler, workers) as c:
            cluster.ship(c, [build_fmu(scenario.cable.n_links), build_elastic_fmu(options.truth_links),
                             *cluster.native_libraries()])
            tasks = [c.submit(_fly, scenario, campaign.wind(k), campaign.truth(k, scenario), options, k, loop,
                              key=f"flight-{k}-{loop}", pure=False) for k, loop in todo]
            _collect(tasks, records, out, campaign.flights * len(LOOPS), progress)
    return [records[k, loop] for k in range(campaign.flights) for loop in LOOPS]


def _fly(scenario: Scenario, wind: ActualWind, truth: dict[str, float], options: GuidanceOptions, k: int,
         loop: str) -> dict:
    """One flight's task: its record. Its truth is the scenario with the drawn keys, its
    sensors' noise seeded by its seed."""
    result = fly(scenario, wind, replace(options, open_loop=loop == "open", noise_seed=wind.seed),
                 truth=scenario.replace(truth) if truth else None)
    tip = result.trajectory
    return {"flight": k, "seed": wind.seed, "loop": loop, "wind": wind.to_dict(), "truth": truth,
            "summary": result.summary.to_dict(), "tip": {"x": tip["x_tip"][::TIP_EVERY], "h": tip["h_tip"][::TIP_EVERY]}}


def _collect(tasks: list, records: dict, out: Path, total: int, progress: Callable[[str], None]) -> None:
    """Writes each flight's record as its task ends, with a progress line."""
    started, flown = time.perf_counter(), 0
    for task in as_completed(tasks):
        record = task.result()
        task.release()
        path = _flight_path(out, record["flight"], record["loop"])
        _write_atomically(path, record)
        records[record["flight"], record["loop"]] = json.loads(path.read_text())  # as a resume reads it (NaN as null)
        flown += 1
        left = (time.perf_counter() - started) / flown * (len(tasks) - flown)
        summary = FlightSummary.from_dict(record["summary"])
        progress(f"[{len(records)}/{total}] flight {record['flight']} {record['loop']}: captured "
                 f"{sum(summary.captured)}/{len(summary.captured)}, miss "
                 f"{', '.join(f'{m:.2f}' for m in summary.miss_m)} m, aborted {sum(summary.aborted)}, "
                 f"ground strike {summary.ground_strike}, "
                 f"re-plan p95 {summary.replan_s_p95:.3f} s; about {left / 60:.0f} min left")


def _stats(summaries: list[FlightSummary], radius_m: float, replan_every_s: float) -> dict:
    """The flights' percentiles and counts (their summaries as read from file: NaN as None)."""
    miss = np.array([[math.inf if m is None else m for m in flight.miss_m] for flight in summaries], dtype=float)
    captured = np.array([flight.captured for flight in summaries], dtype=bool)
    walls = np.array([flight.replan_s_p95 for flight in summaries if flight.replan_s_p95 is not None], dtype=float)
    aborted = np.array([flight.aborted or (False,) * len(flight.captured) for flight in summaries], dtype=bool)
    rejoined = np.array([flight.rejoined or (False,) * len(flight.captured) for flight in summaries], dtype=bool)
    safe = np.array([not flight.ground_strike for flight in summaries])[:, None] if summaries else np.zeros((0, 1))
    tried = miss[~aborted] if miss.size else miss
    return {
        "flights": len(summaries),
        "captured_fraction": float(captured.mean()) if captured.size else math.nan,
        "all_captured_fraction": float(captured.all(axis=1).mean()) if captured.size else math.nan,
        "miss_m_p50": float(np.nanpercentile(miss, 50)), "miss_m_p95": float(np.nanpercentile(miss, 95)),
        "miss_m_max": float(np.nanmax(miss)),
        "aborted_fraction": float(aborted.mean()) if aborted.size else math.nan,
        # captured after a go-around gave the target up and a rejoin aimed at it again
        "captured_after_rejoin_fraction": float((captured & rejoined).mean()) if captured.size else math.nan,
        # every target captured or given up on a flight that never struck the ground
        "captured_or_aborted_safely_fraction": float(((captured | aborted) & safe).mean()) if captured.size else math.nan,
        "miss_m_p95_not_aborted": float(np.nanpercentile(tried, 95)) if tried.size else math.nan,
        "ground_strikes": int(sum(flight.ground_strike for flight in summaries)),
        "min_clearance_m": float(min(flight.min_clearance_m for flight in summaries)),
        "replan_s_p95_of_flights_p95": float(np.percentile(walls, 95)) if walls.size else math.nan,
        "realtime_ok_fraction": float(np.mean([flight.realtime_ok for flight in summaries])),
        "replan_failures": int(sum(flight.replan_failures for flight in summaries)),
        "capture_radius_m": radius_m, "replan_every_s": replan_every_s,
    }


def _table(records: list[dict], path: Path) -> Path:
    """A row per flight (CSV), in flight order."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["flight", "seed", "loop", "gust_mps", "gust_x0_m", "steady_mps", "truth", "captured", "aborted",
                    "miss_m", "min_clearance_m", "ground_strike", "J_flown", "peak_tension_N", "replans",
                    "replan_failures", "replan_s_p95"])
        for record in sorted(records, key=lambda r: (r["flight"], r["loop"])):
            flight = FlightSummary.from_dict(record["summary"])
            truth = " ".join(f"{key}={value:.6g}" for key, value in (record.get("truth") or {}).items())
            w.writerow([record["flight"], record["seed"], record["loop"], record["wind"]["gust"],
                        record["wind"]["gust_x"][0], record["wind"].get("steady", (0.0, 0.0))[0], truth,
                        " ".join(str(int(c)) for c in flight.captured),
                        " ".join(str(int(a)) for a in flight.aborted),
                        " ".join("-" if m is None else f"{m:.4f}" for m in flight.miss_m),
                        f"{flight.min_clearance_m:.3f}", flight.ground_strike, f"{flight.J_flown:.3f}",
                        f"{flight.peak_tension_N:.0f}", flight.replans, flight.replan_failures, flight.replan_s_p95])
    return path


def by_loop(records: list[dict]) -> dict[str, list[FlightSummary]]:
    """The flights' summaries by loop (open, closed), each loop flown at least once."""
    flights = {loop: [FlightSummary.from_dict(r["summary"]) for r in records if r["loop"] == loop] for loop in LOOPS}
    return {loop: summaries for loop, summaries in flights.items() if summaries}


def report(records: list[dict], options: GuidanceOptions, out: Path) -> tuple[dict, list[Path]]:
    """The table (CSV) and the summary with percentiles (JSON); the figures are
    towcable.figures.flight_figures.campaign_figures'."""
    out.mkdir(parents=True, exist_ok=True)
    table = _table(records, out / "flights.csv")
    summary = {loop: _stats(flights, options.capture_radius_m, options.replan_every_s)
               for loop, flights in by_loop(records).items()}
    (out / "summary.json").write_text(json.dumps(runlog.json_safe(summary), indent=2))
    return summary, [table, out / "summary.json"]
