"""A sweep's case and its outcome, as data: what the sweep machinery (towcable.studies.sweep) hands
the figures and verdicts of its cases, which need none of it."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from towcable.optimizer.plan import Plan

if TYPE_CHECKING:
    from towcable.planning.run_summary import RunSummary


@dataclass
class Case:
    """One case of a sweep: its label (in its log's name and the results table), the scenario
    keys it sets, where it lies in the sweep and which cases it may warm-start from."""

    label: str
    overrides: dict  # dotted scenario keys -> values
    coords: tuple  # position in the sweep, for the nearest-neighbour continuation
    chain: str = ""  # cases of one chain warm-start only from each other
    seed: str = ""  # the label of a case of another chain this one may also start from


@dataclass
class Outcome:
    """What a case's solve gave: its summary (None if it did not run), its log, the starts it
    tried, whether it was reused from an existing log (skipped) and its plan."""

    case: Case
    summary: RunSummary | None
    log: Path
    attempts: list[str] = field(default_factory=list)
    skipped: bool = False
    plan: Plan | None = None  # the solved plan, for neighbours to warm-start from
    wall_s: float = 0.0  # the case's solves, retries included

    @property
    def verified(self) -> bool:
        return self.summary is not None and self.summary.verified


def case_id(case: Case) -> str:
    """The case's label as it stands in its log's name."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", case.label)
