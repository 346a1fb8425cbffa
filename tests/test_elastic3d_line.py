"""A 3-D plan re-simulated on the elastic line in three dimensions: in the vertical plane it
must snatch the line as the planar plan snatches the planar line, its tow point must fly
the plan's flight path however the aircraft turns, and a capture must keep the tip mass's
momentum along all three axes."""

import dataclasses

import numpy as np
import pytest

import towcable
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_cable3d_fmu, build_elastic3d_fmu
from towcable.model.cable3d_fmu import Cable3dFMU
from towcable.model.elastic_fmu import Elastic3dFMU
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.planning.elastic_line import momentum_capture, resimulate_elastic

FREE = ("u_reel", "a_speed", "turn_rate", "a_climb")


def _in_space(plan: Plan, speed: float, n: int) -> Plan:
    """The planar plan's states as the 3-D model's, in the vertical plane of a straight track."""
    with Cable3dFMU(build_cable3d_fmu(n)) as rigid:
        names = rigid.state_names
    planar = ["x_a", "h_a", "vx_a", "vh_a", *(f"{c}[{j}]" for c in ("theta", "omega") for j in range(1, n + 1)),
              "l1", "l1_dot"]

    def lift(x: np.ndarray) -> np.ndarray:
        out = np.zeros((len(x), len(names)))
        for k, name in enumerate(planar):
            out[:, names.index("V_a" if name == "vx_a" else name)] = x[:, k]
        assert np.all(out[:, names.index("V_a")] == speed)
        return out

    return dataclasses.replace(plan, phases=tuple(dataclasses.replace(ph, x=lift(ph.x)) for ph in plan.phases),
                               controls=("u_reel",), point=None)


def _turning(plan: Plan, scenario: towcable.Scenario) -> Plan:
    """The plan with the aircraft flying besides its reel: speed, turn and climb changing
    smoothly, its node states the rigid 3-D model's own under those controls."""
    n = scenario.cable.n_links
    phases, x = [], plan.phases[0].x[0]
    with Cable3dFMU(build_cable3d_fmu(n), scenario.model_parameters(), equilibrium=False) as rigid:
        for ph in plan.phases:
            s = ph.t - plan.phases[0].t[0]
            u = np.column_stack([ph.u, 0.3 * np.sin(0.2 * s), 0.04 * np.sin(0.15 * s), 0.2 * np.sin(0.3 * s)])
            table = ControlTable(FREE, ph.t, u)
            states, _ = integrate(rigid, x, ph.t, table, np.zeros(rigid.nu), 1e-10)
            phases.append(PhasePlan(ph.t, states, u))
            x = states[-1]
    return Plan(tuple(phases), "linear", None, FREE)


@pytest.fixture(scope="module")
def spatial(paper_run):
    """The paper's h_t = 40 m plan, and the same in space, with their scenarios."""
    planar = paper_run(40.0)
    scenario = planar.scenario.replace({"cable.dims": 3})
    assert planar.plan.control_kind == "linear"
    return planar, scenario, _in_space(planar.plan, scenario.aircraft.speed, scenario.cable.n_links)


def test_a_3d_plan_in_the_vertical_plane_snatches_the_elastic_line_as_the_planar_plan_does(spatial):
    planar, scenario, plan = spatial
    flat, space = resimulate_elastic(planar.scenario, planar.plan), resimulate_elastic(scenario, plan)
    assert flat.error is None and space.error is None
    assert space.peak_tension_N == pytest.approx(flat.peak_tension_N, rel=1e-7)
    assert space.peak_link == flat.peak_link and space.slack_links == flat.slack_links
    assert space.peak_time_s == pytest.approx(flat.peak_time_s, abs=1e-6)
    assert space.miss_m == pytest.approx(flat.miss_m, abs=1e-6)
    assert space.tow_offset_m < 1e-6 and flat.tow_offset_m < 1e-6


def test_the_elastic_line_s_tow_point_flies_the_plan_s_turning_climbing_path(spatial):
    _, scenario, plan = spatial
    turning = _turning(plan, scenario)
    y_a = [ph.x[-1][1] for ph in turning.phases]
    assert min(map(abs, y_a)) > 20.0  # the aircraft has left the track, so a wrong turn would show
    run = resimulate_elastic(scenario, turning)
    assert run.error is None
    assert run.tow_offset_m < 1e-3  # m, at each phase's end, after 20 s and more of turning


def test_a_capture_keeps_the_tip_mass_s_momentum_along_every_axis():
    with Elastic3dFMU(build_elastic3d_fmu(6), {"wind_cross": 5.0}) as fmu:
        x = fmu.x0 + np.random.default_rng(3).uniform(-0.5, 0.5, fmu.nx)
        (m_tip,) = fmu.outputs_at(x, np.zeros(fmu.nu), ["m_tip"])
        after = momentum_capture(fmu, x, 50.0, ("vx", "vy", "vh"))
        tip = [fmu.state_names.index(f"{c}[6]") for c in ("vx", "vy", "vh")]
        assert (m_tip + 50.0) * after[tip] == pytest.approx(m_tip * x[tip], rel=1e-14)
        rest = np.setdiff1d(np.arange(fmu.nx), tip)
        assert np.array_equal(after[rest], x[rest]) and np.all(x[tip] != 0.0)


def test_the_elastic_line_is_refused_under_an_orbit_by_name_before_anything_is_solved(spatial):
    orbit = towcable.load_scenario("orbit")
    with pytest.raises(ValueError, match=r"verify_on = 'elastic': .* aircraft.path = 'orbit' allows rigid"):
        towcable.solve(orbit, verify_on="elastic")
    with pytest.raises(ValueError, match=r"aircraft.path = 'orbit' allows rigid"):
        resimulate_elastic(orbit, spatial[2])
