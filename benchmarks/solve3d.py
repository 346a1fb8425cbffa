"""The 3-D planner's cold solves beside the planar one's, measured in the same run: the
paper's manoeuvre at h_t = 40 m (its mesh refinement and re-simulation included) on 6 and
20 links of the paper's 600 m of cable, planar, 3-D with the flight path fixed, and 3-D in a 5 m/s cross wind with the
flight path free. Each the median of --repeats solves in this process after one that
builds the FMUs. Then, at 6 links, as benchmarks/solve.py measures the planar planner:
the cold solve (the NLP alone from its first guess, no mesh estimate, no re-simulation)
and re-plans every 0.5 s along the manoeuvre after a 2 m/s gust the planner does not know
over the last 0.5 s (along the track; in 3-D across it too, with the flight path free: the
reel alone cannot bring the tip back to the track), warm from the rest of the
nominal plan with its multipliers. Prints Markdown tables with the date, the machine and
its load."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import numpy as np

from towcable import load_scenario, solve
from towcable.fmi.integrator import ControlTable, integrate
from towcable.optimizer.ocp_solver import solve_ocp
from towcable.planning.cable_model import open_model
from towcable.problem.pickup import discretisation, ipopt_options, pickup_ocp
from towcable.problem.scenario import Scenario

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


GUST_M_S = 2.0  # the wind the planner does not know, over the REPLAN_EVERY_S before each re-plan
REPLAN_EVERY_S = 0.5
REPLAN_CASES = (("planar, along-track gust", {}, "wind.speed"),
                ("3-D, flight path fixed, along-track gust", {"cable.dims": 3}, "wind.speed"),
                ("3-D, flight path free, cross-track gust", {"cable.dims": 3, "aircraft.path": "free"}, "wind.cross_speed"))


def cold_nlp(scenario: Scenario, repeats: int):
    """The median wall time (s) of `repeats` solves of the NLP alone from its first guess,
    and the last one's result."""
    with open_model(scenario) as fmu:
        walls = []
        for _ in range(repeats):
            started = time.perf_counter()
            out = solve_ocp(pickup_ocp(scenario, fmu), discretisation(scenario), ipopt_options(scenario))
            walls.append(time.perf_counter() - started)
    return statistics.median(walls), out


def perturbed_state(scenario: Scenario, plan, t: float, gust_key: str) -> np.ndarray:
    """The state at t after flying the plan's first phase from its start, its last
    REPLAN_EVERY_S through a gust of GUST_M_S along gust_key that the planner does not know."""
    first = plan.phases[0]
    table = ControlTable(plan.controls or ("u_reel",), first.t, first.u, plan.control_kind == "constant")
    x = first.x[0]
    for wind, (t0, t1) in ((0.0, (0.0, t - REPLAN_EVERY_S)), (GUST_M_S, (t - REPLAN_EVERY_S, t))):
        with open_model(scenario.replace({gust_key: wind}), equilibrium=False) as fmu:
            x = integrate(fmu, x, np.array([t0, t1]), table, np.zeros(fmu.nu), 1e-10)[0][-1]
    return x


def replans(scenario: Scenario, gust_key: str, count: int) -> tuple[list[float], list[int]]:
    """The wall times (s) and iterations of `count` re-plans, one every REPLAN_EVERY_S."""
    _, nominal = cold_nlp(scenario, 1)
    states = [perturbed_state(scenario, nominal.plan, k * REPLAN_EVERY_S, gust_key) for k in range(1, count + 1)]
    walls, iterations = [], []
    with open_model(scenario) as fmu:
        for k, x in enumerate(states, start=1):
            started = time.perf_counter()
            out = solve_ocp(pickup_ocp(scenario, fmu, x), discretisation(scenario), ipopt_options(scenario),
                            start=nominal.plan.after(k * REPLAN_EVERY_S))
            walls.append(time.perf_counter() - started)
            iterations.append(out.ipopt.iterations)
            if not out.ipopt.converged:
                print(f"  t = {k * REPLAN_EVERY_S:4.1f} s: {out.ipopt.status_message}")
    return walls, iterations


def nlp_tables(repeats: int, count: int) -> None:
    """The cold NLP solves and the re-plans at 6 links, planar beside 3-D."""
    base = {"terrain.height": 40.0}
    print(f"\nThe NLP alone, 6 links, h_t = 40 m (load average {_load()}): the median of {repeats} cold solves\n")
    print("| case | cold solve s | iterations | J |\n|---|---|---|---|")
    for label, overrides in CASES[:2]:
        wall, out = cold_nlp(load_scenario("paper", {**base, **overrides}), repeats)
        print(f"| {label} | {wall:.2f} | {out.ipopt.iterations} | {out.J:.6f} |", flush=True)
    print(f"\n{count} re-plans every {REPLAN_EVERY_S} s after a {GUST_M_S:g} m/s gust (load average {_load()})\n")
    print("| case | median s | p95 s | max s | median iterations | max iterations |\n|---|---|---|---|---|---|")
    for label, overrides, gust_key in REPLAN_CASES:
        walls, its = replans(load_scenario("paper", {**base, **overrides}), gust_key, count)
        print(f"| {label} | {statistics.median(walls):.3f} | {np.percentile(walls, 95):.3f} | {max(walls):.3f} | "
              f"{statistics.median(its):.0f} | {max(its)} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--links", type=int, nargs="+", default=[6, 20])
    parser.add_argument("--replans", type=int, default=20, help="re-plans per case (0: no NLP tables)")
    parser.add_argument("--nlp-only", action="store_true", help="the NLP tables alone")
    args = parser.parse_args()
    print(f"{datetime.date.today()}, {platform.machine()}, {os.cpu_count()} cores, load average {_load()} at the "
          f"start; medians of {args.repeats} cold solves")
    if args.replans:
        nlp_tables(args.repeats, args.replans)
    if args.nlp_only:
        return
    print("\n| links | case | wall s | of it IPOPT s | J | iterations | verified |\n|---|---|---|---|---|---|---|")
    for links in args.links:
        for label, overrides in CASES:
            wall, solve_s, J, iterations, verified = measure(links, overrides, args.repeats)
            print(f"| {links} | {label} | {wall:.2f} | {solve_s:.2f} | {J:.3f} | {iterations} | {verified} |",
                  flush=True)
    print(f"\nload average {_load()} at the end")


if __name__ == "__main__":
    main()
