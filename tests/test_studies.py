"""The sweep machinery on reduced cases: continuation order, retries and failure,
resume after a kill, and the results table against the logs."""

import csv
import signal
import subprocess
import sys

import matplotlib.pyplot as plt
import pytest

import towcable
from towcable import runlog, study
from towcable.study_figures import FIGURES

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


def test_a_case_on_the_line_of_its_two_nearest_starts_from_their_secant_at_the_same_optimum(coarse, tmp_path):
    fixed_mesh = {"solver.mesh_tolerance": 0.0}  # the cases' plans on one mesh
    cases = study.custom_cases(["terrain.height=10:30:10"])
    outcomes = study.run_study(cases, tmp_path / "out", coarse, fixed_mesh, say=lambda m: None)
    assert all(o.verified for o in outcomes)
    assert outcomes[2].attempts == ["secant from height10 and height20"]
    alone = towcable.solve(towcable.load_scenario(coarse, {"terrain.height": 30.0, **fixed_mesh}),
                           warm_start=outcomes[1].plan)
    assert outcomes[2].summary["J"] == pytest.approx(alone.J, rel=1e-9)


def test_a_figure_series_follows_its_parameter_not_the_chains_the_cases_were_solved_along():
    from types import SimpleNamespace

    from towcable.study_figures import _series

    chains = [(0.0, 43.0), (10.0, 45.0), (20.0, 67.0), (40.0, 197.0), (30.0, 116.0)]  # up, then down
    cases = [SimpleNamespace(ok=True, h=h, summary={"J": J}) for h, J in chains]
    cases.append(SimpleNamespace(ok=False, h=50.0, summary={"J": float("nan")}))
    x, J = _series(cases, lambda c: c.h, "J")
    assert x.tolist() == [0.0, 10.0, 20.0, 30.0, 40.0] and J.tolist() == [43.0, 45.0, 67.0, 116.0, 197.0]


def test_a_failing_case_is_reported_failed_and_not_used_as_a_neighbour(coarse, tmp_path):
    cases = study.custom_cases(["solver.max_iterations=2,300"])
    outcomes = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None)
    failed, ok = outcomes
    assert not failed.verified and failed.summary["status"] == "failed"
    assert failed.attempts == ["from the equilibrium guess"]  # no neighbour yet; a capped solve is not retried
    assert ok.verified and ok.attempts == ["from the equilibrium guess"]
    rows = study.results_rows(outcomes)
    assert rows[0]["status"] == "failed" and rows[0]["verified"] is False


def test_the_parts_of_a_studys_figures_drawn_apart_are_its_figures_each_once(monkeypatch, tmp_path):
    from towcable import study_figures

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
    assert plt.imread(out / "custom" / "cost_over_sweep.png").ndim == 3
    assert len(list((tmp_path / "logs" / "custom").glob("*_height0_*.mcap"))) == 1


def test_a_log_of_another_scenario_is_not_taken_for_a_verified_case(coarse, tmp_path):
    cases = study.custom_cases(["terrain.height=0"])
    first = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None, log_dir=tmp_path / "logs")
    heavier = study.run_study(cases, tmp_path / "out", coarse, base_overrides={"body.mass": 120.0},
                              say=lambda m: None, log_dir=tmp_path / "logs")
    again = study.run_study(cases, tmp_path / "out", coarse, say=lambda m: None, log_dir=tmp_path / "logs")
    assert first[0].verified and heavier[0].verified and not heavier[0].skipped
    assert heavier[0].summary["J"] != first[0].summary["J"]
    assert again[0].skipped and again[0].summary["J"] == first[0].summary["J"]


def test_independent_chains_run_at_once_keep_their_continuation_and_the_table_of_one_worker(coarse, tmp_path):
    cases = [study.Case("up0", {"terrain.height": 0.0}, (0.0,), "up"),
             study.Case("up10", {"terrain.height": 10.0}, (10.0,), "up"),
             study.Case("down30", {"terrain.height": 30.0}, (30.0,), "down"),
             study.Case("down20", {"terrain.height": 20.0}, (20.0,), "down")]
    outcomes = study.run_study(cases, tmp_path / "two", coarse, say=lambda m: None, workers=2)
    alone = study.run_study(cases, tmp_path / "one", coarse, say=lambda m: None, workers=1)
    assert [o.case.label for o in outcomes] == ["up0", "up10", "down30", "down20"]
    assert all(o.verified for o in outcomes)
    assert [o.attempts[0] for o in outcomes] == ["from the equilibrium guess", "warm from up0",
                                                 "from the equilibrium guess", "warm from down30"]
    tables = [study.results_rows(o) for o in (outcomes, alone)]
    assert [r["J"] for r in tables[0]] == pytest.approx([r["J"] for r in tables[1]], rel=1e-9)
    assert [r["attempts"] for r in tables[0]] == [r["attempts"] for r in tables[1]]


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
    assert "| paper | ours | verdict |" in (tmp_path / "REPRODUCTION.md").read_text()
    drawn = {p.name for p in (tmp_path / name).iterdir()}
    assert {f"{f.__name__}.{ext}" for f in FIGURES[name] for ext in ("png", "svg")} <= drawn
    if name == "terrain":  # smooth: J unchanged within the tolerance
        for h, j in TERRAIN_J_20_INTERVALS.items():
            assert abs(float(rows[f"terrain_ht{h}"]["J"]) - j) <= MESH_TOLERANCE * j
    if name == "wind":  # the 20-interval mesh was too coarse: the refined control costs less, beyond IPOPT's noise
        for case, j in STRONG_WIND_J_20_INTERVALS.items():
            assert float(rows[case]["J"]) < j * (1 - 1e-5)
