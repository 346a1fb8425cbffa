"""Solve-time figures for the paper's scenario: cold solves at three hill heights with
the time split (serial run), the effect of worker processes, growth with the number of
links and of intervals, and a warm-started terrain sweep. Prints tables."""

from __future__ import annotations

import argparse
import time

from towcable import load_scenario
from towcable.fmu_build import build_fmu
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.nlp import solve
from towcable.optimizer.solve import initial_steps
from towcable.optimizer.transcription import Transcription
from towcable.problem import discretisation, pickup_ocp


def timed_solve(overrides: dict, start=None):
    """One IPOPT solve (no step-doubling pass), from `start` (a Plan) or the equilibrium guess."""
    s = load_scenario("paper", overrides)
    with CableFMU(build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        ocp, disc = pickup_ocp(s, fmu), discretisation(s)
        tr = Transcription(ocp, disc, initial_steps(ocp, disc))
        z0, warm = tr.point_from(start) if start is not None else (tr.guess(), None)
        t0 = time.perf_counter()
        res = solve(tr, z0, s.solver.tolerance, s.solver.max_iterations, s.solver.lbfgs_history, warm=warm)
        wall = time.perf_counter() - t0
        out = {"wall": wall, "iterations": res.iterations, "status": res.status, "J": tr.objective(res.z),
               "plan": tr.plan(res.z, res), "timing": dict(tr.timing), "fmu_s": tr.interval.fmu_seconds,
               "steps": tr.steps}
        tr.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="skip the n = 20 and sweep rows")
    args = parser.parse_args()

    print("Cold solves from the equilibrium guess (20 intervals per phase, 4 RK4 steps)")
    print(f"{'h_t (m)':>7} {'workers':>7} {'iters':>5} {'wall (s)':>8} {'J':>10}   per iteration (serial): "
          f"{'FMU calls':>9} {'RK4+sens':>8} {'assembly':>8} {'IPOPT+rest':>10}")
    for h in (0.0, 40.0, 110.0):
        for workers in (1, 2):
            r = timed_solve({"terrain.height": h, "solver.workers": workers})
            line = f"{h:>7.0f} {workers:>7} {r['iterations']:>5} {r['wall']:>8.2f} {r['J']:>10.3f}"
            if workers == 1:
                it = max(r["iterations"], 1)
                t = r["timing"]
                rest = r["wall"] - t["intervals_s"] - t["assembly_s"]
                line += (f"   {'':>22}{r['fmu_s'] / it * 1e3:>7.1f}ms"
                         f" {(t['intervals_s'] - r['fmu_s']) / it * 1e3:>6.1f}ms"
                         f" {t['assembly_s'] / it * 1e3:>6.1f}ms {rest / it * 1e3:>8.1f}ms")
            print(line, flush=True)

    print("\nGrowth with the number of links (h_t = 40 m, default workers)")
    print(f"{'n':>3} {'iters':>5} {'wall (s)':>8} {'J':>10}")
    for n in (4, 6, 10) if args.quick else (4, 6, 10, 20):
        r = timed_solve({"terrain.height": 40.0, "cable.n_links": n, "cable.link_length": 600.0 / n,
                         "cable.l1_initial": 600.0 / n})
        print(f"{n:>3} {r['iterations']:>5} {r['wall']:>8.2f} {r['J']:>10.3f}", flush=True)

    print("\nGrowth with the number of intervals per phase (h_t = 40 m)")
    print(f"{'N':>3} {'iters':>5} {'wall (s)':>8} {'J':>10}")
    for N in (10, 20, 40):
        r = timed_solve({"terrain.height": 40.0, "solver.intervals_per_phase": N})
        print(f"{N:>3} {r['iterations']:>5} {r['wall']:>8.2f} {r['J']:>10.3f}", flush=True)

    if args.quick:
        return
    print("\nTerrain sweep h_t = 0..110 m, each case warm-started from the previous solution")
    print(f"{'h_t (m)':>7} {'iters':>5} {'wall (s)':>8} {'J':>10} {'status':>6}")
    previous = None
    for h in range(0, 120, 10):
        r = timed_solve({"terrain.height": float(h)}, None if previous is None else previous["plan"])
        print(f"{h:>7} {r['iterations']:>5} {r['wall']:>8.2f} {r['J']:>10.3f} {r['status']:>6}", flush=True)
        previous = r


if __name__ == "__main__":
    main()
