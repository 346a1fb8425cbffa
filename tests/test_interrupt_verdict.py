"""Interrupted is interrupted: a solve stopped by Ctrl-C after one of its passes had a
verified plan says INTERRUPTED and exits 130, as its summary says `interrupted`."""

import json
import os
import signal

from towcable import cli, report
from towcable.optimizer.ipopt_status import IPOPTStatus


def test_a_solve_interrupted_after_a_verified_pass_says_interrupted_and_exits_130(monkeypatch, tmp_path, capsys):
    starts = []
    line = report.iteration_text

    def ctrl_c_in_the_second_solve(rec) -> str:
        starts.extend([rec] if rec.iteration == 0 else [])
        if len(starts) == 2 and rec.iteration == 1:  # the mesh estimate's solve, after the first converged
            os.kill(os.getpid(), signal.SIGINT)
        return line(rec)

    monkeypatch.setattr(report, "iteration_text", ctrl_c_in_the_second_solve)
    code = cli.main(["solve", "--out", str(tmp_path), "--no-log", "--set", "solver.intervals_per_phase=6"])
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(starts) == 2 and summary["status"] == "interrupted"
    assert IPOPTStatus(summary["ipopt_status"]).solved  # the plan it stands on converged, in the pass before
    assert code == 130
    assert "INTERRUPTED" in printed and "\nVERIFIED" not in printed
