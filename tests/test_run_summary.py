"""A solve's summary is one typed record: the dataclass, its JSON schema and what a log
holds agree field by field, and a logged summary reads back as the one that was written."""

import dataclasses
import json
import math
from importlib import resources

import jsonschema
import pytest

import towcable
from towcable.logs import runlog
from towcable import report
from towcable.planning.orbit import SteadyOrbit
from towcable.planning.run_summary import RunStatus, RunSummary

OPTIONAL = {"elastic", "orbit", "log"}  # absent unless asked for (--verify-on elastic, an orbit, a log written)


def summary_schema() -> dict:
    return json.loads((resources.files("towcable") / "schemas" / "summary.json").read_text())


def test_the_schema_names_every_field_of_the_summary_and_requires_all_but_the_optional():
    schema = summary_schema()
    names = [f.name for f in dataclasses.fields(RunSummary)]
    assert list(schema["properties"]) == names
    assert set(schema["required"]) == set(names) - OPTIONAL
    assert set(schema["properties"]["status"]["enum"]) == {s.value for s in RunStatus}


def test_a_logged_summary_is_valid_and_reads_back_as_the_summary_written(paper_run):
    run = paper_run(40.0)
    logged = towcable.read_log(run.log_path).first("/summary")
    jsonschema.validate(logged, summary_schema())
    again = RunSummary.from_dict(logged)
    assert runlog.json_safe(again.to_dict()) == logged == runlog.json_safe(run.summary.to_dict())
    assert again.status is RunStatus.CONVERGED and again.J == run.J and again.captures == run.summary.captures


def test_a_summary_missing_a_field_is_refused_by_name(paper_run):
    logged = towcable.read_log(paper_run(40.0).log_path).first("/summary")
    del logged["path_resolves"]
    with pytest.raises(ValueError, match="lacks path_resolves"):
        RunSummary.from_dict(logged)


def test_a_figure_not_measured_is_null_in_json_and_nan_when_read_back(paper_run):
    logged = towcable.read_log(paper_run(40.0).log_path).first("/summary")
    logged["J_mesh_error_rel"] = None
    assert math.isnan(RunSummary.from_dict(logged).J_mesh_error_rel)


def test_an_orbit_s_summary_round_trips_and_says_how_the_tip_circles(paper_run):
    orbit = SteadyOrbit(125.0, 44.97, 22.44, 38.82, 10.87, 24.23, 1142.7, 493.7, 22)
    summary = dataclasses.replace(paper_run(40.0).summary, orbit=orbit)
    assert RunSummary.from_dict(json.loads(json.dumps(summary.to_dict()))).orbit == orbit
    assert ("steady orbit: 125 m at 45.0 deg of bank; the tip circles 38.8 m from the centre at 10.87 m/s, 24.2 m up "
            "(settled after 22 turns, 494 s)") in report.summary_text(summary)
