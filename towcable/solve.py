"""`towcable solve`: plan, verify independently, report, draw."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from towcable.fmu_build import build_fmu
from towcable.fmu_build.build import build_key
from towcable.optimizer.nlp import solve
from towcable import plots, record, runlog
from towcable.pickup import build, phase_grids
from towcable.simulate import SimulationError
from towcable.verify import resimulate


def _status(res) -> str:
    """converged, settled (cost and feasibility stopped changing), interrupted or failed."""
    if res.converged:
        return "settled" if res.stalled else "converged"
    return "interrupted" if res.interrupted else "failed"


def summary(s: dict, tr, res, check: dict, wall_s: float, integration_error: float) -> dict:
    grids = phase_grids(tr, res.z)
    return {
        "scenario": s["name"],
        "status": _status(res),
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
        "integration_error_m": integration_error,
    }


MAX_STEPS = 64


def warm_start_point(tr, logged: dict) -> tuple[np.ndarray, dict | None]:
    """Initial point from a logged solution: exactly, with its multipliers, when the
    problem has the same shape; otherwise its states, controls and durations
    interpolated onto this mesh (primal only)."""
    shape = logged["shape"]
    if (shape["n"], shape["m"], shape["intervals"], shape["control"]) == (tr.n, tr.m, list(tr.N), tr.ocp.control_kind):
        warm = {"lambda": np.array(logged["lambda"]), "zl": np.array(logged["zl"]), "zu": np.array(logged["zu"])}
        return np.array(logged["z"]), warm
    if len(logged["phases"]) != tr.P or shape["n_states"] != tr.nx:
        raise ValueError("the logged solution has other phases or states than this problem: cannot warm-start")
    z = np.zeros(tr.n)
    for p, ph in enumerate(logged["phases"]):
        t = np.array(ph["t"])
        tau_old = (t - t[0]) / (t[-1] - t[0])
        x_old, u_old = np.array(ph["x"]), np.array(ph["u"])
        N = tr.N[p]
        tau = np.linspace(0.0, 1.0, N + 1)
        for k in range(N + 1):
            z[tr.node_slice(int(tr.node0[p]) + k)] = [np.interp(tau[k], tau_old, x_old[:, i]) for i in range(tr.nx)]
        if tr.ocp.control_kind == "linear":
            at = tau
        else:
            at = 0.5 * (tau[:-1] + tau[1:])
        if len(u_old) == len(tau_old):  # node values
            u = np.interp(at, tau_old, u_old)
        else:  # interval values
            u = u_old[np.minimum((at * len(u_old)).astype(int), len(u_old) - 1)]
        z[int(tr.u0[p]):int(tr.u0[p]) + tr.nu_phase[p]] = u
        z[tr.T0 + p] = ph["duration"]
    z[tr.node_slice(0)] = tr.ocp.x_initial
    return z, None


def plan(s: dict, progress=None, say=print, warm_from: dict | None = None):
    """Solves scenario s (from a logged solution if given); while the shooting
    integrator's error estimate exceeds solver.integration_tolerance, doubles the RK4
    steps and solves again from the last solution. Returns the transcription, the FMU,
    the IPOPT result, the wall time (s) and the integrator's tip-error estimate (m)."""
    t0 = time.perf_counter()
    tr, fmu = build(s)
    z0, warm = warm_start_point(tr, warm_from) if warm_from else (tr.guess(), None)
    iterations = 0
    while True:
        say(f"solving '{s['name']}': {tr.P} phases x {tr.N[0]} intervals, {tr.ocp.steps_per_interval} RK4 steps "
            f"each, {tr.n} variables, {tr.m} constraints" + (" (warm start)" if warm_from else ""))
        res = solve(tr, z0, s["solver"]["tolerance"], s["solver"]["max_iterations"],
                    s["solver"]["lbfgs_history"], progress, warm=warm)
        iterations += res.iterations
        steps = tr.ocp.steps_per_interval
        error = tr.integration_error(res.z, ["x_tip", "h_tip"])
        if (not res.converged or s["solver"]["steps_per_interval"] or 2 * steps > MAX_STEPS
                or error <= s["solver"]["integration_tolerance"]):
            break
        say(f"integration error estimate {error:.1e} m > {s['solver']['integration_tolerance']:g} m: "
            f"{2 * steps} RK4 steps per interval")
        z0, warm = res.z, None
        tr.close()
        tr, fmu = build(s, fmu, 2 * steps)
    res.iterations = iterations
    return tr, fmu, res, time.perf_counter() - t0, error


def run(s: dict, json_path: Path | None, out_dir: Path, quiet: bool = False, log_dir: Path | None = Path("logs"),
        given: dict | None = None, warm_start: Path | None = None, log_path: Path | None = None) -> int:
    """Plans, verifies, reports and draws scenario s, logging the run to an MCAP file
    in log_dir (None: no log) or at log_path. Returns the exit code: 0 verified, 1 not,
    130 interrupted."""
    n = s["cable"]["n_links"]
    fmu_path = build_fmu(n)
    warm_from = None
    if warm_start is not None:
        logged = runlog.read(warm_start)
        warm_from = logged.first("/solution")
        if warm_from is None:
            raise ValueError(f"{warm_start} holds no solution to warm-start from ({logged.state})")
    if log_path is None and log_dir is not None:
        log_path = Path(log_dir) / runlog.log_name(s)
    log = runlog.RunLogWriter(log_path) if log_path is not None else None
    if log:
        log.write("/run/identity", record.identity(given or s, s, fmu_path, build_key(n)), flush=True)

    def progress(r):
        if log:
            log.write("/solver/iteration", record.iteration(r), flush=True)
        if not quiet:
            print(f"  iter {r.iteration:4d}  J {r.objective:12.5f}  inf_pr {r.inf_pr:9.2e}  inf_du {r.inf_du:9.2e}"
                  f"  mu {r.mu:8.1e}  {r.elapsed_s:7.1f} s", flush=True)

    try:
        return _run(s, json_path, out_dir, log, progress, fmu_path, warm_from)
    finally:
        if log:
            log.close()


def _run(s, json_path, out_dir, log, progress, fmu_path, warm_from) -> int:
    tr, fmu, res, wall, error = plan(s, progress, warm_from=warm_from)
    grids = phase_grids(tr, res.z)
    try:
        check = resimulate(fmu_path, s, grids, s["solver"]["control"], tr.ocp.x_initial)
    except SimulationError as e:
        print(f"the re-simulation of the plan failed: {e}")
        nan = float("nan")
        check = {"trajectory": None, "miss_m": [nan] * len(s["pickup"]), "min_clearance_m": nan,
                 "verified": False, "peak_tension_N": nan, "min_tension_N": nan, "max_deflection_m": nan,
                 "resimulation_error": str(e)}
    out = summary(s, tr, res, check, wall, error)
    if log:
        out["log"] = str(log.path)
        log.write("/solution", record.solution(tr, res, grids))
        log.write("/summary", out, flush=True)
        if check["trajectory"] is not None:
            state_names = fmu.state_names
            for t, msg, scene in record.samples(check["trajectory"], grids, s, s["solver"]["control"], fmu.n,
                                                state_names):
                log.write("/trajectory", msg, t)
                log.write("/scene", scene, t)
    tr.close()
    fmu.close()
    report(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = json_path or out_dir / "summary.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(runlog.json_safe(out), indent=2))
    figs = []
    if check["trajectory"] is not None:
        figs = plots.solve_figures(check["trajectory"], grids, s, out_dir, s["solver"]["control"])
    print(f"wrote {', '.join(str(f) for f in [json_path, *figs])}" + (f"; log {log.path}" if log else ""))
    sys.stdout.flush()
    return 0 if out["verified"] else 130 if res.interrupted else 1


def report(out: dict) -> None:
    """Prints a run's summary."""
    print(f"IPOPT: {out['ipopt_message']} ({out['iterations']} iterations, {out['wall_s']:.1f} s)")
    print(f"J = {out['J']:.4f} m^2/s^3; pickups at " + ", ".join(f"{t:.3f} s" for t in out["event_times"]))
    print("re-simulated with CVode: miss " + ", ".join(f"{m:.4f} m" if m is not None else "-" for m in out["miss_m"])
          + f"; min clearance {_num(out['min_clearance_m'], '.3f')} m")
    print(f"shooting integrator: {out['rk4_steps_per_interval']} RK4 steps per interval, tip error estimate "
          f"{_num(out['integration_error_m'], '.1e')} m (step doubling)")
    print(f"peak tension {_num(out['peak_tension_N'], '.1f')} N (min {_num(out['min_tension_N'], '.1f')} N); "
          f"max deflection {_num(out['max_deflection_m'], '.1f')} m")
    if out["verified"]:
        print("VERIFIED")
    elif out["status"] in ("failed", "interrupted"):
        print(f"NOT VERIFIED: IPOPT did not converge ({out['status']}: {out['ipopt_message']})")
    else:
        print("NOT VERIFIED: the re-simulated plan misses a target or the terrain clearance")


def _num(value, fmt: str) -> str:
    return "-" if value is None or value != value else format(value, fmt)
