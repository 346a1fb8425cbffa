"""Guided flights against open-loop ones, h_t = 40 m, on the 20-link elastic truth: the
paper's +-10 m/s gust (eq 68) and model mismatch alone, each closed loop `--repeats` times,
with the re-plan time distribution over every closed-loop flight. With --timing wall
(default) re-plans honour their measured wall time, so a loaded machine flies differently;
with --timing latency a re-plan takes exactly the latency and is capped by --iterations
(the same flights on any machine). The planner is handed the truth's state mapped onto its
model (estimator "truth-map"): the planner's loop apart from the estimate, as measured in
docs/benchmarks.md; benchmarks/guidance_targets.py flies the filter. Prints a table with the
machine load."""

from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

from towcable import load_scenario
from towcable.flight.actual_wind import ActualWind
from towcable.flight.flight_summary import FlightSummary
from towcable.flight.guidance import GuidanceOptions, fly

CASES = (("+10 m/s gust (eq 68)", ActualWind(gust=10.0)), ("-10 m/s gust (eq 68)", ActualWind(gust=-10.0)),
         ("model mismatch alone", ActualWind()))


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def row(label: str, loop: str, summary: FlightSummary) -> str:
    misses = ", ".join(f"{m:.3f}" for m in summary.miss_m)
    captured = summary.captured
    both = "both" if all(captured) else f"{sum(captured)}/{len(captured)}"
    return (f"{label:<24} {loop:<8} {both:>8} {misses:>16} {str(summary.ground_strike):>7} "
            f"{summary.min_clearance_m:>9.2f} {summary.J_flown:>9.1f} {summary.replans:>4} "
            f"{summary.replan_failures:>4} {summary.wall_s:>7.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=2, help="closed-loop flights per case")
    parser.add_argument("--timing", choices=["wall", "latency"], default="wall", help="GuidanceOptions.replan_timing")
    parser.add_argument("--iterations", type=int, default=40, help="IPOPT iterations per attempt of a re-plan")
    args = parser.parse_args()
    closed = GuidanceOptions(replan_timing=args.timing, replan_iterations=args.iterations,
                             fallback_iterations=args.iterations, estimator="truth-map")
    s = load_scenario("paper", {"terrain.height": 40.0})
    print(f"{os.cpu_count()} cores, {load()}; re-plans timed by {args.timing}, {args.iterations} iterations")
    print(f"{'case':<24} {'loop':<8} {'captured':>8} {'miss m':>16} {'strike':>7} {'clear. m':>9} {'J flown':>9} "
          f"{'plan':>4} {'fail':>4} {'wall s':>7}")
    walls = []
    for label, wind in CASES:
        print(row(label, "open", fly(s, wind, GuidanceOptions(open_loop=True, estimator="truth-map")).summary),
              flush=True)
        for _ in range(args.repeats):
            flight = fly(s, wind, closed)
            walls += [r.wall_s for r in flight.replans]
            print(row(label, "closed", flight.summary), flush=True)
    w = np.array(walls)
    print(f"\nre-plan wall time over {len(w)} re-plans ({load()}): median {statistics.median(w):.3f} s, "
          f"p95 {np.percentile(w, 95):.3f} s, max {w.max():.3f} s; "
          + ", ".join(f"<= {b:.2f} s: {np.mean(w <= b):.0%}" for b in (0.1, 0.15, 0.2, 0.25)))


if __name__ == "__main__":
    main()
