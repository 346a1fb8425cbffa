"""A plan made on the rigid-link cable re-simulated on the elastic line: the same reel
control from the same towed start (the elastic line's own equilibrium there), each
payload joining the tip mass with the momentum of that mass conserved, and what the
line then carries: its peak snatch tension, when and in which link, and which links
went slack."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_elastic_fmu, build_fmu
from towcable.model.cable_fmu import CableFMU
from towcable.model.elastic_fmu import ElasticFMU
from towcable.optimizer.plan import Plan
from towcable.problem.pickup import check_plan_fits
from towcable.problem.scenario import Scenario

SAMPLE_S = 0.002  # output interval: a tenth of the fastest link mode's period on the paper's line
RTOL = 1e-8  # relative tolerance; the absolute one is RTOL times each state's nominal value


@dataclass(frozen=True)
class ElasticRun:
    """What the elastic line did under the plan; error says why it could not be run."""

    EA_N: float
    damping_ratio: float
    peak_tension_N: float = math.nan  # the largest tension of any link at any time
    peak_time_s: float = math.nan
    peak_link: int = 0  # 1-based; 0 when not run
    slack_links: tuple[int, ...] = ()  # 1-based links whose stretch went below zero after the start
    miss_m: tuple[float, ...] = ()  # the tip's distance to each target at the plan's event
    error: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        return {**d, "slack_links": list(self.slack_links), "miss_m": list(self.miss_m)}

    @classmethod
    def from_dict(cls, d: dict) -> "ElasticRun":
        return cls(**{**d, "slack_links": tuple(d["slack_links"]), "miss_m": tuple(d["miss_m"])})


def _start(scenario: Scenario, plan: Plan) -> dict:
    """The elastic line's start values: the plan's initial tow point, reel and masses (the
    rigid positions, the first guess of the elastic equilibrium)."""
    x0 = plan.phases[0].x[0]
    n = scenario.cable.n_links
    with CableFMU(build_fmu(n), scenario.fmu_parameters(), equilibrium=False) as rigid:
        masses = rigid.outputs_at(x0, np.zeros(rigid.nu), [f"{c}[{j}]" for c in "xh" for j in range(1, n + 1)])
        start = {name: float(x0[rigid.state_names.index(name)]) for name in ("x_a", "h_a", "vx_a", "vh_a", "l1",
                                                                               "l1_dot")}
    start.update({f"x[{j}]": float(masses[j - 1]) for j in range(1, n + 1)})
    start.update({f"h[{j}]": float(masses[n + j - 1]) for j in range(1, n + 1)})
    return start


def momentum_capture(fmu: ElasticFMU, x: np.ndarray, payload_mass: float) -> np.ndarray:
    """The payload at rest joins the tip mass: its velocity drops so that the momentum of
    the tip mass with the payload is conserved; every other state is held."""
    n = fmu.n
    (m_tip,) = fmu.outputs_at(x, np.zeros(fmu.nu), ["m_tip"])
    after = x.copy()
    for name in (f"vx[{n}]", f"vh[{n}]"):
        after[fmu.state_names.index(name)] *= m_tip / (m_tip + payload_mass)
    return after


def _fly(fmu: ElasticFMU, scenario: Scenario, plan: Plan) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Times, link tensions and stretches at every sample, and the miss at each event."""
    n = fmu.n
    names = [f"tension_link[{j}]" for j in range(1, n + 1)] + [f"stretch[{j}]" for j in range(1, n + 1)]
    x, mass = fmu.x0.copy(), scenario.body.mass
    times, values, misses = [], [], []
    u = np.zeros(fmu.nu)
    reel = fmu.input_names.index("u_reel")
    for ph, pickup in zip(plan.phases, scenario.pickup):
        fmu.set_tunable({"m_end": mass})
        t = np.append(np.arange(ph.t[0], ph.t[-1], SAMPLE_S), ph.t[-1])
        states, _ = integrate(fmu, x, t, ControlTable(("u_reel",), ph.t, ph.u, plan.control_kind == "constant"),
                              u, RTOL)
        control = ph.control(t, plan.control_kind)
        for k in range(len(t)):
            u[reel] = control[k]
            values.append(fmu.outputs_at(states[k], u, names))
        times.append(t)
        tip = fmu.outputs_at(states[-1], u, ["x_tip", "h_tip"])
        misses.append(float(np.hypot(tip[0] - pickup.x, tip[1] - pickup.h)))
        x = momentum_capture(fmu, states[-1], pickup.payload_mass)
        mass += pickup.payload_mass
    return np.concatenate(times), np.array(values), misses


def resimulate_elastic(scenario: Scenario, plan: Plan) -> ElasticRun:
    """Re-runs the plan on the elastic line of the scenario's cable.EA and damping_ratio; a
    failed simulation is reported, not raised (a plan of another problem is refused)."""
    check_plan_fits(scenario, plan)
    n = scenario.cable.n_links
    try:
        with ElasticFMU(build_elastic_fmu(n), scenario.elastic_parameters(), _start(scenario, plan)) as fmu:
            t, y, misses = _fly(fmu, scenario, plan)
    except FMUError as e:
        return ElasticRun(scenario.cable.EA, scenario.cable.damping_ratio, error=str(e))
    tension, stretch = y[:, :n], y[:, n:]
    k, link = np.unravel_index(np.argmax(tension), tension.shape)
    slack = tuple(int(j) + 1 for j in np.flatnonzero(np.any(stretch < 0.0, axis=0)))
    return ElasticRun(scenario.cable.EA, scenario.cable.damping_ratio, float(tension[k, link]), float(t[k]),
                      int(link) + 1, slack,
                      tuple(misses))
