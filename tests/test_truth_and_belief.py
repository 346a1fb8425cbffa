"""Truth apart from belief: the truth plant built from a scenario of its own (physical keys
alone), the guidance knowing it through its readout alone and the tip's mass by its own
belief; a ground strike that ends the flight; the winch's limits refused by name; and a
steady wind the forecast does not have."""

import math

import numpy as np
import pytest

import towcable
from towcable.cli import _flight_wind, _negative_values_joined, build_parser, main
from towcable.flight.actual_wind import ActualWind
from towcable.flight.guidance import GuidanceOptions, fly
from towcable.flight.planner import FMUPlanner
from towcable.flight.truth_plant import Readout, TruthPlant

READABLE = {"t", "x", "captures"}  # what the readout reads of the plant: the clock, the state measured, the passes
SIGNALS = {"state_names", "outputs"}  # and for the sensors to sample (Readout.signals), its states' names and outputs


class Guarded:
    """The truth plant as the readout sees it: a read of anything but READABLE (and SIGNALS,
    for a readout of no measure: the sensors' own) fails."""

    def __init__(self, plant: TruthPlant, sensors: bool):
        self._plant, self._readable = plant, READABLE | (SIGNALS if sensors else set())

    def __getattr__(self, name: str):
        if name not in self._readable:
            raise AssertionError(f"the guidance read the truth plant's {name}")
        return getattr(self._plant, name)


class MassSpy(FMUPlanner):
    """The FMU planner, noting every tip mass the guidance plans with."""

    def __init__(self, *args):
        super().__init__(*args)
        self.masses: set[float] = set()

    def remaining(self, target, mass, *args, **kwargs):
        self.masses.add(mass)
        return super().remaining(target, mass, *args, **kwargs)


@pytest.fixture(scope="module")
def paper40():
    return towcable.load_scenario("paper", {"terrain.height": 40.0})


@pytest.mark.parametrize("estimator", ["truth-map", pytest.param("ekf", marks=pytest.mark.slow)])
def test_the_guidance_knows_the_truth_by_its_readout_and_the_mass_by_its_own_estimate(paper40, monkeypatch,
                                                                                       estimator):
    s = paper40
    truth = s.replace({"body.mass": s.body.mass + 5.0, "pickup.0.payload_mass": s.pickup[0].payload_mass + 20.0,
                       "cable.CD_basic": 1.1 * s.cable.CD_basic})
    monkeypatch.setattr(TruthPlant, "readout",
                        lambda plant, measure=None: Readout(Guarded(plant, measure is None), measure))
    options = GuidanceOptions(truth_links=6, replan_every_s=2.0, replan_timing="latency", replan_iterations=8,
                              fallback_iterations=8, estimator=estimator)
    planner = MassSpy(s, options.replan_intervals, options.u_reel_max_mps2)
    try:
        flight = fly(s, ActualWind(), options, planner=planner, truth=truth)
    finally:
        planner.close()
    assert flight.summary.captured[0] and flight.summary.replans > 5
    if estimator == "truth-map":  # the belief: the planning scenario's masses, never the truth's
        assert planner.masses == {s.body.mass, s.body.mass + s.pickup[0].payload_mass}
    else:  # the filter's estimate, from the belief at the start
        estimates = {r.tip_mass_kg for r in flight.replans if r.tip_mass_kg is not None}
        assert planner.masses <= estimates | {s.body.mass} and len(estimates) > 3
        assert not planner.masses & {truth.body.mass, truth.body.mass + truth.pickup[0].payload_mass}
    flown = set(flight.trajectory["mass"])
    assert flown == {truth.body.mass, truth.body.mass + truth.pickup[0].payload_mass}
    assert flight.truth == truth and type(flight).from_dict(flight.to_dict()).truth == truth


@pytest.mark.parametrize("key", ["solver.max_iterations", "pickup.0.x", "aircraft.speed", "cable.n_links"])
def test_a_truth_apart_from_the_plan_outside_the_physical_keys_is_refused_by_the_key(paper40, key):
    value = {"solver.max_iterations": 5, "pickup.0.x": 410.0, "aircraft.speed": 50.0, "cable.n_links": 8}[key]
    with pytest.raises(ValueError, match=rf"truth key {key}: not a physical key"):
        fly(paper40, truth=paper40.replace({key: value}))


def test_the_command_line_refuses_a_truth_key_that_is_not_physical(capsys):
    assert main(["fly", "--truth-set", "solver.tolerance=1e-3", "--no-log"]) == 2
    assert "truth key solver.tolerance: not a physical key" in capsys.readouterr().err


@pytest.mark.slow
def test_an_open_loop_flight_in_the_paper_s_tail_gust_ends_at_its_ground_strike():
    s = towcable.load_scenario("paper")
    flight = fly(s, ActualWind(gust=10.0), GuidanceOptions(estimator="truth-map", open_loop=True))
    summary = flight.summary
    assert summary.ground_strike and summary.ground_strike_s == pytest.approx(17.1, abs=0.1)
    assert summary.ground_strike_h_m == pytest.approx(s.terrain.height_at(summary.ground_strike_x_m), abs=1e-6)
    assert flight.trajectory["time"][-1] == summary.ground_strike_s == summary.flight_s  # nothing flown after
    assert flight.trajectory["x_tip"][-1] == summary.ground_strike_x_m
    assert 10.0 < summary.ground_strike_speed_mps < 2 * s.aircraft.speed
    assert not any(summary.captured)


@pytest.mark.slow
def test_a_first_plan_beyond_the_winch_s_acceleration_is_refused_with_what_it_needs():
    s = towcable.load_scenario("paper", {"terrain.height": 100.0})
    with pytest.raises(ValueError, match=r"u_reel_max_mps2 \(--u-reel-max\) = 10 m/s\^2: the plan needs \|u_reel\| "
                                         r"up to 2\d\.\d m/s\^2"):
        fly(s, ActualWind(), GuidanceOptions(estimator="truth-map", truth_links=6))


@pytest.mark.parametrize("argv", [["--cosine-gust=-8,150,150", "--steady-wind=-5,1"],
                                  ["--cosine-gust", "-8,150,150", "--steady-wind", "-5,1"]])
def test_negative_wind_values_are_read_in_either_spelling(argv):
    args = build_parser().parse_args(_negative_values_joined(["fly", *argv]))
    wind = _flight_wind(args, towcable.load_scenario("paper"))
    assert wind.cosine == (-8.0, 150.0, 150.0) and wind.steady == (-5.0, 1.0)


def test_a_steady_wind_alone_is_along_track_and_out_of_range_is_refused(capsys):
    args = build_parser().parse_args(_negative_values_joined(["fly", "--steady-wind", "-5"]))
    assert _flight_wind(args, towcable.load_scenario("paper")).steady == (-5.0, 0.0)
    assert main(["fly", "--steady-wind", "60", "--no-log"]) == 2
    assert "--steady-wind = 60,0: allowed u and w in [-50, 50] m/s" in capsys.readouterr().err


@pytest.mark.parametrize("steady", [(5.0, 0.0), (-5.0, 0.0), (-5.0, 1.0)])
def test_the_truth_starts_from_its_towed_equilibrium_in_a_steady_wind(paper40, steady):
    with TruthPlant(paper40, ActualWind(steady=steady), 20) as plant:
        names = plant.fmu.state_names
        accelerations = plant.fmu.derivatives(plant.x, np.zeros(plant.fmu.nu))
        masses = [k for k, name in enumerate(names) if name.startswith(("vx[", "vh["))]
        assert np.max(np.abs(accelerations[masses])) < 1e-6
    with TruthPlant(paper40, ActualWind(), 20) as calm:
        (x_calm,) = calm.outputs(["x_tip"])
    with TruthPlant(paper40, ActualWind(steady=steady), 20) as plant:
        (x_tip,) = plant.outputs(["x_tip"])
    assert math.copysign(1.0, x_tip - x_calm) == math.copysign(1.0, steady[0])  # a tail wind blows it ahead


@pytest.mark.slow
@pytest.mark.parametrize("u", [5.0, -5.0])
def test_a_guided_flight_in_a_steady_wind_the_forecast_lacks_captures(paper40, u):
    options = GuidanceOptions(estimator="truth-map", truth_links=10, replan_timing="latency", replan_iterations=8,
                              fallback_iterations=8)
    flight = fly(paper40, ActualWind(steady=(u, 0.0)), options)
    assert flight.all_captured and not flight.summary.ground_strike


@pytest.mark.parametrize("shear", [("power", 10.0, 0.143), ("log", 10.0, 0.03)])
def test_the_truth_starts_from_its_towed_equilibrium_in_a_sheared_wind_stronger_aloft(paper40, shear):
    sheared = ActualWind(steady=(5.0, 0.0), shear=shear)
    with TruthPlant(paper40, sheared, 20) as plant:
        names = plant.fmu.state_names
        accelerations = plant.fmu.derivatives(plant.x, np.zeros(plant.fmu.nu))
        masses = [k for k, name in enumerate(names) if name.startswith(("vx[", "vh["))]
        assert np.max(np.abs(accelerations[masses])) < 1e-6
        (x_sheared,) = plant.outputs(["x_tip"])
    with TruthPlant(paper40, ActualWind(steady=(5.0, 0.0)), 20) as plant:
        (x_uniform,) = plant.outputs(["x_tip"])
    assert x_sheared > x_uniform + 1.0  # the cable hangs hundreds of metres above H_REF, where the wind is stronger


def test_a_shear_out_of_its_range_or_without_a_steady_wind_is_refused_by_name(capsys):
    with pytest.raises(ValueError, match=r"shear exponent alpha = 2 1: allowed range is \[0, 1\]"):
        ActualWind(steady=(5.0, 0.0), shear=("power", 10.0, 2.0))
    with pytest.raises(ValueError, match=r"shear roughness length z0 = 20 m: allowed range is \[1e-06, 10\]"):
        ActualWind(steady=(5.0, 0.0), shear=("log", 30.0, 20.0))
    with pytest.raises(ValueError, match="give LAW,H_REF,PARAMETER with LAW power or log"):
        ActualWind(shear=("cubic", 10.0, 0.1))
    assert main(["fly", "--shear", "power,10,0.143", "--no-log"]) == 2
    assert "--shear: shears the steady wind along +x; give it with --steady-wind U" in capsys.readouterr().err
    assert main(["fly", "--steady-wind", "5", "--shear", "log,1,3", "--no-log"]) == 2
    assert "--shear roughness length z0 = 3 m: allowed range is [1e-06, 10] and below the reference" in \
        capsys.readouterr().err
    args = build_parser().parse_args(["fly", "--steady-wind", "5", "--shear", "power,10,0.143"])
    wind = _flight_wind(args, towcable.load_scenario("paper"))
    assert wind.shear == ("power", 10.0, 0.143) and ActualWind.from_dict(wind.to_dict()) == wind
