"""The impulsive capture outputs of the cable FMU: against an independent Cartesian
impulse balance, a closed form for one link, and the conservation laws of an
inelastic capture."""

import math

import numpy as np
import pytest

import reference as ref
import towcable
import towcable.report
from towcable.planning.verify import limits_broken, resimulate
from towcable.problem.capture import Capture
from cable_states import random_state

M_P = 50.0  # kg, the paper's payload


def capture_outputs(fmu, x, n):
    names = ([f"omega_captured[{j}]" for j in range(1, n + 1)] + [f"impulse_link[{j}]" for j in range(1, n + 1)]
             + ["impulse_winch", "impulse_tow_x", "impulse_tow_h", "capture_energy_loss"])
    out = fmu.outputs_at(x, np.zeros(3), names)
    return {"omega": out[:n], "impulse_link": out[n:2 * n], "winch": out[2 * n], "tow": out[2 * n + 1:2 * n + 3],
            "energy": out[-1]}


@pytest.mark.parametrize("n", [1, 2, 6])
def test_capture_matches_an_independent_cartesian_impulse_balance(cable, n):
    fmu = cable(n, {"m_capture": M_P})
    rng = np.random.default_rng(20 + n)
    for _ in range(4):
        x = random_state(rng, n, fmu.x0)
        got, want = capture_outputs(fmu, x, n), ref.capture(ref.params(n=n), x, M_P)
        assert got["omega"] == pytest.approx(want["omega"], rel=1e-12, abs=1e-12)
        assert got["impulse_link"] == pytest.approx(want["impulse_link"], rel=1e-10, abs=1e-9)
        assert got["winch"] == pytest.approx(want["impulse_link"][0], rel=1e-10, abs=1e-9)  # the reel constraint's
        assert got["tow"] == pytest.approx(want["impulse_tow"], rel=1e-10, abs=1e-9)


@pytest.mark.parametrize("n", [1, 6])
def test_capture_dissipates_the_kinetic_energy_of_the_lost_velocities(cable, n):
    """Carnot's theorem: with the winch's work counted, the energy lost in the tow point's
    frame is the kinetic energy of the velocity jumps, payload's included: never negative."""
    fmu = cable(n, {"m_capture": M_P})
    rng = np.random.default_rng(30 + n)
    for _ in range(6):
        x = random_state(rng, n, fmu.x0)  # reeling in and out
        want = ref.capture(ref.params(n=n), x, M_P)
        jumps = want["v_after"] - want["v_before"]
        carnot = 0.5 * np.sum(want["masses"][:, None] * jumps ** 2) + 0.5 * M_P * np.sum(want["v_after"][-1] ** 2)
        energy = capture_outputs(fmu, x, n)["energy"]
        assert energy == pytest.approx(carnot, rel=1e-10) and energy > 0.0


def test_capture_conserves_the_momentum_conjugate_to_the_link_angles(cable):
    n = 6
    fmu = cable(n, {"m_capture": M_P})
    p = ref.params(n=n)
    x = random_state(np.random.default_rng(4), n, fmu.x0)
    after = x.copy()
    after[4 + n:4 + 2 * n] = capture_outputs(fmu, x, n)["omega"]
    J = np.stack([(ref.positions(p, x[0], x[1], x[4:4 + n] + 1j * ref.H * np.eye(n)[k], x[4 + 2 * n])[1:].imag
                   / ref.H) for k in range(n)])  # (link, mass, xy): d r_mass / d theta_link
    m = ref.masses(p, x[4 + 2 * n])
    with_payload = m.copy()
    with_payload[-1] += M_P
    before = np.einsum("kij,i,ij->k", J, m, ref.velocities(p, x)[1:])  # the payload at rest adds nothing
    kept = np.einsum("kij,i,ij->k", J, with_payload, ref.velocities(p, after)[1:])
    assert kept == pytest.approx(before, rel=1e-12, abs=1e-9 * np.abs(before).max())


def test_one_link_capture_matches_its_closed_form(cable):
    """One link, tip mass m: the velocity across the link is shared with the payload,
    m v_perp = (m + m_p) v_perp+, and along it the payload takes the tip's, which the
    winch holds: the tension impulse is m_p (e . v_tow - l1_dot)."""
    fmu = cable(1, {"m_capture": M_P})
    x = random_state(np.random.default_rng(8), 1, fmu.x0)
    theta, omega, l1, l1_dot = x[4], x[5], x[6], x[7]
    m = ref.masses(ref.params(n=1), l1)[0]
    e, e_perp, v_tow = np.array([np.sin(theta), np.cos(theta)]), np.array([np.cos(theta), -np.sin(theta)]), x[2:4]
    got = capture_outputs(fmu, x, 1)
    assert got["omega"][0] == pytest.approx((m * l1 * omega + M_P * e_perp @ v_tow) / ((m + M_P) * l1), rel=1e-13)
    assert got["impulse_link"][0] == pytest.approx(M_P * (e @ v_tow - l1_dot), rel=1e-12)


def test_capture_output_derivatives_match_central_differences(cable):
    """At towed states near a pickup's (the tip at the aircraft's speed), where the
    impulses are large beside round-off."""
    n = 6
    fmu = cable(n, {"m_capture": M_P})
    rng = np.random.default_rng(12)
    x = fmu.x0 + fmu.nominals * rng.uniform(-0.05, 0.05, fmu.nx)
    names = ([f"omega_captured[{j}]" for j in (1, 4, 6)] + [f"impulse_link[{j}]" for j in (1, 3, 6)]
             + ["impulse_winch", "impulse_tow_x", "impulse_tow_h", "capture_energy_loss"])
    u = np.zeros(3)
    assert abs(fmu.outputs_at(x, u, ["impulse_tow_x"])[0]) > 100.0  # a snatch, not a nudge
    exact, fd = np.zeros((len(names), fmu.nx)), np.zeros((len(names), fmu.nx))
    for k, known in enumerate(fmu.state_names):
        fmu.set_point(x, u)
        exact[:, k] = fmu.directional(names, [known], np.ones(1))
        h = 1e-4 * max(1.0, abs(x[k]))

        def at(step):
            z = x.copy()
            z[k] += step
            return fmu.outputs_at(z, u, names)

        fd[:, k] = (8 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12 * h)  # fourth order
    for i, name in enumerate(names):
        assert np.linalg.norm(exact[i] - fd[i]) <= 1e-7 * np.linalg.norm(fd[i]), name


def test_without_a_capture_mass_nothing_jumps(cable):
    n = 6
    fmu = cable(n)
    x = random_state(np.random.default_rng(2), n, fmu.x0)
    got = capture_outputs(fmu, x, n)
    assert np.array_equal(got["omega"], x[4 + n:4 + 2 * n])
    assert not np.any(got["impulse_link"]) and not np.any(got["tow"]) and got["energy"] == 0.0


def test_paper_capture_reports_the_impulse_its_model_ignores(paper_run):
    """h_t = 0 m: the tip crosses the first target at about 42 m/s, so the paper's capture
    gives the 50 kg payload about 2.1 kN s that no part of the cable carries."""
    run = paper_run(0.0)
    first, second = run.summary.captures
    at = np.searchsorted(run.trajectory["time"], run.plan.event_times[0])
    assert first.tip_ground_velocity_mps == (run.trajectory["vx_tip"][at], run.trajectory["vh_tip"][at])
    assert first.model == "paper" and first.impulse_links_Ns is None
    assert first.impulse_ignored_Ns == pytest.approx(M_P * first.tip_ground_speed_mps, rel=1e-12)
    assert 2000.0 < first.impulse_ignored_Ns < 2200.0
    assert second.payload_mass_kg == 0.0 and second.impulse_ignored_Ns == 0.0
    assert Capture.from_dict(first.to_dict()) == first
    assert "capture 1 (paper, 50 kg): tip at 41.77 m/s; 2088 N s" in towcable.report.summary_text(run.summary)


def test_plan_with_an_impulsive_capture_verifies_through_the_capture_map(paper_run, impulsive_run):
    """Planned through the capture's jump and re-simulated independently with it: the tip on
    both targets, the impulses reported, and the second phase starting from the jumped rates."""
    run = impulsive_run
    assert run.verified and all(p.capture == "impulsive" for p in run.scenario.pickup)
    first = run.summary.captures[0]
    assert first.model == "impulsive" and first.impulse_ignored_Ns is None
    assert first.energy_dissipated_J > 0.0 and len(first.impulse_links_Ns) == 6
    tow = float(np.hypot(*first.impulse_tow_point_Ns))
    assert (f"capture 1 (impulsive, 50 kg): tip at {first.tip_ground_speed_mps:.2f} m/s; impulse {tow:.0f} N s "
            "at the tow point") in towcable.report.summary_text(run.summary)
    t1, traj = run.plan.event_times[0], run.trajectory
    pre, post = np.flatnonzero(traj["time"] == t1)  # the re-simulation's last sample of phase 1, first of phase 2
    omega = [f"omega[{j}]" for j in range(1, 7)]
    jump = np.array([traj[name][post] - traj[name][pre] for name in omega])
    planned = run.plan.phases[1].x[0][10:16]  # the event node holds the state after the capture
    assert np.max(np.abs(jump)) > 1e-2  # the rates jump
    assert planned == pytest.approx([traj[name][post] for name in omega], abs=1e-3 * np.max(np.abs(jump)))
    assert run.J != pytest.approx(paper_run(0.0).J, rel=1e-3)  # another problem than the paper's


@pytest.mark.slow
def test_softer_snatch_plans_keep_their_limits_in_the_re_simulation(paper_run):
    """A capture speed limit costs reel effort; letting the winch pay out at the capture can
    only help; the limits hold on the independently re-simulated capture."""
    s = towcable.load_scenario("paper", {"pickup.capture": "impulsive", "pickup.0.max_capture_speed": 30.0})
    zero = towcable.solve(s, warm_start=paper_run(0.0).plan)
    free = towcable.solve(s.replace({"pickup.0.reel_rate_at_capture": "free"}), warm_start=zero.plan)
    for run in (zero, free):
        assert run.verified and run.summary.captures[0].tip_ground_speed_mps <= 30.0 * (1 + 1e-4)
    assert zero.J > 5 * paper_run(0.0).J and free.J <= zero.J * (1 + 1e-6)
    impulse = towcable.solve(s.replace({"pickup.0.max_capture_speed": math.inf, "pickup.0.max_impulse": 100.0}),
                             warm_start=paper_run(0.0).plan)
    links = impulse.summary.captures[0].impulse_links_Ns
    assert impulse.verified and max(abs(v) for v in links) <= 100.0 * (1 + 1e-4)


@pytest.mark.slow
def test_tow_point_tension_limit_holds_along_the_re_simulated_plan(paper_run):
    """h_t = 40 m, its peak tension cut by a tenth (at 0 m the peak is the towed body's own
    weight after the pickup, which no plan can lower)."""
    plain = paper_run(40.0)
    limit = 0.9 * plain.summary.peak_tension_N
    run = towcable.solve(plain.scenario.replace({"solver.tension_max": limit}), warm_start=plain.plan)
    assert run.verified and run.summary.peak_tension_N <= limit * (1 + 1e-4) and run.J > plain.J


@pytest.mark.slow
def test_a_sink_rate_limit_holds_at_the_re_simulated_capture_and_a_plan_made_without_it_breaks_it(paper_run):
    """At h_t = 40 m the paper's plan meets its second target sinking at about 5.7 m/s; held to
    2 m/s it arrives flatter, at a cost, and the limit holds on the independent re-simulation."""
    plain = paper_run(40.0)
    sink = -plain.summary.captures[1].tip_ground_velocity_mps[1]
    assert sink > 4.0
    limited = plain.scenario.replace({"pickup.1.max_sink_rate": 2.0})
    broken = limits_broken(limited, resimulate(limited, plain.plan).trajectory, plain.summary.captures)
    assert [b.split(":")[0] for b in broken] == ["pickup.1.max_sink_rate"] and f"{sink:.2f} m/s" in broken[0]
    run = towcable.solve(limited, warm_start=plain.plan)
    assert run.verified and -run.summary.captures[1].tip_ground_velocity_mps[1] <= 2.0 * (1 + 1e-4)
    assert run.J > plain.J
