"""What `towcable solve` promises: optional bounds hold on the re-simulated plan, a solve
that fails or is interrupted says so, exits non-zero and still writes its summary."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

import towcable
from towcable.logs import runlog
from towcable.report import verdict_text


def solve_bounded(overrides):
    return towcable.solve(towcable.load_scenario("paper", {"terrain.height": 40.0, **overrides}))


def test_reel_acceleration_bound_holds():
    run = solve_bounded({"solver.u_reel_max": 7.0})  # unbounded plan peaks near 8.6
    assert run.verified
    assert max(np.max(np.abs(ph.u)) for ph in run.plan.phases) <= 7.0 + 1e-6


@pytest.mark.slow
def test_reel_rate_bound_holds_between_nodes():
    run = solve_bounded({"solver.l1_dot_max": 10.0})  # unbounded plan peaks near 12.6
    assert run.verified
    assert np.max(np.abs(run.trajectory["l1_dot"])) <= 10.0 + 1e-3


def test_minimum_tension_bound_holds_on_every_link(paper_run):
    """A margin 20 N above the lowest tension of any link in the plan made without it: the
    plan made with it keeps every link above it along the independent re-simulation."""
    plain = paper_run(40.0)
    bound = plain.summary.min_tension_N + 20.0
    run = towcable.solve(plain.scenario.replace({"solver.tension_min": bound}), warm_start=plain.plan)
    assert run.verified and run.J > plain.J
    # held at every node and step end; between samples the tension is not interpolated
    assert run.summary.min_tension_N >= bound * (1 - 1e-3)


def test_iteration_cap_ends_as_failed_with_the_last_infeasibility():
    run = towcable.solve(towcable.load_scenario("paper", {"solver.max_iterations": 3}))
    assert run.status == "failed" and not run.verified
    assert run.summary.iterations == 3
    assert "after 3 iterations, constraint violation" in run.summary.ipopt_message


def test_on_resimulated_is_given_the_plan_and_its_trajectory_before_the_log_holds_them(tmp_path):
    from towcable.logs import runlog

    seen = []

    def on_resimulated(plan, trajectory):
        log = runlog.read(next(tmp_path.glob("*.mcap")))
        seen.append((plan, trajectory, log.first("/solution"), log.all("/trajectory")))

    run = towcable.solve(towcable.load_scenario("paper", {"solver.max_iterations": 3}), log_dir=tmp_path,
                         on_resimulated=on_resimulated)
    [(plan, trajectory, logged_plan, logged_trajectory)] = seen
    assert plan is run.plan and trajectory is run.trajectory
    assert logged_plan is None and logged_trajectory == []
    assert runlog.read(run.log_path).first("/solution") is not None


def test_with_the_mesh_estimate_the_plan_is_handed_over_before_the_estimate_is_solved():
    events = []
    run = towcable.solve(towcable.load_scenario("paper", {"terrain.height": 40.0}),
                         on_iteration=lambda r: events.append("iteration"),
                         on_resimulated=lambda plan, trajectory: events.append((plan, trajectory)))
    [(plan, trajectory)] = [e for e in events if e != "iteration"]
    assert run.verified and run.summary.mesh_passes == 1
    assert plan is run.plan and trajectory is run.trajectory
    handed_at = events.index((plan, trajectory))
    assert 0 < handed_at < len(events) - 1  # iterations of the solve before it, of its estimate after it
    assert run.timings["verify_s"] > 0.0


def test_wall_time_cap_ends_as_failed_with_the_last_infeasibility():
    run = towcable.solve(towcable.load_scenario("paper", {"terrain.height": 110.0, "solver.max_wall_s": 0.5}))
    assert run.status == "failed" and not run.verified
    assert "wall-time cap of 0.5 s" in run.summary.ipopt_message
    assert "constraint violation" in run.summary.ipopt_message
    assert run.timings["solve_s"] < 10.0


def test_failed_solve_exits_nonzero_and_writes_its_summary(tmp_path):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "solve", "--out", str(tmp_path), "--no-log",
                        "--max-iterations", "3"], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    out = json.loads((tmp_path / "summary.json").read_text())
    assert out["status"] == "failed" and out["verified"] is False and out["iterations"] == 3
    assert "Traceback" not in r.stderr


def test_interrupted_solve_stops_cleanly_and_writes_its_summary(tmp_path):
    proc = subprocess.Popen([sys.executable, "-u", "-m", "towcable.cli", "solve", "--terrain-height", "110",
                             "--out", str(tmp_path), "--no-log"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if "iter    2" in line:
            proc.send_signal(signal.SIGINT)
            break
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    out = json.loads((tmp_path / "summary.json").read_text())
    assert out["status"] == "interrupted" and out["verified"] is False
    assert 2 <= out["iterations"] < 10
    assert "Traceback" not in err
    assert "INTERRUPTED" in rest and "VERIFIED" not in rest.replace("INTERRUPTED", "")


def test_a_solve_interrupted_after_a_verified_plan_is_interrupted_not_verified():
    """Ctrl-C during the mesh estimate, with a converged plan in hand: the plan is kept,
    the solve is not called verified, and the verdict says it was interrupted."""
    def stop(rec):
        if rec.stage.startswith("estimate") and rec.iteration == 1:
            os.kill(os.getpid(), signal.SIGINT)

    run = towcable.solve(towcable.load_scenario("paper", {"terrain.height": 0.0}), on_iteration=stop)
    assert run.status == "interrupted" and not run.verified and run.plan is not None
    assert [st.name.split(":")[0] for st in run.summary.stages][-1] == "estimate on the mesh halved"
    assert verdict_text(run.summary).startswith("INTERRUPTED")


def test_every_ipopt_iteration_is_counted_and_logged_with_its_stage(paper_run):
    run = paper_run(40.0)
    stages = run.summary.stages
    assert run.summary.iterations == sum(st.iterations for st in stages) > 0
    assert {st.name.split(":")[0] for st in stages} >= {"solve", "estimate on the mesh halved"}
    logged = runlog.read(run.log_path, {"/solver/iteration"}).all("/solver/iteration")
    # IPOPT reports its starting point (iteration 0) and then every iteration, in each stage
    for st in stages:
        counts = [m["iteration"] for m in logged if m["stage"] == st.name]
        assert counts == list(range(st.iterations + 1))
    assert len(logged) == run.summary.iterations + len(stages)


@pytest.mark.parametrize("flag, value, message", [
    ("--terrain-height", "-1", "terrain.height = -1.0 is out of range"),
    ("--gust", "nan", "wind.pulse_amplitude"),
    ("--set", "solver.mesh_tolerance=2", "solver.mesh_tolerance = 2.0 is out of range: allowed [0, 1)"),
    ("--set", "solver.hessian", "--set 'solver.hessian': expected section.key=value"),
    ("--set", "pickup.capture=elastic", "capture = 'elastic': allowed values are paper, impulsive"),
])
def test_solve_rejects_bad_study_parameters(flag, value, message):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "solve", flag, value], capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


def test_set_reads_its_values_as_toml():
    from towcable.cli import _settings

    assert _settings(["solver.mesh_tolerance=0", "terrain.height = 40.5", "solver.hessian=lbfgs",
                      'pickup.capture="impulsive"', "wind.points=[[0, 1], [100, 2]]"]) == {
        "solver.mesh_tolerance": 0, "terrain.height": 40.5, "solver.hessian": "lbfgs",
        "pickup.capture": "impulsive", "wind.points": [[0, 1], [100, 2]]}


@pytest.mark.parametrize("name", ["on_iteration", "on_mesh_pass", "on_resimulated"])
def test_a_callback_that_is_not_a_function_is_refused_by_name(name):
    with pytest.raises(TypeError, match=f"solve: {name} must be a function or None, got int"):
        towcable.solve(towcable.load_scenario("paper"), **{name: 1})
