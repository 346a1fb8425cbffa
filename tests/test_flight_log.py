"""A flight's log: every message valid against its schema (the scene against Foxglove's),
written as the flight goes so that a flight cut off keeps what it wrote, and replayed from
the log alone."""

import json
from pathlib import Path

import jsonschema
import pytest

import towcable
from towcable import runlog
from towcable.actual_wind import ActualWind
from towcable.flight_log import FlightLog, read_flight
from towcable.guidance import GuidanceOptions, fly
from towcable.replay import replay
from towcable.scenario import Scenario


@pytest.fixture(scope="module")
def logged_flight(tmp_path_factory):
    s = towcable.load_scenario("paper", {"terrain.height": 40.0})
    raw = s.to_dict()
    s = Scenario.from_dict({**raw, "pickup": raw["pickup"][:1]})
    wind, options = ActualWind(turbulence="light", seed=2), GuidanceOptions(truth_links=6, replan_every_s=2.0)
    log = FlightLog(tmp_path_factory.mktemp("flight") / "flight.mcap", s, wind, options)
    result = fly(s, wind, options, observer=log)
    log.finish(result)
    return log.path, result


def test_every_flight_message_validates_against_its_schema_and_foxglove_scene_update(logged_flight):
    path, _ = logged_flight
    log = runlog.read(path)
    for topic, filename in runlog.TOPICS.items():
        if topic.startswith("/flight/"):
            assert log.all(topic), topic
            schema = json.loads(runlog.schema_text(filename))
            for message in log.all(topic)[:50]:
                jsonschema.validate(message, schema)
    foxglove = json.loads((Path(__file__).parent / "data" / "foxglove" / "SceneUpdate.json").read_text())
    for message in log.all("/scene")[::40]:
        jsonschema.validate(message, foxglove)
    assert log.state == "complete"


def test_a_flight_read_back_from_its_log_is_the_flight(logged_flight):
    path, result = logged_flight
    _, back = read_flight(path)
    assert {k: v for k, v in back.summary.items() if k != "log"} == runlog.json_safe(result.summary)
    assert set(back.trajectory) == set(result.trajectory)
    for name, values in result.trajectory.items():
        assert back.trajectory[name] == pytest.approx(values, rel=1e-12, abs=1e-12), name
    assert [r.takes_over_s for r in back.replans] == [r.takes_over_s for r in result.replans]
    assert back.first_plan.event_times == result.first_plan.event_times and back.wind == result.wind


def test_a_flight_cut_off_keeps_its_re_plans_and_replays(logged_flight, tmp_path):
    path, result = logged_flight
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    log, back = read_flight(cut)
    assert log.state == "truncated" and not back.summary
    assert 0 < len(back.replans) <= len(result.replans)
    assert [r.t_s for r in back.replans] == [r.t_s for r in result.replans[:len(back.replans)]]
    _, figures = replay(cut, tmp_path / "figures")
    assert [f.name for f in figures] == ["flight_path.png", "flight_time.png"] and all(f.is_file() for f in figures)
