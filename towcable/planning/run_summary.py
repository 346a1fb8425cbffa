"""A solve's summary as a typed record: what `towcable solve --json` writes and a run log's
/summary message holds (schemas/summary.json), with its verdict's every figure."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import Enum
from typing import Any

from towcable.problem.capture import Capture
from towcable.planning.elastic_line import ElasticRun
from towcable.planning.orbit import SteadyOrbit
from towcable.optimizer.ocp_solver import SolveStage


class RunStatus(str, Enum):
    """How the solve ended: converged; settled (cost and feasibility stopped changing);
    interrupted (Ctrl-C or a cap on wall time); failed."""

    CONVERGED = "converged"
    SETTLED = "settled"
    INTERRUPTED = "interrupted"
    FAILED = "failed"


def _number(value: Any) -> float:
    """A logged number: JSON's null stands for NaN (a figure that was not measured)."""
    return math.nan if value is None else float(value)


def _numbers(values: Any) -> tuple[float, ...]:
    return tuple(_number(v) for v in values)


@dataclass(frozen=True)
class RunSummary:
    """The results of one solve and their independent verification (SI units; NaN where a
    figure was not measured, e.g. the plan was not re-simulated)."""

    scenario: str
    status: RunStatus
    ipopt_status: int  # IPOPT's ApplicationReturnStatus of the last pass
    ipopt_message: str
    verified: bool
    failures: tuple[str, ...]  # every check failed, each with its figures
    J: float  # integral of u_reel^2, m^2/s^3
    event_times: tuple[float, ...]  # s, the end of each phase (a capture)
    iterations: int  # IPOPT iterations of every stage, added up
    stages: tuple[SolveStage, ...]  # every IPOPT run, in order
    hessian: str  # of the last pass: "cost" or "lbfgs"
    wall_s: float  # planning, less the re-simulations
    miss_m: tuple[float, ...]  # the re-simulated tip's distance to each target
    min_clearance_m: float  # the re-simulated tip above terrain, at least
    peak_tension_N: float  # of any link
    min_tension_N: float  # of any link
    max_deflection_m: float
    intervals_per_phase: tuple[int, ...]
    rk4_steps_per_interval: int
    path_resolves: int  # re-plans with the RK4 steps doubled for the path constraints
    integration_error_m: float  # step-doubling estimate on the tip
    J_mesh_error_rel: float  # NaN: not estimated (solver.mesh_tolerance = 0)
    mesh_passes: int
    mesh_reason: str
    captures: tuple[Capture, ...]  # one per target, at the end of its phase
    elastic: ElasticRun | None = None  # the elastic line's re-simulation, when asked
    orbit: SteadyOrbit | None = None  # the steady orbit the plan starts from (aircraft.path = orbit)
    log: str | None = None  # the run log's path, when one was written

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of schemas/summary.json (NaN stays NaN; runlog.json_safe makes it null)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("log", "orbit") and value is None:
                continue
            if f.name == "status":
                value = value.value
            elif f.name in ("stages", "captures"):
                value = [item.to_dict() for item in value]
            elif f.name in ("elastic", "orbit"):
                value = None if value is None else value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RunSummary":
        """A summary as a log or `--json` holds it; one lacking a field is refused, by name."""
        missing = [f.name for f in fields(cls) if f.name not in d and f.name not in ("elastic", "orbit", "log")]
        if missing:
            raise ValueError(f"the run summary lacks {', '.join(missing)} (written by another version?)")
        return cls(
            scenario=str(d["scenario"]), status=RunStatus(d["status"]), ipopt_status=int(d["ipopt_status"]),
            ipopt_message=str(d["ipopt_message"]), verified=bool(d["verified"]),
            failures=tuple(str(m) for m in d["failures"]), J=_number(d["J"]),
            event_times=_numbers(d["event_times"]), iterations=int(d["iterations"]),
            stages=tuple(SolveStage.from_dict(st) for st in d["stages"]), hessian=str(d["hessian"]),
            wall_s=_number(d["wall_s"]), miss_m=_numbers(d["miss_m"]),
            min_clearance_m=_number(d["min_clearance_m"]), peak_tension_N=_number(d["peak_tension_N"]),
            min_tension_N=_number(d["min_tension_N"]), max_deflection_m=_number(d["max_deflection_m"]),
            intervals_per_phase=tuple(int(k) for k in d["intervals_per_phase"]),
            rk4_steps_per_interval=int(d["rk4_steps_per_interval"]), path_resolves=int(d["path_resolves"]),
            integration_error_m=_number(d["integration_error_m"]), J_mesh_error_rel=_number(d["J_mesh_error_rel"]),
            mesh_passes=int(d["mesh_passes"]), mesh_reason=str(d["mesh_reason"]),
            captures=tuple(Capture.from_dict(c) for c in d["captures"]),
            elastic=None if d.get("elastic") is None else ElasticRun.from_dict(d["elastic"]),
            orbit=None if d.get("orbit") is None else SteadyOrbit.from_dict(d["orbit"]), log=d.get("log"))

    @property
    def interrupted(self) -> bool:
        return self.status is RunStatus.INTERRUPTED
