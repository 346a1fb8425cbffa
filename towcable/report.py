"""Text of a run's summary, as the CLI and replay print it."""

from __future__ import annotations

from towcable.capture import Capture


def _num(value, fmt: str) -> str:
    return "-" if value is None or value != value else format(value, fmt)


def summary_text(out: dict) -> str:
    """A run's summary in a few lines, ending with its verdict."""
    lines = [
        f"IPOPT: {out['ipopt_message']} ({out['iterations']} iterations, {out['wall_s']:.1f} s, "
        f"{out.get('hessian', 'lbfgs')} Hessian)",
        f"J = {out['J']:.4f} m^2/s^3; pickups at " + ", ".join(f"{t:.3f} s" for t in out["event_times"]),
        "re-simulated (adaptive Dormand-Prince): miss " + ", ".join(_num(m, ".4f") + " m" for m in out["miss_m"])
        + f"; min clearance {_num(out['min_clearance_m'], '.3f')} m",
        f"shooting integrator: {out['rk4_steps_per_interval']} RK4 steps per interval, tip error estimate "
        f"{_num(out['integration_error_m'], '.1e')} m (step doubling)",
        f"peak tension {_num(out['peak_tension_N'], '.1f')} N (min {_num(out['min_tension_N'], '.1f')} N); "
        f"max deflection {_num(out['max_deflection_m'], '.1f')} m",
    ]
    if out.get("path_resolves"):
        lines.insert(4, f"re-planned {out['path_resolves']} time(s) with the RK4 steps doubled: the re-simulated plan "
                        "broke the clearance or the tension margin between the path constraints' points")
    if out.get("mesh_passes"):
        lines.insert(4, f"control mesh: {' and '.join(map(str, out['intervals_per_phase']))} intervals after "
                        f"{out['mesh_passes']} refinement pass(es), J error estimate "
                        f"{_num(out['J_mesh_error_rel'], '.1e')} (relative): {out.get('mesh_reason', '')}")
    lines += [capture_text(k, c) for k, c in enumerate(out.get("captures", []), start=1) if c["payload_mass_kg"] > 0]
    if out.get("elastic"):
        lines.append(elastic_text(out["elastic"]))
    lines.append(verdict_text(out))
    return "\n".join(lines)


def verdict_text(out: dict) -> str:
    """The verdict line: an interrupted solve is INTERRUPTED whatever its plan; a plan not
    verified says which checks failed and by how much."""
    if out["status"] == "interrupted":
        return "INTERRUPTED: the solve was stopped before it finished; its plan is not an answer"
    if out["verified"]:
        return "VERIFIED"
    if out["status"] == "failed":
        return f"NOT VERIFIED: IPOPT did not converge ({out['ipopt_message']})"
    return "NOT VERIFIED: " + "; ".join(out.get("failures") or ["the re-simulation could not be run"])


def stage_text(stage: str) -> str:
    """The heading of a solve's stage (an IPOPT run), as progress."""
    return f"  {stage}"


def iteration_text(r) -> str:
    """One IPOPT iteration, as progress."""
    return (f"  iter {r.iteration:4d}  J {r.objective:12.5f}  inf_pr {r.inf_pr:9.2e}  inf_du {r.inf_du:9.2e}"
            f"  mu {r.mu:8.1e}  {r.elapsed_s:7.1f} s")


def mesh_pass_text(p) -> str:
    """One refinement pass of the control mesh, as progress."""
    return (f"  mesh pass: {' and '.join(map(str, p.intervals))} intervals, J {p.J:.6f}; halved {p.J_fine:.6f}; "
            f"estimate {p.error_rel:.1e} (relative), {p.iterations} iterations, {p.wall_s:.1f} s")


def capture_text(k: int, c: dict) -> str:
    """One capture of a summary, in a line."""
    head = f"capture {k} ({c['model']}, {c['payload_mass_kg']:g} kg): tip at {c['tip_ground_speed_mps']:.2f} m/s; "
    if c["model"] == "paper":
        return head + f"{c['impulse_ignored_Ns']:.0f} N s given to the payload by no part of the cable"
    cap = Capture.from_dict(c)
    return head + (f"impulse {cap.tow_point_impulse_Ns:.0f} N s at the tow point, {cap.impulse_winch_Ns:.0f} N s on "
                   f"the winch, up to {cap.largest_link_impulse_Ns:.0f} N s in a link; "
                   f"{cap.energy_dissipated_J / 1e3:.1f} kJ dissipated")


def elastic_text(e: dict) -> str:
    """The plan's re-simulation on the elastic line, in a line."""
    head = f"elastic line (EA {e['EA_N']:.4g} N, damping ratio {e['damping_ratio']:g}): "
    if e["error"]:
        return head + f"not run: {e['error']}"
    slack = ("links " + ", ".join(map(str, e["slack_links"])) + " went slack") if e["slack_links"] else "no link slack"
    return head + (f"peak tension {e['peak_tension_N']:.0f} N at {e['peak_time_s']:.2f} s in link {e['peak_link']}; "
                   f"{slack}; tip misses " + ", ".join(f"{m:.2f} m" for m in e["miss_m"]))


def flight_text(out: dict) -> str:
    """A flight's summary in a few lines, ending with its verdict."""
    loop = "open loop" if out["open_loop"] else "guided"
    lines = [
        f"{loop} flight on a {out['truth_links']}-link elastic truth, {out['flight_s']:.2f} s flown "
        f"({out['wall_s']:.1f} s of computing)",
        "targets: " + "; ".join(f"{k}: {'captured' if c else 'missed'}, closest {_num(m, '.3f')} m"
                                 for k, (c, m) in enumerate(zip(out["captured"], out["miss_m"]), start=1)),
        f"tip clearance at least {_num(out['min_clearance_m'], '.2f')} m"
        + (f"; GROUND STRIKE at {out['ground_strike_s']:.2f} s" if out["ground_strike"] else ", no ground strike"),
        f"J flown {out['J_flown']:.3f} m^2/s^3; peak tension {out['peak_tension_N']:.0f} N",
    ]
    if not out["open_loop"]:
        lines.append(f"re-plans: {out['replans']} ({out['replan_failures']} failed, {out['replan_fallbacks']} "
                     f"fallbacks, {out['replan_feasible_only']} feasible within their budget); wall time median "
                     f"{_num(out['replan_s_median'], '.3f')} s, p95 {_num(out['replan_s_p95'], '.3f')} s, max "
                     f"{_num(out['replan_s_max'], '.3f')} s; "
                     + ("every plan ready within its interval" if out["realtime_ok"] else "NOT REAL-TIME"))
    verdict = "ALL CAPTURED" if all(out["captured"]) else "NOT ALL CAPTURED"
    lines.append(verdict + (", GROUND STRIKE" if out["ground_strike"] else ""))
    return "\n".join(lines)
