"""The sweep machinery on reduced cases: continuation order, retries and failure,
resume after a kill, and the results table against the logs."""

import csv
import dataclasses
import math
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

import towcable
from towcable.logs import runlog
from towcable.studies import reproduction, sweep as study
from towcable.planning.run_summary import RunStatus, RunSummary
from towcable.figures.study_figures import FIGURES

@pytest.mark.slow
def test_cases_are_solved_by_continuation_from_the_nearest_verified_neighbour(coarse, tmp_path):
    cases = study.custom_cases(["terrain.height=0:20:10"])
    outcomes = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None)
    assert [o.case.label for o in outcomes] == ["height0", "height10", "height20"]
    assert all(o.verified for o in outcomes)
    assert outcomes[0].attempts == ["from the equilibrium guess"]
    assert outcomes[1].attempts == ["warm from height0"]
    assert outcomes[2].attempts == ["warm from height10"]
    csv_path, md_path = study.write_tables(outcomes, tmp_path / "out", "t")
    rows = list(csv.DictReader(open(csv_path)))
    for row, o in zip(rows, outcomes):
        logged = runlog.read(o.log).first("/summary")
        assert float(row["J"]) == pytest.approx(logged["J"], rel=1e-11)
        assert row["verified"] == "True"
        assert float(row["final_time"]) == pytest.approx(logged["event_times"][-1], rel=1e-3)
        assert float(row["capture_speed_mps"]) == pytest.approx(logged["captures"][0]["tip_ground_speed_mps"],
                                                               rel=1e-11)  # the payload's capture only
        assert float(row["impulse_ignored_Ns"]) == pytest.approx(logged["captures"][0]["impulse_ignored_Ns"],
                                                                rel=1e-11)
    assert "| height10 |" in md_path.read_text()


@pytest.mark.slow
def test_a_case_on_the_line_of_its_two_nearest_starts_from_their_secant_at_the_same_optimum(coarse, tmp_path):
    fixed_mesh = {"solver.mesh_tolerance": 0.0}  # the cases' plans on one mesh
    cases = study.custom_cases(["terrain.height=10:30:10"])
    outcomes = study.run_study(cases, tmp_path / "out", coarse, fixed_mesh, say=lambda m: None)
    assert all(o.verified for o in outcomes)
    assert outcomes[2].attempts == ["secant from height10 and height20"]
    alone = towcable.solve(towcable.load_scenario(coarse, {"terrain.height": 30.0, **fixed_mesh}),
                           warm_start=outcomes[1].plan)
    assert outcomes[2].summary.J == pytest.approx(alone.J, rel=1e-9)


def test_a_figure_series_follows_its_parameter_not_the_chains_the_cases_were_solved_along():
    from types import SimpleNamespace

    from towcable.figures.study_figures import _series

    chains = [(0.0, 43.0), (10.0, 45.0), (20.0, 67.0), (40.0, 197.0), (30.0, 116.0)]  # up, then down
    cases = [SimpleNamespace(ok=True, h=h, summary=SimpleNamespace(J=J)) for h, J in chains]
    cases.append(SimpleNamespace(ok=False, h=50.0, summary=SimpleNamespace(J=float("nan"))))
    x, J = _series(cases, lambda c: c.h, "J")
    assert x.tolist() == [0.0, 10.0, 20.0, 30.0, 40.0] and J.tolist() == [43.0, 45.0, 67.0, 116.0, 197.0]


SOLVE_ORDER = [0.0, 10.0, 20.0, 30.0, 110.0, 100.0, 90.0, 80.0]  # two chains, up and down, as a study solves them
T1, T_END = 20.0, 30.0  # s, the synthetic cases' pickups


def _trajectory(t1: float, jump: float) -> np.ndarray:
    """A synthetic two-link trajectory at 20 Hz: the tension rising by 10 N/s and jumping by
    `jump` at the first pickup t1."""
    t = np.round(np.arange(0.0, T_END + 1e-9, 0.05), 10)
    names = ["time", "tension", "x_a", "h_a", "x_tip", "h_tip", "x[1]", "x[2]", "h[1]", "h[2]"]
    traj = np.zeros(len(t), dtype=[(n, float) for n in names])
    traj["time"], traj["tension"] = t, 1000.0 + 10.0 * t + jump * (t > t1)
    traj["x_a"], traj["h_a"] = 45.0 * t, 550.0
    traj["x[1]"], traj["h[1]"] = traj["x_a"] - 100.0, 300.0
    traj["x[2]"], traj["h[2]"] = traj["x_a"] - 400.0 + 5.0 * t, 2.0
    traj["x_tip"], traj["h_tip"] = traj["x[2]"], traj["h[2]"]
    return traj


def _case(h: float = 0.0, J: float = 43.0, t1: float = T1, v: float = 0.0, chain: str = "", ok: bool = True,
          deflection: float = 73.0, jump: float = 50.0):
    """A solved case as the studies' figures and REPRODUCTION.md read it, without a solve:
    the paper's scenario over a hill of height h in a wind pulse of amplitude v."""
    s = towcable.load_scenario("paper", {"terrain.height": h, "wind.pulse_amplitude": v})
    phases = [SimpleNamespace(t=np.array([0.0, t1]), u=np.array([1.0, -2.0])),
              SimpleNamespace(t=np.array([t1, T_END]), u=np.array([-0.5, 0.5]))]
    summary = RunSummary(scenario="paper", status=RunStatus.CONVERGED, ipopt_status=0, ipopt_message="solved",
                         verified=ok, failures=(), J=J, event_times=(t1, T_END), iterations=10, stages=(),
                         hessian="cost", wall_s=1.0, miss_m=(0.0, 0.0), min_clearance_m=1.0, peak_tension_N=10 * J,
                         min_tension_N=900.0 - h, max_deflection_m=deflection, intervals_per_phase=(20, 20),
                         rk4_steps_per_interval=2, path_resolves=0, integration_error_m=1e-4,
                         J_mesh_error_rel=math.nan, mesh_passes=0, mesh_reason="", captures=())
    t = np.linspace(0.0, T_END, 7)
    return SimpleNamespace(ok=ok, scenario=s, summary=summary, traj=_trajectory(t1, jump), n=2,
                           plan=SimpleNamespace(control_kind="linear", phases=phases),
                           control=lambda: (t, np.sin(t) * (1 + h)),
                           outcome=study.Outcome(study.Case(f"{chain}ht{h:g}v{v:g}", {}, (h,), chain), summary,
                                                 Path("none.mcap")))


def _terrain_cases() -> list:
    return [_case(h, J=43.0 + 0.16 * h ** 2.6, t1=T1 - h / 100) for h in SOLVE_ORDER]


@pytest.fixture
def drawn(monkeypatch):
    """The figures the study figures would save, kept open by name instead."""
    from towcable.figures import study_figures

    figures = {}

    def keep(fig, out, stem):
        figures[stem] = fig
        return []

    monkeypatch.setattr(study_figures, "_save", keep)
    yield figures
    plt.close("all")


def _legend(ax) -> tuple[str, list[str]]:
    legend = ax.get_legend()
    return legend.get_title().get_text(), [t.get_text() for t in legend.get_texts()]


def test_the_terrain_figures_run_along_the_hill_height_and_title_their_legends_with_it(drawn, tmp_path):
    cases = _terrain_cases()
    for figure in FIGURES["terrain"][:4]:
        figure(cases, tmp_path)
    first_pickup = drawn["fig05_first_pickup"].axes[0].lines[0]
    assert first_pickup.get_xdata().tolist() == sorted(SOLVE_ORDER)
    assert first_pickup.get_ydata().tolist() == [T1 - h / 100 for h in sorted(SOLVE_ORDER)]
    for stem in ("fig04_controls", "fig06_tension"):
        assert _legend(drawn[stem].axes[0]) == ("h_t (m)", [f"{h:g}" for h in sorted(SOLVE_ORDER)])


def test_the_gust_and_wind_figures_list_their_legends_by_the_swept_value(drawn, tmp_path):
    from towcable.figures import study_figures

    gust = [_case(h, J=50.0 + h + v, v=v, chain=chain) for chain, v in (("none", 0.0), ("tail", 10.0), ("head", -10.0))
            for h in (20.0, 0.0, 10.0)]
    study_figures.fig09_cost_gust(gust, tmp_path)
    study_figures.fig10_controls_gust(gust, tmp_path)
    assert _legend(drawn["fig09_cost_gust"].axes[0]) == ("gust amplitude (m/s)", ["-10 (head)", "0 (none)",
                                                                                   "10 (tail)"])
    for ax in drawn["fig10_controls_gust"].axes:
        assert _legend(ax) == ("h_t (m)", ["0", "10", "20"])
    wind = [_case(0.0, J=50.0 + v, v=v, chain="head" if v < 0 else "tail") for v in (0.0, 1.0, 19.0, 3.0, -1.0, -19.0)]
    study_figures.fig12_controls_wind(wind, tmp_path)
    head, tail = drawn["fig12_controls_wind"].axes
    assert _legend(head) == ("v_w (m/s)", ["-19", "-1"]) and _legend(tail) == ("v_w (m/s)", ["1", "3", "19"])


def test_the_cable_snapshots_say_their_interval_and_name_snapshots_and_tip_path(drawn, tmp_path):
    from towcable.figures import study_figures

    study_figures.fig07_cable_shapes([_case(0.0), _case(40.0)], tmp_path)
    fig = drawn["fig07_cable_shapes"]
    assert "every 2 s" in fig._suptitle.get_text()
    for ax in fig.axes:
        assert _legend(ax)[1][:2] == ["cable every 2 s", "tip path"]


def test_the_cost_fit_is_a_parabola_up_from_the_measured_flat_ground_cost():
    from towcable.studies.reproduction import cost_fit

    h = np.array(sorted(SOLVE_ORDER))
    J = 43.07 + 0.16 * h ** 2.6  # steeper than quadratic: a free J0 + c h^2 fit has J0 < 0
    assert np.polyfit(h ** 2, J, 1)[1] < 0
    fit = cost_fit(h, J)
    assert fit.J0 == 43.07 and fit(0.0) == 43.07 and fit.c > 0 and fit.power == pytest.approx(2.6, abs=0.01)
    assert np.all(fit(np.linspace(0.0, 110.0, 50)) >= 43.07)
    assert fit.residuals[0] == 0.0 and 0 < fit.r2 < 1
    falling = cost_fit(h, 100.0 - h / 10)  # a cost that falls with the hill: no parabola opening down
    assert falling.c == 0.0 and falling(110.0) == 100.0
    assert cost_fit(h[1:], J[1:]) is None  # no flat-ground case to pin J(0) to


def test_fig3_draws_the_fit_from_the_measured_flat_ground_cost_and_never_below_it(drawn, tmp_path):
    from towcable.figures import study_figures

    cases = _terrain_cases()
    study_figures.fig03_cost_vs_terrain(cases, tmp_path)
    measured, fit = drawn["fig03_cost_vs_terrain"].axes[0].lines
    assert measured.get_xdata().tolist() == sorted(SOLVE_ORDER)
    assert fit.get_xdata()[0] == 0.0 and fit.get_ydata()[0] == measured.get_ydata()[0]
    assert np.all(np.diff(fit.get_ydata()) >= 0)


def test_the_results_table_runs_along_the_sweep_and_leaves_out_columns_no_case_fills(tmp_path):
    outcomes = [c.outcome for c in _terrain_cases()]
    csv_path, md_path = study.write_tables(outcomes, tmp_path, "terrain")
    lines = [line for line in md_path.read_text().splitlines() if line.startswith("| ")]
    head = [cell.strip() for cell in lines[0].strip("|").split("|")]
    cells = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines[1:]]
    assert [row[0] for row in cells] == [f"ht{h:g}v0" for h in sorted(SOLVE_ORDER)]
    assert all(any(row[k] for row in cells) for k in range(len(head)))
    assert "J" in head and "elastic_peak_tension_N" not in head
    assert "elastic_peak_tension_N" in next(csv.reader(open(csv_path)))  # the CSV keeps every column


def test_tension_and_reel_jumps_at_the_pickup_are_read_across_it():
    from towcable.studies.reproduction import phase_costs, reel_jump, tension_jump

    c = _case(t1=20.02, jump=75.0)  # the pickup between two samples
    before, jump = tension_jump(c)
    assert before == pytest.approx(1000.0 + 10.0 * 20.02, rel=1e-12) and jump == pytest.approx(75.0, rel=1e-9)
    assert reel_jump(c) == 1.5
    assert phase_costs(c) == pytest.approx([20.02 * (1 - 2 + 4) / 3, (T_END - 20.02) * (0.25 - 0.25 + 0.25) / 3])


def test_the_terrain_section_sets_each_number_of_the_paper_beside_ours_with_the_difference():
    from towcable.problem import paper
    from towcable.studies import reproduction

    cases = _terrain_cases()
    cases[2] = _case(50.0, J=43.0 + 0.16 * 50 ** 2.6, t1=T1 - 0.5, deflection=90.0)  # 50 m in place of 20 m
    cases.append(_case(60.0, ok=False))
    eq = SimpleNamespace(trail=405.6, positions=np.array([[0.0, 550.0], [-405.6, 124.0]]))
    text = reproduction.terrain_section(cases, eq)
    assert "| the largest lateral deflection is approximately 88.5 m at h_t = 50 m (Figs. 7-8) | 88.5 m | 90.0 m " \
           "| +1.5 m (+1.69 %) | matched |" in text
    assert "| the largest lateral deflection is approximately 132.4 m at h_t = 110 m (Figs. 7-8) | 132.4 m | " \
           "73.0 m | -59.4 m (-44.86 %) | not reproduced |" in text
    assert f"| {paper.ALTITUDE_ERROR_M:.2f} m | 122.00 m | -0.290 m (-0.24 %) | not reproduced |" in text
    assert "partly: steeper than quadratic" in text and "Not verified, so left out: ht60v0." in text
    rows = [line.split("|")[1].strip() for line in text.splitlines() if line.startswith("| ")]
    heights = [float(r) for r in rows if r.replace(".", "").isdigit()]
    assert heights == sorted(h for h in SOLVE_ORDER + [50.0] if h != 20.0)


def test_reproduction_md_holds_each_studys_section_once_and_keeps_the_others(tmp_path):
    from towcable.studies.reproduction import write_reproduction

    write_reproduction(tmp_path, {"terrain": "## Terrain study\n\nfirst"}, {"terrain": "took 1 s\n"})
    write_reproduction(tmp_path, {"wind": "## Wind study\n\nwindy"}, {})
    path = write_reproduction(tmp_path, {"terrain": "## Terrain study\n\nsecond"}, {"terrain": "took 2 s\n"})
    text = path.read_text()
    assert text.count("## Terrain study") == 1 and "second" in text and "first" not in text
    assert "took 2 s" in text and "took 1 s" not in text
    assert text.index("## Terrain study") < text.index("## Wind study") and "windy" in text
    assert "no figure images" in text and [p.name for p in tmp_path.iterdir()] == ["REPRODUCTION.md"]


def test_a_failing_case_is_reported_failed_and_not_used_as_a_neighbour(coarse, tmp_path):
    cases = study.custom_cases(["solver.max_iterations=2,300"])
    outcomes = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None)
    failed, ok = outcomes
    assert not failed.verified and failed.summary.status == "failed"
    assert failed.attempts == ["from the equilibrium guess"]  # no neighbour yet; a capped solve is not retried
    assert ok.verified and ok.attempts == ["from the equilibrium guess"]
    rows = study.results_rows(outcomes)
    assert rows[0]["status"] == "failed" and rows[0]["verified"] is False


def test_the_parts_of_a_studys_figures_drawn_apart_are_its_figures_each_once(monkeypatch, tmp_path):
    from towcable.figures import study_figures

    def stub(name):
        return lambda cases, out: [out / name]

    monkeypatch.setattr(study_figures, "FIGURES", {name: tuple(stub(f.__name__) for f in figures)
                                                   for name, figures in FIGURES.items()})
    monkeypatch.setattr(study_figures, "cost_over_sweep", lambda cases, out, keys: [out / f"sweep {keys}"])
    for name, figures in {**FIGURES, "custom": ("sweep ['terrain.height']",)}.items():
        expected = sorted(tmp_path / getattr(f, "__name__", f) for f in figures)
        for k in (1, 2, 3):
            drawn = [p for i in range(k)
                     for p in study_figures.study_figures(name, [], tmp_path, ["terrain.height"], part=(i, k))]
            assert sorted(drawn) == expected
    with pytest.raises(ValueError, match="0 <= i < k"):
        study_figures.study_figures("terrain", [], tmp_path, part=(2, 2))


@pytest.mark.slow
def test_an_interrupted_study_resumes_by_skipping_verified_cases(coarse, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-u", "-m", "towcable.cli", "study", "custom", str(coarse),
           "--sweep", "terrain.height=0:20:10", "--out", str(out), "--log-dir", str(tmp_path / "logs")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in proc.stdout:
        if line.startswith("[1/3]"):
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait(timeout=60)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "[1/3] height0: verified log exists, skipped" in r.stdout
    assert "[2/3] height10: verified" in r.stdout and "3/3 verified" in r.stdout
    assert plt.imread(out / "coarse_terrain.height" / "cost_over_sweep.png").ndim == 3
    assert len(list((tmp_path / "logs" / "coarse_terrain.height").glob("*_coarse_height0.mcap"))) == 1


@pytest.mark.slow
def test_a_log_of_another_scenario_is_not_taken_for_a_verified_case(coarse, tmp_path):
    cases = study.custom_cases(["terrain.height=0"])
    first = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None, log_dir=tmp_path / "logs")
    heavier = study.run_study(cases, tmp_path / "out", coarse, base_overrides={"body.mass": 120.0},
                              say=lambda m: None, log_dir=tmp_path / "logs")
    again = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None, log_dir=tmp_path / "logs")
    assert first[0].verified and heavier[0].verified and not heavier[0].skipped
    assert heavier[0].summary.J != first[0].summary.J
    assert again[0].skipped and again[0].summary.J == first[0].summary.J


@pytest.mark.slow
def test_independent_chains_run_at_once_keep_their_continuation_and_the_table_of_one_worker(coarse, tmp_path):
    cases = [study.Case("up0", {"terrain.height": 0.0}, (0.0,), "up"),
             study.Case("up10", {"terrain.height": 10.0}, (10.0,), "up"),
             study.Case("down30", {"terrain.height": 30.0}, (30.0,), "down"),
             study.Case("down20", {"terrain.height": 20.0}, (20.0,), "down")]
    lines = []
    outcomes = study.run_study(cases, tmp_path / "two", coarse, say=lines.append, workers=2)
    alone = study.run_study(cases, tmp_path / "one", coarse, say=lambda m: None, workers=1)
    progress = [line.partition("]")[::2] for line in lines if line.startswith("[")]
    assert [count for count, _ in progress] == ["[1/4", "[2/4", "[3/4", "[4/4"]  # cases finished, as they finish
    assert sorted(rest.split(":")[0].strip() for _, rest in progress) == ["down20", "down30", "up0", "up10"]
    assert [o.case.label for o in outcomes] == ["up0", "up10", "down30", "down20"]
    assert all(o.verified for o in outcomes)
    assert [o.attempts[0] for o in outcomes] == ["from the equilibrium guess", "warm from up0",
                                                 "from the equilibrium guess", "warm from down30"]
    tables = [study.results_rows(o) for o in (outcomes, alone)]
    assert [r["J"] for r in tables[0]] == pytest.approx([r["J"] for r in tables[1]], rel=1e-9)
    assert [r["attempts"] for r in tables[0]] == [r["attempts"] for r in tables[1]]


@pytest.mark.slow
def test_a_grid_continues_along_its_first_key_and_seeds_each_row_from_the_one_before(coarse, tmp_path):
    cases = study.custom_cases(["terrain.height=0,10", "body.mass=100,110"])
    assert [(c.label, c.chain, c.seed) for c in cases] == [
        ("height0_mass100", "row0", ""), ("height10_mass100", "row0", ""),
        ("height0_mass110", "row1", "height0_mass100"), ("height10_mass110", "row1", "")]
    outcomes = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None)
    assert all(o.verified for o in outcomes)
    assert [o.attempts[0] for o in outcomes] == ["from the equilibrium guess", "warm from height0_mass100",
                                                 "warm from height0_mass100", "warm from height0_mass110"]


@pytest.mark.parametrize("sweep, message", [
    ("terrain.heigth=0:10:5", "terrain.heigth is not a scenario key"),
    ("terrain.height=10:0:5", "start:stop:step with step > 0"),
    ("cable.n_links=2.5,3", "takes whole numbers"),
    ("solver.backend=1,2", "solver.backend is not a number, so it cannot be swept"),
])
def test_bad_sweeps_are_named(sweep, message):
    with pytest.raises(ValueError, match=message):
        study.parse_sweep(sweep)


def test_named_studies_have_their_cases():
    terrain = study.paper_cases("terrain")
    assert sorted(c.overrides["terrain.height"] for c in terrain) == [float(h) for h in range(0, 120, 10)]
    assert [c.overrides["terrain.height"] for c in terrain if c.chain == "up"] == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0,
                                                                                      60.0, 70.0]
    down = [c.overrides["terrain.height"] for c in terrain if c.chain == "down"]
    assert down == [110.0, 100.0, 90.0, 80.0]
    assert {c.overrides.get("solver.hessian", "auto") for c in terrain} == {"auto", "lbfgs"}
    assert all(c.overrides.get("solver.hessian", "auto") == ("lbfgs" if c.chain == "down" else "auto") for c in terrain)
    gust = study.paper_cases("gust")
    assert {c.chain for c in gust} == {"none", "head", "tail"} and len(gust) == 36
    assert {c.overrides["wind.pulse_amplitude"] for c in gust if c.chain == "head"} == {-10.0}
    wind = [c.overrides["wind.pulse_amplitude"] for c in study.paper_cases("wind")]
    assert min(wind) == -19.0 and max(wind) == 19.0 and wind[0] == 0.0
    snatch = study.paper_cases("snatch")
    assert len(snatch) == 32 and {c.chain for c in snatch} == {"ht0_zero", "ht0_free", "ht50_zero", "ht50_free"}
    assert all(c.overrides["pickup.capture"] == "impulsive" for c in snatch)
    chain = [c for c in snatch if c.chain == "ht50_free"]  # from no limit down to 5 m/s, each from the last
    assert [c.overrides.get("pickup.0.max_capture_speed") for c in chain] == [None, 35, 30, 25, 20, 15, 10, 5]
    assert [c.coords[0] for c in chain] == sorted((c.coords[0] for c in chain), reverse=True)


def test_the_3d_studies_run_out_from_the_plane_s_case_and_pose_valid_scenarios():
    """crosswind: -15..15 m/s out from still air either way, the reel alone and the flight
    path free, each negative chain seeded by still air; offset: 0..200 m, path free."""
    cross = study.paper_cases("crosswind")
    assert len(cross) == 14 and {c.chain for c in cross} == {"fixed_plus", "fixed_minus", "free_plus", "free_minus"}
    for path in ("fixed", "free"):
        plus = [c.overrides["wind.cross_speed"] for c in cross if c.chain == f"{path}_plus"]
        minus = [c for c in cross if c.chain == f"{path}_minus"]
        assert plus == [0.0, 5.0, 10.0, 15.0] and [c.overrides["wind.cross_speed"] for c in minus] == [-5.0, -10.0, -15.0]
        assert minus[0].seed == f"crosswind_{path}_v0" and [c.seed for c in minus[1:]] == ["", ""]
    offset = study.paper_cases("offset")
    assert [c.overrides["pickup.0.y"] for c in offset] == [float(y) for y in range(0, 225, 25)]
    base = towcable.load_scenario("paper")
    for c in cross + offset:
        s = base.replace(c.overrides)
        assert s.cable.dims == 3 and s.terrain.height == 40.0
        assert s.aircraft.path == c.overrides["aircraft.path"]


def _case_3d(v: float, path: str, ok: bool = True):
    """A 3-D case as the crosswind figures read it: the tip blown v m/s worth across the track."""
    case = _case(40.0, J=50.0 + v ** 2, ok=ok)
    traj = case.traj
    names = list(traj.dtype.names) + ["y_a", "y_tip", "V_a"]
    wide = np.zeros(len(traj), dtype=[(n, float) for n in names])
    for n in traj.dtype.names:
        wide[n] = traj[n]
    wide["y_tip"], wide["y_a"], wide["V_a"] = 3.0 * v, -2.0 * v * np.sin(traj["time"] / 10), 45.0
    case.traj = wide
    case.plan = SimpleNamespace(controls=("u_reel", "a_speed", "turn_rate", "a_climb"),
                                control=lambda t: np.column_stack([np.sin(t), 0 * t, 0 * t + 0.001 * v, 0 * t]))
    case.scenario = towcable.load_scenario("paper", {"cable.dims": 3, "wind.cross_speed": v, "aircraft.path": path,
                                                     "terrain.height": 40.0})
    case.outcome.case.overrides = {"aircraft.path": path, "wind.cross_speed": v}
    case.outcome.case.coords = (v,)
    return case


def test_the_crosswind_figures_draw_each_path_s_cases_across_the_track_and_mark_the_failed(drawn, tmp_path):
    from towcable.figures import study_figures

    cases = [_case_3d(v, "free") for v in (0.0, 5.0, -5.0)] + [_case_3d(0.0, "fixed"), _case_3d(5.0, "fixed", ok=False)]
    study_figures.study_figures("crosswind", cases, tmp_path)
    cost = drawn["crosswind_cost"].axes[0]
    fixed, fixed_failed, free, free_failed = cost.lines
    assert fixed.get_xdata().tolist() == [0.0] and fixed_failed.get_xdata().tolist() == [5.0]
    assert free.get_xdata().tolist() == [-5.0, 0.0, 5.0] and free_failed.get_xdata().tolist() == []
    assert free.get_ydata().tolist() == [75.0, 50.0, 75.0]
    top, side = drawn["crosswind_paths_free"].axes
    assert _legend(top) == ("cross wind (m/s)", ["-5", "0", "5"])
    assert top.lines[0].get_ydata().tolist() == (3.0 * -5.0 * np.ones(len(cases[0].traj))).tolist()
    assert np.array_equal(side.lines[0].get_ydata(), cases[2].traj["h_tip"])
    reel, bank = drawn["crosswind_controls"].axes
    assert np.allclose(bank.lines[-1].get_ydata(), np.degrees(np.arctan(45.0 * 0.005 / 9.81)))


# J on the starting mesh alone (20 intervals per phase, solver.mesh_tolerance = 0): the
# paper's results as reproduced before the mesh was refined by default
TERRAIN_J_20_INTERVALS = {0: 43.073215012, 10: 44.754290965, 20: 66.787581684, 30: 116.393810327,
                          40: 196.917035789, 50: 312.861422399, 60: 470.530299535, 70: 679.046123047,
                          80: 952.443764261, 90: 1309.307988153, 100: 1727.865131872, 110: 2118.012546491}
STRONG_WIND_J_20_INTERVALS = {"wind_vw+19": 452.158378813, "wind_vw-19": 321.876353446,
                              "wind_vw+15": 243.656425526, "wind_vw-15": 201.476965585}
MESH_TOLERANCE = 1e-3  # the scenario's default


@pytest.mark.slow
@pytest.mark.parametrize("name", ["terrain", "gust", "wind"])
def test_full_paper_study_verifies_every_case_on_a_mesh_within_the_tolerance(name, tmp_path):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "study", name, "--out", str(tmp_path),
                        "--log-dir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, r.stderr
    rows = {row["case"]: row for row in csv.DictReader(open(tmp_path / name / f"{name}_results.csv"))}
    assert len(rows) == len(study.paper_cases(name)) and all(row["verified"] == "True" for row in rows.values())
    assert all(0.0 < float(row["J_mesh_error_rel"]) <= MESH_TOLERANCE for row in rows.values())
    assert f"{len(rows)}/{len(rows)} verified" in r.stdout
    assert reproduction.TABLE_HEAD in (tmp_path / "REPRODUCTION.md").read_text()
    drawn = {p.name for p in (tmp_path / name).iterdir()}
    assert {f"{f.__name__}.{ext}" for f in FIGURES[name] for ext in ("png", "svg")} <= drawn
    if name == "terrain":  # smooth: J unchanged within the tolerance
        for h, j in TERRAIN_J_20_INTERVALS.items():
            assert abs(float(rows[f"terrain_ht{h}"]["J"]) - j) <= MESH_TOLERANCE * j
    if name == "wind":  # the 20-interval mesh was too coarse: the refined control costs less, beyond IPOPT's noise
        for case, j in STRONG_WIND_J_20_INTERVALS.items():
            assert float(rows[case]["J"]) < j * (1 - 1e-5)


@pytest.mark.slow
def test_a_sweep_takes_the_pickup_keys_that_set_takes_and_force_solves_again(coarse, tmp_path):
    assert study.parse_sweep("pickup.0.payload_mass=40,60") == ("pickup.0.payload_mass", [40.0, 60.0])
    assert study.parse_sweep("pickup.max_capture_speed=30")[0] == "pickup.max_capture_speed"
    cases = study.custom_cases(["pickup.0.payload_mass=40,60"])
    first = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None)
    assert all(o.verified for o in first)
    assert [o.summary.captures[0].payload_mass_kg for o in first] == [40.0, 60.0]
    lines = []
    again = study.run_study(cases, tmp_path / "out", coarse, say=lines.append, force=True)
    assert all(o.verified and not o.skipped for o in again)
    assert [line.split(":")[0] for line in lines[:2]] == ["[1/2] payload_mass40", "[2/2] payload_mass60"]
    assert len(list((tmp_path / "out" / "logs").glob("*_coarse_payload_mass40.mcap"))) == 2


@pytest.mark.parametrize("sweep, message", [
    ("pickup.0.capture=1,2", "pickup.0.capture is not a number"),
    ("pickup.x.payload_mass=1", "pickup.x.payload_mass is not a scenario key"),
])
def test_bad_pickup_sweeps_are_named(sweep, message):
    with pytest.raises(ValueError, match=message):
        study.parse_sweep(sweep)


def test_a_swept_axis_carries_the_unit_of_its_scenario_field():
    assert study.axis_label("terrain.height") == "terrain.height (m)"
    assert study.axis_label("wind.speed") == "wind.speed (m/s)"  # an FMU variable's unit
    assert study.axis_label("pickup.0.max_capture_speed") == "pickup.0.max_capture_speed (m/s)"
    assert study.axis_label("pickup.1.max_impulse") == "pickup.1.max_impulse (N s)"
    assert study.axis_label("solver.u_reel_max") == "solver.u_reel_max (m/s^2)"
    assert study.axis_label("cable.n_links") == "cable.n_links"  # a count
    assert study.axis_label("solver.mesh_tolerance") == "solver.mesh_tolerance"  # a ratio


def test_custom_studies_go_to_folders_of_their_own_name(coarse, tmp_path, monkeypatch):
    from towcable import cli

    calls = []

    def solved(cases, out, *args, log_dir, force, dashboard, **kwargs):
        calls.append((out, log_dir, force, dashboard))
        out.mkdir(parents=True)
        return []

    monkeypatch.setattr(study, "run_study", solved)
    base = ["study", "custom", str(coarse), "--sweep", "pickup.0.payload_mass=40,60", "--out", str(tmp_path / "out"),
            "--log-dir", str(tmp_path / "logs")]
    assert cli.main(base) == 0
    assert cli.main([*base, "--name", "heavier", "--force", "--dashboard"]) == 0
    derived = "coarse_pickup.0.payload_mass"  # the scenario's name and the swept key
    assert calls == [(tmp_path / "out" / derived, tmp_path / "logs" / derived, False, False),
                     (tmp_path / "out" / "heavier", tmp_path / "logs" / "heavier", True, True)]
    assert (tmp_path / "out" / "heavier" / "heavier_results.csv").is_file()
    assert cli.main([*base, "--name", "../elsewhere"]) == 2 and len(calls) == 2


def test_the_orbit_figure_draws_every_settled_orbit_by_bank_verified_or_not(drawn, tmp_path):
    """The tip's circle and speed against the bank, in bank order, for each case whose orbit
    settled (a failed reel plan's too); the aircraft's circle and speed beside."""
    from towcable.figures import study_figures
    from towcable.planning.orbit import SteadyOrbit

    cases = []
    for bank, tip_radius, ok in ((50.0, 21.6, True), (30.0, 237.4, False), (60.0, 7.1, True)):
        case = _case(0.0, ok=ok)
        radius = 35.0 ** 2 / (9.81 * math.tan(math.radians(bank)))
        orbit = SteadyOrbit(radius, bank, 2 * math.pi * radius / 35.0, tip_radius, tip_radius * 35.0 / radius, 10.0,
                            1000.0, 300.0, 10)
        case.summary = dataclasses.replace(case.summary, orbit=orbit)
        case.outcome.case.coords = (bank,)
        cases.append(case)
    study_figures.orbit_stillness(cases, tmp_path)
    radius, speed = drawn["orbit_stillness"].axes
    tip, aircraft = radius.lines
    assert tip.get_xdata().tolist() == [30.0, 50.0, 60.0] and tip.get_ydata().tolist() == [237.4, 21.6, 7.1]
    assert aircraft.get_ydata()[0] == pytest.approx(35.0 ** 2 / (9.81 * math.tan(math.radians(30.0))))
    assert speed.lines[1].get_ydata().tolist() == pytest.approx([35.0] * 3)
