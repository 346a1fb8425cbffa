"""A flight's MCAP log, written as the flight goes (a FlightObserver): its identity and
the actual wind first (and the Foxglove scene's terrain and targets), then the first
plan, every re-plan (flushed as it happens, so a killed flight keeps every re-plan
written so far), the truth at 20 Hz with a Foxglove scene of the true cable and the
planned tip path, the filter's tip against the truth's (if a filter flew) and the summary
at the end; a flight in 3-D with the truth's y too. Read back, it gives the flight for
replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from towcable.logs import record, runlog
from towcable.flight.actual_wind import ActualWind
from towcable.fmu_build import build_elastic3d_fmu, build_elastic_fmu
from towcable.fmu_build.build import build_key
from towcable.flight.filter_estimate import TipTrack
from towcable.flight.wind_preview import WindTrack
from towcable.flight.flight_summary import FlightSummary
from towcable.flight.guidance import FlightResult, field_duration_s
from towcable.flight.guidance_options import GuidanceOptions
from towcable.model import ELASTIC3D_TABLE_PATH, ELASTIC_TABLE_PATH, VariableTable
from towcable.optimizer.plan import Plan
from towcable.flight.replan import Replan
from towcable.problem.scenario import Scenario
from towcable.problem.terrain import profile

PLAN_COLOR = (0.1, 0.7, 0.2, 1.0)
SAMPLED = ("time", "u_reel", "clearance", "mass", "x_tip", "h_tip", "tension")  # a truth sample's own fields
LOG_KEY = "log"  # what the logged summary adds to the flight's: the log's path


class FlightLog:
    """Writes one flight's log at `path`; scene False leaves the 3-D scene out (smaller
    logs, e.g. for Monte Carlo flights); truth: the truth's scenario, if not the planning one."""

    def __init__(self, path: str | Path, scenario: Scenario, wind: ActualWind, options: GuidanceOptions,
                 scene: bool = True, truth: Scenario | None = None):
        duration_s = field_duration_s(scenario)
        self.scene, self.tip_path = scene, ()
        self.writer = runlog.RunLogWriter(path)
        self.path = self.writer.path
        links, self.spatial = options.truth_links, scenario.cable.dims == 3
        truth_fmu = (build_elastic3d_fmu if self.spatial else build_elastic_fmu)(links)
        ident = record.identity(scenario.to_dict(), scenario.to_dict(), truth_fmu, build_key(scenario.cable.n_links))
        ident.update({"kind": "flight", "wind": wind.to_dict(), "options": options.to_dict(),
                      "truth": None if truth is None else truth.to_dict()})
        self.writer.write("/run/identity", ident, flush=True)
        x, u, w = wind.profile(scenario, duration_s)
        self.writer.write("/flight/wind", {"wind": wind.to_dict(), "x": x.tolist(), "u": u.tolist(),
                                           "w": w.tolist()}, flush=True)
        self.links, self.state_names = links, truth_state_names(links, scenario.cable.dims)
        if scene:
            xs = np.linspace(scenario.aircraft.x0 - scenario.cable.length,
                             scenario.aircraft.x0 + scenario.aircraft.speed * duration_s, 120)
            ground = list(zip(xs.tolist(), profile(scenario.terrain, xs).tolist()))
            self.writer.write("/scene/static", record.static_scene(0.0, ground, scenario), 0.0, flush=True)

    def first_plan(self, plan: Plan, tip_path: tuple) -> None:
        self.tip_path = tip_path
        self.writer.write("/solution", plan.to_dict(), flush=True)

    def replan(self, r: Replan) -> None:
        if r.plan is not None:
            self.tip_path = r.tip_path
        self.writer.write("/flight/replan", r.to_dict(), r.t_s, flush=True)

    def sample(self, row: dict) -> None:
        t, n = row["time"], self.links
        axes = "xyh" if self.spatial else "xh"
        masses = {c: [row[f"{c}[{j}]"] for j in range(1, n + 1)] for c in axes}
        state = [row[name] for name in self.state_names]
        msg = {k: row[k] for k in (*SAMPLED, "y_tip") if k in row}
        self.writer.write("/flight/truth", {**msg, **masses, "state": state}, t)
        if self.scene:
            cable = [tuple(row[f"{c}_a"] for c in axes)] + list(zip(*(masses[c] for c in axes)))
            self.writer.write("/scene", self._scene(t, cable), t)

    def _scene(self, t: float, cable: list) -> dict:
        """The true cable (its points (x, h) or (x, y, h)) and the planned tip path at time t."""
        entities = [record.entity(t, "cable", lines=[record.line(cable, record.CABLE_COLOR, 3.0)],
                                  spheres=[record.sphere(p[0], p[-1], 3.0, record.CABLE_COLOR,
                                                         p[1] if len(p) == 3 else 0.0) for p in cable[1:]])]
        if self.tip_path:
            entities.append(record.entity(t, "planned tip path", lines=[record.line(self.tip_path, PLAN_COLOR, 2.0)]))
        return {"deletions": [], "entities": entities}

    def finish(self, result: FlightResult) -> None:
        if result.estimate is not None:
            self.writer.write("/flight/estimate", result.estimate.to_dict())
        if result.preview is not None:
            self.writer.write("/flight/wind_preview", result.preview.to_dict())
        self.writer.write("/flight/summary", {**result.summary.to_dict(), LOG_KEY: str(self.path)}, flush=True)
        self.close()

    def close(self) -> None:
        self.writer.close()


def read_flight(path: str | Path) -> tuple[runlog.RunLog, FlightResult]:
    """A flight from its log alone (its summary None if the flight did not end)."""
    log = runlog.read(path, {"/run/identity", "/flight/truth", "/flight/replan", "/flight/summary", "/solution",
                             "/flight/estimate", "/flight/wind_preview"})
    ident = log.first("/run/identity")
    if ident is None or ident.get("kind") != "flight":
        raise ValueError(f"{path} is not a flight log (towcable fly)")
    rows = log.all("/flight/truth")
    trajectory: dict = {}
    if rows:
        trajectory = {k: [r[k] for r in rows] for k in (*SAMPLED, "y_tip") if k in rows[0]}
        dims = ident["scenario"]["cable"].get("dims", 2)
        for i, name in enumerate(truth_state_names(ident["options"]["truth_links"], dims)):
            trajectory[name] = [r["state"][i] for r in rows]
    first, summary, estimate = log.first("/solution"), log.first("/flight/summary"), log.first("/flight/estimate")
    preview = log.first("/flight/wind_preview")
    result = FlightResult(Scenario.from_dict(ident["scenario"]), ActualWind.from_dict(ident["wind"]),
                          GuidanceOptions.from_dict(ident["options"]),
                          None if summary is None else FlightSummary.from_dict(
                              {k: v for k, v in summary.items() if k != LOG_KEY}), trajectory,
                          tuple(Replan.from_dict(r) for r in log.all("/flight/replan")),
                          None if first is None else Plan.from_dict(first),
                          None if ident.get("truth") is None else Scenario.from_dict(ident["truth"]),
                          None if estimate is None else TipTrack.from_dict(estimate),
                          None if preview is None else WindTrack.from_dict(preview))
    return log, result


def truth_state_names(links: int, dims: int = 2) -> list[str]:
    """The states of the truth's elastic line of `links` links in `dims` dimensions."""
    return VariableTable(links, ELASTIC3D_TABLE_PATH if dims == 3 else ELASTIC_TABLE_PATH).state_names
