"""What the studies' figures and REPRODUCTION.md need of one case, read from its log."""

from __future__ import annotations

import numpy as np

from towcable.logs import record, runlog
from towcable.optimizer.plan import Plan
from towcable.problem.scenario import Scenario

TOPICS = {"/run/identity", "/solution", "/trajectory", "/summary"}  # not the 3-D scene


class CaseData:
    """A case's outcome, and from its log (when verified) its scenario, plan and re-simulated
    trajectory."""

    def __init__(self, outcome):
        self.outcome = outcome
        self.summary = outcome.summary
        log = runlog.read(outcome.log, TOPICS) if outcome.log.is_file() else None
        self.ok = bool(outcome.verified and log and log.first("/solution") and log.all("/trajectory"))
        if self.ok:
            ident = log.first("/run/identity")
            self.scenario = Scenario.from_dict(ident["scenario"])
            self.plan = Plan.from_dict(log.first("/solution"))
            self.traj = record.trajectory_array(log.all("/trajectory"), ident["state_names"], ident["n_links"])
            self.n = ident["n_links"]

    def control(self):
        """(t, u_reel) of the plan, sampled finely enough to show a constant control's steps."""
        t = np.linspace(0.0, self.plan.event_times[-1], 1000)
        return t, self.plan.control(t)
