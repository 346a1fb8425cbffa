"""The elastic line: each link an axial spring-damper carrying tension only, on the rigid
model's masses and loads. It must become the rigid cable as EA grows, hold the rigid
tension at rest, carry nothing when slack, and account for every joule."""

import dataclasses
import math

import numpy as np
import pytest

import towcable
from towcable.planning.elastic_line import ElasticRun, resimulate_elastic
from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_elastic_fmu
from towcable.model.elastic_fmu import ElasticFMU
from towcable.report import summary_text
from towcable.problem.scenario import ScenarioError

STEEL_EA = 6.283e5  # N: 2 mm steel wire, 200 GPa
ROUNDING_N = 1e-2  # ELASTIC_SLACK_ROUNDING_N of elastic.h
RTOL = 1e-9


def _tip_path(fmu, t: np.ndarray, u_reel: np.ndarray) -> np.ndarray:
    """The tip's (x, h) at times t from the instance's start under a linear u_reel(t)."""
    states, _ = integrate(fmu, fmu.x0, t, ControlTable(("u_reel",), t, u_reel), np.zeros(fmu.nu), RTOL)
    u = np.zeros(fmu.nu)
    return np.array([fmu.outputs_at(x, u, ["x_tip", "h_tip"]) for x in states])


def test_static_tension_matches_the_rigid_equilibrium_ever_closer_as_EA_grows(cable, elastic):
    rigid = cable(6)
    (t_rigid,) = rigid.outputs_at(rigid.x0, np.zeros(3), ["tension"])
    errors = []
    for EA in (STEEL_EA, 1e7, 1e9):
        fmu = elastic(6, {"EA": EA})
        rates = [k for k, name in enumerate(fmu.state_names) if name.startswith(("vx[", "vh["))]
        assert np.max(np.abs(fmu.derivatives(fmu.x0, np.zeros(3))[rates])) < 1e-6  # at rest in the aircraft's frame
        (t_elastic,) = fmu.outputs_at(fmu.x0, np.zeros(3), ["tension"])
        errors.append(abs(t_elastic - t_rigid) / t_rigid)
    assert errors[0] < 1e-5
    # first order in 1/EA: 16 and 100 times closer for EA 16 and 100 times stiffer
    assert errors[0] / errors[1] == pytest.approx(1e7 / STEEL_EA, rel=0.2)
    assert errors[1] / errors[2] == pytest.approx(100.0, rel=0.2)


def test_trajectory_converges_to_the_rigid_one_as_EA_grows(cable, elastic):
    """8 s of reeling out and in from the towed equilibrium: the tip's largest distance from
    the rigid cable's falls in proportion to 1/EA."""
    t = np.linspace(0.0, 8.0, 161)
    u_reel = np.where(t < 4.0, 1.0, -1.0)
    rigid = _tip_path(cable(6, equilibrium=True), t, u_reel)
    gaps = {EA: np.max(np.linalg.norm(_tip_path(elastic(6, {"EA": EA}), t, u_reel) - rigid, axis=1))
            for EA in (1e6, 1e7, 1e8)}
    assert gaps[1e6] < 2.0  # the paper's line stretches by about a metre
    assert gaps[1e6] / gaps[1e7] == pytest.approx(10.0, rel=0.3)
    assert gaps[1e7] / gaps[1e8] == pytest.approx(10.0, rel=0.3)


def test_a_slack_link_carries_no_tension(elastic):
    """In vacuum, with the tip 1 m short of its link's length below mass 1, the tip falls
    freely and the link carries nothing."""
    fmu = elastic(2, {"rho_air": 0.0})
    x = fmu.x0.copy()
    names = fmu.state_names
    x[names.index("h[2]")] = x[names.index("h[1]")] - 99.0
    x[names.index("x[2]")] = x[names.index("x[1]")]
    (tension, stretch) = fmu.outputs_at(x, np.zeros(3), ["tension_link[2]", "stretch[2]"])
    assert stretch == pytest.approx(-1.0)
    stiffness = fmu.table["EA"].start / fmu.table["l"].start
    assert tension == pytest.approx(ROUNDING_N**2 / (4 * stiffness * 1.0), rel=1e-6)  # the rounding's remainder: 4e-9 N
    xdot = fmu.derivatives(x, np.zeros(3))
    assert xdot[names.index("vh[2]")] == pytest.approx(-9.81, abs=1e-10)
    assert xdot[names.index("vx[2]")] == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("damping_ratio", [0.0, 0.2])
def test_energy_balance_holds_with_drag_and_damping(elastic, damping_ratio):
    """The energy of the masses and links changes by the work of the tow point and the air
    less what the dampers dissipate; a taut line swinging from a perturbed start."""
    fmu = elastic(6, {"EA": 1e6, "damping_ratio": damping_ratio})
    x = fmu.x0.copy()
    x[fmu.state_names.index("vx[6]")] += 3.0  # a kick to the tip: the line swings and stretches
    t = np.linspace(0.0, 4.0, 8001)
    states, _ = integrate(fmu, x, t, ControlTable(("u_reel",), t[[0, -1]], np.zeros(2)), np.zeros(3), 1e-11)
    y = np.array([fmu.outputs_at(s, np.zeros(3), ["energy", "power_external", "power_damping"]) for s in states])
    energy, net_power = y[:, 0], y[:, 1] - y[:, 2]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (net_power[1:] + net_power[:-1]) * np.diff(t))])
    assert np.all(y[:, 2] >= 0.0)
    scale = np.sum(np.abs(y[:, 1]) + y[:, 2]) * (t[1] - t[0])
    assert np.max(np.abs(energy - energy[0] - work)) < 1e-5 * scale
    if damping_ratio > 0.0:
        assert np.trapezoid(y[:, 2], t) > 1.0  # J: the dampers did dissipate


def test_a_uniform_wind_field_acts_as_the_same_shift_of_every_velocity(elastic):
    """The loads see only velocities relative to the air, and the springs only differences:
    in a field of uniform (u, w) the accelerations are those of still air at every velocity
    less (u, w), horizontal and vertical alike."""
    u_wind, w_wind = 4.0, -2.5
    field = {"field_n": 2, "field_x[1]": -1e5, "field_x[2]": 1e5, "field_u[1]": u_wind, "field_u[2]": u_wind,
             "field_w[1]": w_wind, "field_w[2]": w_wind}
    windy, still = elastic(6, field), elastic(6)
    names = still.state_names
    x = still.x0 + np.random.default_rng(5).uniform(-0.01, 0.01, still.nx)
    shifted = x.copy()
    for k, name in enumerate(names):
        if name.startswith(("vx", "vh")):
            shifted[k] -= u_wind if name.startswith("vx") else w_wind
    rates = [k for k, name in enumerate(names) if name.startswith(("vx[", "vh["))]
    u = np.array([0.3, 0.0, 0.0])
    assert windy.derivatives(x, u)[rates] == pytest.approx(still.derivatives(shifted, u)[rates], rel=1e-12, abs=1e-12)
    assert np.max(np.abs(windy.derivatives(x, u)[rates] - still.derivatives(x, u)[rates])) > 1e-2  # it blows


def test_a_wind_field_whose_abscissae_do_not_increase_is_refused(fmu_path):
    with pytest.raises(FMUError, match="field_x: must be strictly increasing over its first field_n entries"):
        ElasticFMU(build_elastic_fmu(6), {"field_n": 3, "field_x[1]": 0.0, "field_x[2]": 5.0, "field_x[3]": 5.0})


def test_outputs_derivatives_match_central_differences(elastic):
    """At a point where every link is taut well beyond the tension-only rounding."""
    fmu = elastic(6, {"wind_speed": -4.0})
    rng = np.random.default_rng(3)
    x = fmu.x0 + rng.uniform(-0.01, 0.01, fmu.nx)
    assert np.min(fmu.outputs_at(x, np.zeros(3), [f"tension_link[{j}]" for j in (1, 2, 3)])) > 100.0
    u = rng.uniform(-1.0, 1.0, 3)
    outputs = ["tension", "tension_link[2]", "stretch[3]", "energy", "power_external", "power_damping", "m_tip"]
    knowns = fmu.state_names + fmu.input_names
    z = np.concatenate([x, u])
    for k, known in enumerate(knowns):
        fmu.set_point(x, u)
        exact = fmu.directional(outputs + fmu.derivative_names, [known], np.ones(1))
        h = 1e-6 * max(1.0, abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        fd = [np.concatenate([fmu.outputs_at(w[:fmu.nx], w[fmu.nx:], outputs), fmu.derivatives(w[:fmu.nx], w[fmu.nx:])])
              for w in (zp, zm)]
        fd = (fd[0] - fd[1]) / (2 * h)
        assert np.linalg.norm(exact - fd) <= 1e-6 * max(np.linalg.norm(fd), 1.0), known


def test_paper_plan_on_the_elastic_line_reports_its_snatch(paper_run):
    """The paper's plan on 2 mm steel: the capture's snatch raises the peak tension above the
    rigid line's within about a second, in no link slack; a stiffer line misses less."""
    run = paper_run(0.0)
    steel = resimulate_elastic(run.scenario, run.plan)
    t_capture = run.plan.event_times[0]
    assert steel.error is None and steel.peak_tension_N > 1.5 * run.summary.peak_tension_N
    assert t_capture < steel.peak_time_s < t_capture + 1.5 and steel.peak_link == 1
    stiff = resimulate_elastic(run.scenario.replace({"cable.EA": 100 * STEEL_EA}), run.plan)
    assert stiff.miss_m[0] < 0.05 * steel.miss_m[0]
    assert ElasticRun.from_dict(steel.to_dict()) == steel


def test_solve_verify_on_elastic_puts_the_elastic_run_in_the_summary(paper_run):
    s = paper_run(0.0).scenario
    run = towcable.solve(s, warm_start=paper_run(0.0).plan, verify_on="elastic")
    e = run.summary.elastic
    assert e.EA_N == STEEL_EA and e.peak_tension_N > run.summary.peak_tension_N
    assert f"peak tension {e.peak_tension_N:.0f} N" in summary_text(run.summary)
    assert paper_run(0.0).summary.elastic is None
    with pytest.raises(ValueError, match="verify_on = 'stretchy': allowed values are rigid, elastic"):
        towcable.solve(s, verify_on="stretchy")


def test_a_plan_of_another_problem_is_refused_naming_it(paper_run):
    one_pickup = dataclasses.replace(paper_run(0.0).scenario, pickup=paper_run(0.0).scenario.pickup[:1])
    with pytest.raises(ValueError, match=r"plan: 2 phases of 18 states do not fit the scenario \(1 pickups"):
        resimulate_elastic(one_pickup, paper_run(0.0).plan)


@pytest.mark.parametrize("key, value", [("cable.EA", 0.0), ("cable.EA", -1e5), ("cable.damping_ratio", -0.1)])
def test_bad_elastic_line_values_are_refused_naming_the_key(key, value):
    with pytest.raises(ScenarioError, match=rf"{key} = {value!r} is out of range"):
        towcable.load_scenario("paper", {key: value})


SHEARS = {"power": {"shear_law": 1, "shear_u_ref": 5.0, "shear_h_ref": 10.0, "shear_alpha": 0.143},
          "log": {"shear_law": 2, "shear_u_ref": 5.0, "shear_h_ref": 10.0, "shear_z0": 0.03}}


def _shear_wind(law: str, h: float) -> float:
    """The shear's wind at altitude h, m/s, by its law (elastic.h)."""
    p = SHEARS[law]
    if law == "power":
        return p["shear_u_ref"] * (max(h, 0.1) / p["shear_h_ref"]) ** p["shear_alpha"]
    return p["shear_u_ref"] * math.log(max(h, p["shear_z0"]) / p["shear_z0"]) / math.log(p["shear_h_ref"] / p["shear_z0"])


@pytest.mark.parametrize("law", ["power", "log"])
def test_a_wind_shear_blows_at_each_mass_by_its_law_at_the_mass_s_own_altitude(elastic, law):
    """Without damping, the springs see positions alone and the loads the air-relative
    velocities: in a shear, the masses accelerate as in still air with each point's velocity
    (the tow point's too) less the shear's wind at that point's altitude, by its law."""
    sheared, still = elastic(6, {**SHEARS[law], "damping_ratio": 0.0}), elastic(6, {"damping_ratio": 0.0})
    names = sheared.state_names
    x = sheared.x0 + np.random.default_rng(6).uniform(-0.01, 0.01, sheared.nx)
    shifted = x.copy()
    for k, name in enumerate(names):
        if name in ("vx_a",) or name.startswith("vx["):
            height = "h_a" if name == "vx_a" else f"h[{name[3:-1]}]"
            shifted[k] -= _shear_wind(law, x[names.index(height)])
    assert len({round(_shear_wind(law, x[k]), 6) for k, n in enumerate(names) if n.startswith("h")}) == 7
    rates = [k for k, name in enumerate(names) if name.startswith(("vx[", "vh["))]
    u = np.array([0.3, 0.0, 0.0])
    assert sheared.derivatives(x, u)[rates] == pytest.approx(still.derivatives(shifted, u)[rates], rel=1e-11,
                                                             abs=1e-11)
    assert np.max(np.abs(sheared.derivatives(x, u)[rates] - still.derivatives(x, u)[rates])) > 1e-2  # it blows


def test_a_power_law_of_exponent_zero_is_the_uniform_wind(elastic):
    sheared = elastic(6, {**SHEARS["power"], "shear_alpha": 0.0})
    uniform = elastic(6, {"wind_speed": SHEARS["power"]["shear_u_ref"]})
    x = sheared.x0 + np.random.default_rng(2).uniform(-0.01, 0.01, sheared.nx)
    u = np.array([0.3, 0.1, -0.1])
    assert sheared.derivatives(x, u) == pytest.approx(uniform.derivatives(x, u), rel=1e-12, abs=1e-10)


@pytest.mark.parametrize("law", ["power", "log"])
def test_the_sheared_derivatives_match_central_differences(elastic, law):
    """The wind's altitude dependence enters the exact directional derivatives."""
    fmu = elastic(6, SHEARS[law])
    rng = np.random.default_rng(4)
    x = fmu.x0 + rng.uniform(-0.01, 0.01, fmu.nx)
    u = rng.uniform(-1.0, 1.0, 3)
    heights = [k for k, name in enumerate(fmu.state_names) if name.startswith("h")]
    for k in heights:
        fmu.set_point(x, u)
        exact = fmu.directional(fmu.derivative_names, [fmu.state_names[k]], np.ones(1))
        h = 1e-6 * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (fmu.derivatives(xp, u) - fmu.derivatives(xm, u)) / (2 * h)
        assert np.linalg.norm(exact - fd) <= 1e-6 * max(np.linalg.norm(fd), 1.0), fmu.state_names[k]


def test_a_log_law_whose_reference_is_not_above_its_roughness_is_refused(fmu_path):
    with pytest.raises(FMUError, match="shear_h_ref: must be above shear_z0 for the log law"):
        ElasticFMU(build_elastic_fmu(6), {**SHEARS["log"], "shear_h_ref": 0.01})
