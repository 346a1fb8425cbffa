"""Solve-time figures for the paper's scenario, each beside a baseline measured in the same
run: the per-iteration split and the cold solve (compiled kernel against the Python
path, one and two processes), the warm step h_t = 30 -> 40 m, re-plans from a perturbed
mid-flight state, the verification of one plan (against fmpy's CVode), and the growth
of cold-solve time with links and intervals. Prints tables with the machine load."""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from towcable import load_scenario
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_fmu
from towcable.model import VariableTable
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.plan import PhasePlan, Plan, secant
from towcable.optimizer.ocp_solver import solve_ocp
from towcable.problem.pickup import discretisation, ipopt_options, pickup_ocp
from towcable.planning.simulate import simulate
from towcable.planning.verify import resimulate

GUST_M_S = 2.0  # the wind the planner does not know, over the 0.5 s before each re-plan
REPLAN_EVERY_S = 0.5
REPEATS = 3  # in-process timings of the compiled path: the median of this many identical solves


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def cold(overrides: dict, start=None, x_initial=None, repeats: int = 1, extra: tuple = ()):
    """A solve of the paper's case (with its step-doubling passes), timed in-process: the
    median wall time of `repeats` identical solves, and the last one's result; extra:
    further IPOPT options."""
    s = load_scenario("paper", overrides)
    with CableFMU(build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        ocp = pickup_ocp(s, fmu, x_initial)
        options = dataclasses.replace(ipopt_options(s), extra=extra)
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = solve_ocp(ocp, discretisation(s), options, start=start)
            walls.append(time.perf_counter() - t0)
        return out, statistics.median(walls)


IPOPT_WALLS = re.compile(r"^ ?(OverallAlgorithm|Function Evaluations)\.+:.*wall:\s*([0-9.]+)\)", re.M)


def timing_statistics(log: Path) -> tuple:
    """IPOPT options that write its timing statistics into `log` (the last pass's)."""
    return (("output_file", str(log)), ("file_print_level", 3), ("print_timing_statistics", "yes"))


def split_row(label: str, out, wall: float, log: Path) -> str:
    """Per iteration of the last solve, from IPOPT's timing statistics in `log` and the NLP's
    own timings: the model's integrations, the Jacobian's assembly, the rest of the NLP's
    evaluation callbacks (Python), cyipopt's hand-over (IPOPT's time in its function
    evaluations less the callbacks'), IPOPT's own time, and the rest (the solve's setup and
    its step-doubling estimate)."""
    it = max(out.ipopt.iterations, 1)
    t, callbacks = out.timing, out.ipopt.callbacks_s
    walls = {name: float(value) for name, value in IPOPT_WALLS.findall(log.read_text())}
    overall, evaluations = walls["OverallAlgorithm"], walls["Function Evaluations"]
    parts = (t["intervals_s"], t["assembly_s"], callbacks - t["intervals_s"] - t["assembly_s"],
             evaluations - callbacks, overall - evaluations, out.ipopt.wall_s - overall)
    return (f"{label:<26} {out.ipopt.iterations:>5} {wall:>8.2f} {wall / it * 1e3:>8.1f}"
            + "".join(f" {v / it * 1e3:>8.1f}" for v in parts) + f" {out.J:>12.6f}")


def cold_solves() -> None:
    print(f"\nCold solve, h_t = 40 m ({load()}); median of {REPEATS} solves (the Python path: one); per iteration "
          f"in ms (the split is of the last solve: IPOPT's timing statistics and the NLP's own)")
    print(f"{'backend, processes':<26} {'iters':>5} {'wall s':>8} {'per it':>8} {'model':>8} {'assembly':>8}"
          f" {'Python':>8} {'cyipopt':>8} {'IPOPT':>8} {'rest':>8} {'J':>12}")
    # the compiled path first: just after the Python path's two worker processes a solve runs
    # slower for some seconds (docs/benchmarks.md, "Speed")
    log = Path(tempfile.mkdtemp(prefix="towcable-bench-")) / "ipopt.txt"
    for backend, workers, hessian in (("compiled", 1, "auto"), ("compiled", 2, "auto"), ("compiled", 1, "cost"),
                                      ("python", 1, "auto"), ("python", 2, "auto")):
        out, wall = cold({"terrain.height": 40.0, "solver.backend": backend, "solver.workers": workers,
                          "solver.hessian": hessian}, repeats=REPEATS if backend == "compiled" else 1,
                         extra=timing_statistics(log))
        label = f"{backend}, {workers}" + (", cost Hessian" if hessian == "cost" else "")
        print(split_row(label, out, wall, log), flush=True)
    log.unlink()
    log.parent.rmdir()


def warm_step() -> None:
    print(f"\nWarm step h_t = 30 -> 40 m from the solved neighbour ({load()}); median of {REPEATS} (Python: one)")
    neighbours = {backend: cold({"terrain.height": 30.0, "solver.backend": backend})[0]
                  for backend in ("python", "compiled")}
    for backend, hessian in (("python", "lbfgs"), ("compiled", "lbfgs"), ("compiled", "auto")):
        out, wall = cold({"terrain.height": 40.0, "solver.backend": backend, "solver.hessian": hessian},
                         start=neighbours[backend].plan, repeats=REPEATS if backend == "compiled" else 1)
        print(f"{backend + ', ' + hessian:<16} {out.ipopt.iterations:>3} iterations {wall:>6.2f} s  J {out.J:.9f}"
              f"  ({out.hessian} Hessian)", flush=True)
    earlier, _ = cold({"terrain.height": 20.0})
    out, wall = cold({"terrain.height": 40.0}, start=secant(earlier.plan, neighbours["compiled"].plan, 1.0),
                     repeats=REPEATS)
    print(f"{'compiled, auto':<16} {out.ipopt.iterations:>3} iterations {wall:>6.2f} s  J {out.J:.9f}"
          f"  ({out.hessian} Hessian), from the secant of the solved 20 and 30 m plans", flush=True)


def perturbed_state(s, plan, t: float) -> np.ndarray:
    """The state at t after flying the plan's control from its start, the last
    REPLAN_EVERY_S of it through a gust the planner does not know (t within phase 1)."""
    first = plan.phases[0]
    table = ControlTable(("u_reel",), first.t, first.u, plan.control_kind == "constant")
    x = first.x[0]
    for wind, (t0, t1) in ((0.0, (0.0, t - REPLAN_EVERY_S)), (GUST_M_S, (t - REPLAN_EVERY_S, t))):
        with CableFMU(build_fmu(s.cable.n_links), {**s.fmu_parameters(), "wind_speed": wind}, s.fmu_start(),
                      equilibrium=False) as fmu:
            x = integrate(fmu, x, np.array([t0, t1]), table, np.zeros(fmu.nu), 1e-10)[0][-1]
    return x


def primal_only(plan: Plan) -> Plan:
    """The plan without its multipliers: the re-plans' warm start before they carried over."""
    return Plan(tuple(PhasePlan(ph.t, ph.x, ph.u) for ph in plan.phases), plan.control_kind, None, plan.controls,
                plan.steps_per_interval)


def replans(count: int) -> None:
    print(f"\nRe-plans along the h_t = 40 m manoeuvre, every {REPLAN_EVERY_S} s, after a {GUST_M_S:g} m/s gust over "
          f"the last {REPLAN_EVERY_S} s, warm from the rest of the nominal plan, on one planner FMU ({load()})")
    s = load_scenario("paper", {"terrain.height": 40.0})
    nominal, _ = cold({"terrain.height": 40.0})
    states = [perturbed_state(s, nominal.plan, k * REPLAN_EVERY_S) for k in range(1, count + 1)]
    variants = (("L-BFGS, primal warm start", "lbfgs", primal_only),
                ("auto Hessian, primal and dual warm start", "auto", lambda plan: plan))
    with CableFMU(build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        for label, hessian, start in variants:
            options = dataclasses.replace(ipopt_options(s), hessian=hessian)
            walls, iterations = [], []
            for k, x in enumerate(states, start=1):
                t0 = time.perf_counter()
                out = solve_ocp(pickup_ocp(s, fmu, x), discretisation(s), options,
                                start=start(nominal.plan.after(k * REPLAN_EVERY_S)))
                walls.append(time.perf_counter() - t0)
                iterations.append(out.ipopt.iterations)
                if not out.ipopt.converged:
                    print(f"  t = {k * REPLAN_EVERY_S:4.1f} s: {out.ipopt.status_message}")
            print(f"{label:<42} median {statistics.median(walls):.3f} s (min {min(walls):.3f}, max {max(walls):.3f}); "
                  f"median {statistics.median(iterations):.0f} iterations (max {max(iterations)})", flush=True)


def staircase(ph, kind: str, step: float = 0.005):
    edges = np.linspace(ph.t[0], ph.t[-1], int(np.ceil(ph.duration / step)) + 1)
    mids = ph.control(0.5 * (edges[:-1] + edges[1:]), kind)
    return np.repeat(edges, 2)[1:-1] - ph.t[0], np.repeat(mids, 2)


def verification() -> None:
    print(f"\nVerification of the h_t = 40 m plan ({load()})")
    s = load_scenario("paper", {"terrain.height": 40.0})
    out, _ = cold({"terrain.height": 40.0})
    t0 = time.perf_counter()
    check = resimulate(s, out.plan)
    ours = time.perf_counter() - t0
    table, x, mass = VariableTable(6), out.plan.phases[0].x[0], s.body.mass
    t0 = time.perf_counter()
    for ph, pk in zip(out.plan.phases, s.pickup):
        values = {**s.fmu_parameters(), "m_end": mass, "start_at_equilibrium": False,
                  **dict(zip(table.state_names, map(float, x)))}
        r = simulate(build_fmu(6), 6, values, *staircase(ph, out.plan.control_kind), ph.duration,
                     output_interval=0.02, rtol=1e-10)
        x = np.array([r[name][-1] for name in table.state_names])
        mass += pk.payload_mass
    cvode = time.perf_counter() - t0
    print(f"compiled Dormand-Prince, rtol 1e-10: {ours:.3f} s (misses {', '.join(f'{m:.1e}' for m in check.miss_m)} m)")
    print(f"fmpy CVode, rtol 1e-10, input table: {cvode:.3f} s")


def growth(quick: bool) -> None:
    print(f"\nCold solve against links, h_t = 40 m, 600 m of cable ({load()}); median of {REPEATS} up to n = 10")
    for n in (4, 6, 10) if quick else (4, 6, 10, 20, 30):
        out, wall = cold({"terrain.height": 40.0, "cable.n_links": n, "cable.link_length": 600.0 / n,
                          "cable.l1_initial": 600.0 / n}, repeats=REPEATS if n <= 10 else 1)
        print(f"n = {n:>2}: {out.ipopt.iterations:>3} iterations {wall:>7.2f} s  J {out.J:.4f}", flush=True)
    print(f"\nCold solve against intervals per phase, h_t = 40 m ({load()}); median of {REPEATS} up to N = 40")
    for N in (10, 20, 40) if quick else (10, 20, 40, 80):
        out, wall = cold({"terrain.height": 40.0, "solver.intervals_per_phase": N}, repeats=REPEATS if N <= 40 else 1)
        print(f"N = {N:>2}: {out.ipopt.iterations:>3} iterations {wall:>7.2f} s  J {out.J:.4f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer re-plans, no n = 20, 30 or N = 80")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, {load()}")
    cold_solves()
    warm_step()
    replans(5 if args.quick else 20)
    verification()
    growth(args.quick)


if __name__ == "__main__":
    main()
