"""`towcable solve`: plan, verify independently, report, draw."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from fmu_build import build_fmu
from optimizer.nlp import solve
from towcable import plots
from towcable.pickup import build, phase_grids
from towcable.simulate import SimulationError
from towcable.verify import resimulate


def summary(s: dict, tr, res, check: dict, wall_s: float) -> dict:
    grids = phase_grids(tr, res.z)
    return {
        "scenario": s["name"],
        "status": "converged" if res.converged else "interrupted" if res.interrupted else "failed",
        "ipopt_status": res.status,
        "ipopt_message": res.status_message,
        "verified": bool(res.converged and check["verified"]),
        "J": float(tr.objective(res.z)),
        "event_times": [float(g["t"][-1]) for g in grids],
        "iterations": res.iterations,
        "wall_s": wall_s,
        "miss_m": check["miss_m"],
        "min_clearance_m": check["min_clearance_m"],
        "peak_tension_N": check["peak_tension_N"],
        "min_tension_N": check["min_tension_N"],
        "max_deflection_m": check["max_deflection_m"],
        "intervals_per_phase": tr.N,
        "rk4_steps_per_interval": tr.ocp.steps_per_interval,
        "integration_error_m": tr.integration_error(res.z, ["x_tip", "h_tip"]),
    }


MAX_STEPS = 64


def _json_safe(value):
    """NaN and infinities become null, so the summary is strict JSON."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def plan(s: dict, progress=None, say=print):
    """Solves scenario s; while the shooting integrator's error estimate exceeds
    solver.integration_tolerance, doubles the RK4 steps and solves again from the last
    solution. Returns the transcription, the IPOPT result and the wall time (s)."""
    t0 = time.perf_counter()
    tr, fmu = build(s)
    z0 = tr.guess()
    iterations = 0
    while True:
        say(f"solving '{s['name']}': {tr.P} phases x {tr.N[0]} intervals, {tr.ocp.steps_per_interval} RK4 steps "
            f"each, {tr.n} variables, {tr.m} constraints")
        res = solve(tr, z0, s["solver"]["tolerance"], s["solver"]["max_iterations"],
                    s["solver"]["lbfgs_history"], progress)
        iterations += res.iterations
        steps = tr.ocp.steps_per_interval
        if not res.converged or s["solver"]["steps_per_interval"] or 2 * steps > MAX_STEPS:
            break
        error = tr.integration_error(res.z, ["x_tip", "h_tip"])
        if error <= s["solver"]["integration_tolerance"]:
            break
        say(f"integration error estimate {error:.1e} m > {s['solver']['integration_tolerance']:g} m: "
            f"{2 * steps} RK4 steps per interval")
        z0 = res.z
        tr.close()
        tr, fmu = build(s, fmu, 2 * steps)
    res.iterations = iterations
    return tr, fmu, res, time.perf_counter() - t0


def run(s: dict, json_path: Path | None, out_dir: Path, quiet: bool = False) -> int:
    def progress(r):
        if not quiet:
            print(f"  iter {r.iteration:4d}  J {r.objective:12.5f}  inf_pr {r.inf_pr:9.2e}  inf_du {r.inf_du:9.2e}"
                  f"  mu {r.mu:8.1e}  {r.elapsed_s:7.1f} s", flush=True)

    tr, fmu, res, wall = plan(s, progress)
    try:
        check = resimulate(build_fmu(s["cable"]["n_links"]), s, phase_grids(tr, res.z), s["solver"]["control"],
                           tr.ocp.x_initial)
    except SimulationError as e:
        print(f"the re-simulation of the plan failed: {e}")
        nan = float("nan")
        check = {"trajectory": None, "miss_m": [nan] * len(s["pickup"]), "min_clearance_m": nan,
                 "verified": False, "peak_tension_N": nan, "min_tension_N": nan, "max_deflection_m": nan,
                 "resimulation_error": str(e)}
    out = summary(s, tr, res, check, wall)
    tr.close()
    fmu.close()
    print(f"IPOPT: {res.status_message} ({res.iterations} iterations, {wall:.1f} s)")
    print(f"J = {out['J']:.4f} m^2/s^3; pickups at " + ", ".join(f"{t:.3f} s" for t in out["event_times"]))
    print("re-simulated with CVode: miss " + ", ".join(f"{m:.4f} m" for m in out["miss_m"])
          + f"; min clearance {out['min_clearance_m']:.3f} m")
    print(f"shooting integrator: {tr.ocp.steps_per_interval} RK4 steps per interval, tip error estimate "
          f"{out['integration_error_m']:.1e} m (step doubling)")
    print(f"peak tension {out['peak_tension_N']:.1f} N (min {out['min_tension_N']:.1f} N); "
          f"max deflection {out['max_deflection_m']:.1f} m")
    if out["verified"]:
        print("VERIFIED")
    elif not res.converged:
        print(f"NOT VERIFIED: IPOPT did not converge ({out['status']}: {res.status_message})")
    else:
        print("NOT VERIFIED: the re-simulated plan misses a target or the terrain clearance")
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = json_path or out_dir / "summary.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(_json_safe(out), indent=2))
    figs = []
    if check["trajectory"] is not None:
        figs = plots.solve_figures(check["trajectory"], phase_grids(tr, res.z), s, out_dir, s["solver"]["control"])
    print(f"wrote {', '.join(str(f) for f in [json_path, *figs])}")
    sys.stdout.flush()
    return 0 if out["verified"] else 130 if res.interrupted else 1

