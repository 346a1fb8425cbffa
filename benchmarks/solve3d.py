"""The 3-D planner's cold solves beside the planar one's, measured in the same run: the
paper's manoeuvre at h_t = 40 m (its mesh refinement and re-simulation included) on 6 and
20 links of the paper's 600 m of cable, planar, 3-D with the flight path fixed, and 3-D in a 5 m/s cross wind with the
flight path free. Each the median of --repeats solves in this process after one that
builds the FMUs. Prints a Markdown table with the date, the machine and its load."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

from towcable import load_scenario, solve

CASES = (("planar", {}), ("3-D, flight path fixed", {"cable.dims": 3}),
         ("3-D, 5 m/s cross wind, flight path free", {"cable.dims": 3, "wind.cross_speed": 5.0,
                                                       "aircraft.path": "free"}))


def _load() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def measure(links: int, overrides: dict, repeats: int) -> tuple[float, float, float, int, bool]:
    """(median wall s, median solve s, J, IPOPT iterations, verified) of the case's cold solves."""
    length = 600.0 / links  # every link, the reeled one's start too: the paper's cable at any count
    scenario = load_scenario("paper", {"terrain.height": 40.0, "cable.n_links": links, "cable.link_length": length,
                                       "cable.l1_initial": length, **overrides})
    solve(scenario)  # builds the FMU
    walls, solves = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        run = solve(scenario)
        walls.append(time.perf_counter() - started)
        solves.append(run.timings["solve_s"])
    return statistics.median(walls), statistics.median(solves), run.J, run.summary.iterations, run.verified


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--links", type=int, nargs="+", default=[6, 20])
    args = parser.parse_args()
    print(f"{datetime.date.today()}, {platform.machine()}, {os.cpu_count()} cores, load average {_load()} at the "
          f"start; medians of {args.repeats} cold solves")
    print("\n| links | case | wall s | of it IPOPT s | J | iterations | verified |\n|---|---|---|---|---|---|---|")
    for links in args.links:
        for label, overrides in CASES:
            wall, solve_s, J, iterations, verified = measure(links, overrides, args.repeats)
            print(f"| {links} | {label} | {wall:.2f} | {solve_s:.2f} | {J:.3f} | {iterations} | {verified} |",
                  flush=True)
    print(f"\nload average {_load()} at the end")


if __name__ == "__main__":
    main()
