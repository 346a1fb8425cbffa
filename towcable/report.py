"""Text of a run's summary, as the CLI and replay print it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from towcable.planning.run_summary import RunStatus

if TYPE_CHECKING:  # the flight's modules are imported by the commands that fly
    from towcable.problem.capture import Capture
    from towcable.planning.elastic_line import ElasticRun
    from towcable.flight.flight_summary import FlightSummary
    from towcable.planning.run_summary import RunSummary


def _num(value, fmt: str) -> str:
    return "-" if value is None or value != value else format(value, fmt)


def summary_text(summary: RunSummary) -> str:
    """A run's summary in a few lines, ending with its verdict."""
    lines = [
        f"IPOPT: {summary.ipopt_message} ({summary.iterations} iterations, {summary.wall_s:.1f} s, "
        f"{summary.hessian} Hessian)",
        f"J = {summary.J:.4f} m^2/s^3; pickups at " + ", ".join(f"{t:.3f} s" for t in summary.event_times),
        "re-simulated (adaptive Dormand-Prince): miss " + ", ".join(_num(m, ".4f") + " m" for m in summary.miss_m)
        + f"; min clearance {_num(summary.min_clearance_m, '.3f')} m",
        f"shooting integrator: {summary.rk4_steps_per_interval} RK4 steps per interval, tip error estimate "
        f"{_num(summary.integration_error_m, '.1e')} m (step doubling)",
        f"peak tension {_num(summary.peak_tension_N, '.1f')} N (min {_num(summary.min_tension_N, '.1f')} N); "
        f"max deflection {_num(summary.max_deflection_m, '.1f')} m",
    ]
    if summary.path_resolves:
        lines.insert(4, f"re-planned {summary.path_resolves} time(s) with the RK4 steps doubled: the re-simulated "
                        "plan broke the clearance or the tension margin between the path constraints' points")
    if summary.mesh_passes:
        lines.insert(4, f"control mesh: {' and '.join(map(str, summary.intervals_per_phase))} intervals after "
                        f"{summary.mesh_passes} refinement pass(es), J error estimate "
                        f"{_num(summary.J_mesh_error_rel, '.1e')} (relative): {summary.mesh_reason}")
    lines += [capture_text(k, c) for k, c in enumerate(summary.captures, start=1) if c.payload_mass_kg > 0]
    if summary.elastic:
        lines.append(elastic_text(summary.elastic))
    if summary.orbit:
        o = summary.orbit
        lines.insert(0, f"steady orbit: {o.radius_m:g} m at {o.bank_deg:.1f} deg of bank; the tip circles "
                        f"{o.tip_radius_m:.1f} m from the centre at {o.tip_speed_mps:.2f} m/s, {o.tip_height_m:.1f} m "
                        f"up (settled after {o.turns} turns, {o.settle_s:.0f} s)")
    lines.append(verdict_text(summary))
    return "\n".join(lines)


def verdict_text(summary: RunSummary) -> str:
    """The verdict line: an interrupted solve is INTERRUPTED whatever its plan; a plan not
    verified says which checks failed and by how much."""
    if summary.status is RunStatus.INTERRUPTED:
        return "INTERRUPTED: the solve was stopped before it finished; its plan is not an answer"
    if summary.verified:
        return "VERIFIED"
    if summary.status is RunStatus.FAILED:
        return f"NOT VERIFIED: IPOPT did not converge ({summary.ipopt_message})"
    return "NOT VERIFIED: " + "; ".join(summary.failures or ["the re-simulation could not be run"])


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


def capture_text(k: int, capture: Capture) -> str:
    """One capture of a summary, in a line."""
    head = (f"capture {k} ({capture.model}, {capture.payload_mass_kg:g} kg): "
            f"tip at {capture.tip_ground_speed_mps:.2f} m/s; ")
    if capture.model == "paper":
        return head + f"{capture.impulse_ignored_Ns:.0f} N s given to the payload by no part of the cable"
    return head + (f"impulse {capture.tow_point_impulse_Ns:.0f} N s at the tow point, "
                   f"{capture.impulse_winch_Ns:.0f} N s on the winch, up to {capture.largest_link_impulse_Ns:.0f} N s "
                   f"in a link; {capture.energy_dissipated_J / 1e3:.1f} kJ dissipated")


def elastic_text(elastic: ElasticRun) -> str:
    """The plan's re-simulation on the elastic line, in a line."""
    head = f"elastic line (EA {elastic.EA_N:.4g} N, damping ratio {elastic.damping_ratio:g}): "
    if elastic.error:
        return head + f"not run: {elastic.error}"
    slack = (("links " + ", ".join(map(str, elastic.slack_links)) + " went slack") if elastic.slack_links
             else "no link slack")
    return head + (f"peak tension {elastic.peak_tension_N:.0f} N at {elastic.peak_time_s:.2f} s in link "
                   f"{elastic.peak_link}; {slack}; tip misses " + ", ".join(f"{m:.2f} m" for m in elastic.miss_m))


def flight_text(summary: FlightSummary) -> str:
    """A flight's summary in a few lines, ending with its verdict."""
    loop = "open loop" if summary.open_loop else "guided"
    aborted = summary.aborted or (False,) * len(summary.captured)
    rejoined = summary.rejoined or (False,) * len(summary.captured)
    targets = zip(summary.captured, summary.miss_m, aborted, rejoined)
    strike = f"; GROUND STRIKE at {summary.ground_strike_s:.2f} s" if summary.ground_strike else ", no ground strike"
    lines = [
        f"{loop} flight on a {summary.truth_links}-link elastic truth, {summary.flight_s:.2f} s flown "
        f"({summary.wall_s:.1f} s of computing)",
        "targets: " + "; ".join(f"{k}: {_target_word(captured, gave_up, again)}, closest {_num(miss, '.3f')} m"
                                 for k, (captured, miss, gave_up, again) in enumerate(targets, start=1)),
        f"tip clearance at least {_num(summary.min_clearance_m, '.2f')} m" + strike,
        f"J flown {summary.J_flown:.3f} m^2/s^3; peak tension {summary.peak_tension_N:.0f} N",
    ]
    if not summary.open_loop:
        lines.append(replans_text(summary))
    verdict = "ALL CAPTURED" if summary.all_captured else "NOT ALL CAPTURED"
    gave_up = ", ABORTED SAFELY" if any(aborted) and not summary.ground_strike else ""
    lines.append(verdict + gave_up + (", GROUND STRIKE" if summary.ground_strike else ""))
    return "\n".join(lines)


def _target_word(captured: bool, aborted: bool, rejoined: bool) -> str:
    word = "captured" if captured else "aborted (go-around)" if aborted else "missed"
    return word + (" after a go-around and a rejoin" if rejoined and not aborted else "")


def replans_text(summary: FlightSummary) -> str:
    """A guided flight's re-plans, in a line: how they ended and their wall times."""
    return (f"re-plans: {summary.replans} ({summary.replan_failures} failed, {summary.replan_fallbacks} fallbacks, "
            f"{summary.replan_feasible_only} feasible within their budget); wall time median "
            f"{_num(summary.replan_s_median, '.3f')} s, p95 {_num(summary.replan_s_p95, '.3f')} s, max "
            f"{_num(summary.replan_s_max, '.3f')} s; "
            + ("every plan ready within its interval" if summary.realtime_ok else "NOT REAL-TIME"))
