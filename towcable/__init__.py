"""TowCable: reel planning for an aircraft-towed flexible cable that snatches payloads.

The Python API (imported on first use, so that the lower layers, towcable.fmi,
towcable.model, towcable.fmu_build and towcable.optimizer, import without the
application):

    load_scenario(name_or_path="paper", overrides=None) -> Scenario
    solve(scenario, *, warm_start=None, log_dir=None, verify=True, verify_on="rigid") -> RunResult
    fly_standalone(scenario, plan) -> StandaloneFlight: the plan's reel table through the FMU alone (fmpy)
    fly(scenario, wind=ActualWind(), options=GuidanceOptions()) -> FlightResult: a guided flight
        through wind the planner does not know, on the elastic truth cable
    read_log(path) -> RunLog: a run's log, its scenario, summary, iterations, plan and trajectory
    run_study(cases, out, scenario_path=None, base_overrides=None, ...) -> list[Outcome]: a sweep
        of logged, verified solves by continuation, on Dask; its cases from custom_cases(sweeps)
        or paper_cases(name)
    Plan, RunResult, Scenario, ScenarioError, StandaloneFlight, ElasticRun, ActualWind,
    GuidanceOptions, FlightResult, RunLog, Case, Outcome
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from towcable.base.version import VERSION as __version__

_API = {
    "load_scenario": "towcable.problem.scenario",
    "Scenario": "towcable.problem.scenario",
    "ScenarioError": "towcable.problem.scenario",
    "solve": "towcable.planning.run",
    "RunResult": "towcable.planning.run",
    "Plan": "towcable.optimizer.plan",
    "fly_standalone": "towcable.planning.standalone",
    "StandaloneFlight": "towcable.planning.standalone",
    "ElasticRun": "towcable.planning.elastic_line",
    "fly": "towcable.flight.guidance",
    "FlightResult": "towcable.flight.guidance",
    "GuidanceOptions": "towcable.flight.guidance",
    "ActualWind": "towcable.flight.actual_wind",
    "read_log": "towcable.logs.runlog",
    "RunLog": "towcable.logs.runlog",
    "run_study": "towcable.studies.sweep",
    "custom_cases": "towcable.studies.sweep",
    "paper_cases": "towcable.studies.sweep",
    "Case": "towcable.studies.case",
    "Outcome": "towcable.studies.case",
}
_RENAMED = {"read_log": "read"}  # the API's name -> the module's
__all__ = ["load_scenario", "Scenario", "ScenarioError", "solve", "RunResult", "Plan", "fly_standalone",
           "StandaloneFlight", "ElasticRun", "fly", "FlightResult", "GuidanceOptions", "ActualWind", "read_log",
           "RunLog", "run_study", "custom_cases", "paper_cases", "Case", "Outcome", "__version__"]

if TYPE_CHECKING:
    from towcable.flight.actual_wind import ActualWind
    from towcable.planning.elastic_line import ElasticRun
    from towcable.flight.guidance import FlightResult, GuidanceOptions, fly
    from towcable.optimizer.plan import Plan
    from towcable.planning.standalone import StandaloneFlight, fly_standalone
    from towcable.problem.scenario import Scenario, ScenarioError, load_scenario
    from towcable.planning.run import RunResult, solve
    from towcable.logs.runlog import RunLog
    from towcable.logs.runlog import read as read_log
    from towcable.studies.sweep import custom_cases, paper_cases, run_study
    from towcable.studies.case import Case, Outcome


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name]), _RENAMED.get(name, name))
    raise AttributeError(f"module 'towcable' has no attribute {name!r}")
