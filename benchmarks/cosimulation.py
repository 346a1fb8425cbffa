"""The FMU's Co-Simulation interface against Model Exchange on the paper's plan (h_t = 40 m,
6 links): wall time of the whole flight at communication steps of 0.1, 0.01 and 0.001 s,
with and without input derivatives, beside fmpy's CVode through Model Exchange; and the
accuracy of each, as the largest distance of the tip from the planner's independent
re-simulation (exact inputs, tolerance 1e-10) and the closest approach to each target.
Prints medians over --repeats flights, with the machine load."""

from __future__ import annotations

import argparse
import os
import statistics
import time

import towcable
from towcable.planning.standalone import fly_standalone, tip_gap
from towcable.planning.verify import resimulate


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def timed(repeats: int, fly) -> tuple[float, towcable.planning.standalone.StandaloneFlight]:
    walls, flight = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        flight = fly()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), flight


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="flights per row (the wall time is their median)")
    args = parser.parse_args()
    s = towcable.load_scenario("paper", {"terrain.height": 40.0})
    run = towcable.solve(s)
    exact = resimulate(s, run.plan).trajectory
    print(f"paper's plan, h_t = 40 m, pickups at {', '.join(f'{t:.4f}' for t in run.plan.event_times)} s; {load()}")
    print(f"{'interface':<16} {'step / rtol':>12} {'input der.':>10} {'wall s':>8} {'steps':>7} {'ms/step':>8} "
          f"{'tip gap m':>10} {'captured at s':>22} {'closest m':>16}")
    rows = [("ModelExchange", rtol, None) for rtol in (1e-9, 1e-10, 1e-11)]
    rows += [("CoSimulation", step, der) for step in (0.1, 0.01, 0.001) for der in (True, False)]
    for interface, value, der in rows:
        if interface == "ModelExchange":
            wall, f = timed(args.repeats, lambda: fly_standalone(s, run.plan, rtol=value, output_interval=0.01))
        else:
            wall, f = timed(args.repeats, lambda: fly_standalone(s, run.plan, output_interval=value,
                                                                 interface=interface, input_derivatives=der))
        steps = len(f.trajectory) - 1 if interface == "CoSimulation" else None
        captured = ", ".join("-" if t is None else f"{t:.4f}" for t in f.capture_time_s)
        closest = ", ".join(f"{d:.3f}" for d in f.closest_approach_m)
        per_step = f"{1e3 * wall / steps:8.3f}" if steps else f"{'':>8}"
        print(f"{interface:<16} {value:>12g} {'' if der is None else str(der):>10} {wall:8.3f} "
              f"{steps if steps else '':>7} {per_step} {tip_gap(f.trajectory, exact):10.2e} {captured:>22} "
              f"{closest:>16}")
    print(load())


if __name__ == "__main__":
    main()
