"""What `towcable solve` promises: optional bounds hold on the re-simulated plan, a solve
that fails or is interrupted says so, exits non-zero and still writes its summary."""

import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from towcable import scenario
from towcable.pickup import phase_grids
from towcable.solve import plan, run
from towcable.verify import resimulate


def solve_and_resimulate(overrides):
    s = scenario.load(overrides={"terrain.height": 40.0, **overrides})
    tr, fmu, res, _, _ = plan(s, say=lambda message: None)
    check = resimulate(fmu.path, s, phase_grids(tr, res.z), "linear", tr.ocp.x_initial)
    fmu.close()
    return tr, res, check


def test_reel_acceleration_bound_holds():
    tr, res, check = solve_and_resimulate({"solver.u_reel_max": 7.0})  # unbounded plan peaks near 8.6
    assert res.converged and check["verified"]
    assert np.max(np.abs(res.z[tr.n_nodes * tr.nx:tr.T0])) <= 7.0 + 1e-6


def test_reel_rate_bound_holds_between_nodes():
    _, res, check = solve_and_resimulate({"solver.l1_dot_max": 10.0})  # unbounded plan peaks near 12.6
    assert res.converged and check["verified"]
    assert np.max(np.abs(check["trajectory"]["l1_dot"])) <= 10.0 + 1e-3


def test_minimum_tension_bound_holds():
    _, res, check = solve_and_resimulate({"solver.tension_min": 950.0})  # unbounded plan dips to 921 N
    assert res.converged and check["verified"]
    # held at every node and step end; between samples the tension is not interpolated
    assert check["min_tension_N"] >= 950.0 * (1 - 1e-3)


def test_failed_solve_says_so_exits_nonzero_and_writes_its_summary(tmp_path):
    s = scenario.load(overrides={"solver.max_iterations": 3})
    code = run(s, tmp_path / "summary.json", tmp_path, quiet=True)
    out = json.loads((tmp_path / "summary.json").read_text())
    assert code == 1
    assert out["status"] == "failed" and out["verified"] is False
    assert out["iterations"] == 3


def test_interrupted_solve_stops_cleanly_and_writes_its_summary(tmp_path):
    proc = subprocess.Popen([sys.executable, "-u", "-m", "towcable.cli", "solve", "--terrain-height", "110",
                             "--out", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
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
    assert "did not converge (interrupted" in rest


@pytest.mark.parametrize("flag, value, message", [
    ("--terrain-height", "-1", "terrain.height = -1.0 is out of range"),
    ("--gust", "nan", "wind.pulse_amplitude"),
])
def test_solve_rejects_bad_study_parameters(flag, value, message):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "solve", flag, value], capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
