"""REPRODUCTION.md: every number and claim of the paper's text beside the studies' results,
with the difference and a verdict, and the studies' own numbers case by case."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from towcable.problem import paper
from towcable.studies.case_data import CaseData
from towcable.planning.equilibrium import scenario_equilibrium
from towcable.problem.scenario import Scenario

SECTIONS = ("terrain", "gust", "wind")  # REPRODUCTION.md's sections, in this order
MARK = "<!-- section: {} -->"  # opens a study's section, which that study's next run replaces alone
MARK_LINE = re.compile(r"^<!-- section: (\w+) -->\n", re.M)  # MARK, with the name to read back
POWERS = np.round(np.arange(1.0, 4.0 + 1e-9, 0.01), 2)  # the powers p tried for J(0) + c h_t^p
QUADRATIC_P = 0.25  # "nearly quadratic": the best power within this of 2
HALF_DIGIT_M = 0.005  # half the last digit the paper quotes the equilibrium to
DEFLECTION_REL = 0.05  # a deflection within this fraction of the paper's "approximately" matches
EVENT_TOL_S = 1e-9  # a sample at the pickup's instant is the end of the phase before it
TENSION_JUMP_REL = 0.01  # a jump above this fraction of the tension before it is a discontinuity
REEL_JUMP_M_S2 = 0.1  # a reel-acceleration jump above this is a discontinuity
SMALL_TAIL_M_S = 5.0  # the wind study's "small tail winds": 0 < v_w <= this
TIME_TOL_S = 2.0  # the paper's "approximately 5 s" matched within this
PHASE_ONE_SHARE = 0.8  # "almost exclusively in the first phase": at least this share of J
TABLE_HEAD = ("| the paper's text | paper | ours | difference (ours - paper) | verdict |\n"
              "|---|---|---|---|---|")
INTRO = ("# Reproduction of Williams, Sgarioto and Trivailo (2006)\n\n"
         "The copy of the paper at hand has no figure images (Figs. 3-13 are their captions only), so no value "
         "can be read off its figures. Compared here is every number and claim its text states, each beside this "
         "model's result, with the difference (absolute and relative, where the paper gives a number) and a "
         "verdict: matched, partly, or not reproduced. Below each comparison are this model's numbers case by "
         "case, for a reader who has the printed figures. Costs are J = integral of u_reel^2 dt, in m^2/s^3.\n\n")


@dataclass(frozen=True)
class CostFit:
    """J(h_t) = J(0) + c h_t^2 with J(0) the measured cost on flat ground and c >= 0 by least
    squares (a hill cannot make the plan cheaper), and the best power p of J(0) + c_p h_t^p,
    which says how nearly quadratic the growth is."""

    h: np.ndarray  # m
    J: np.ndarray  # m^2/s^3, measured
    c: float  # s^-3
    power: float
    c_power: float

    @property
    def J0(self) -> float:
        return float(self.J[self.h == 0][0])

    def __call__(self, h) -> np.ndarray:
        return self.J0 + self.c * np.asarray(h, dtype=float) ** 2

    @property
    def residuals(self) -> np.ndarray:
        """Measured minus fitted, m^2/s^3, at the fitted heights."""
        return self.J - self(self.h)

    @property
    def r2(self) -> float:
        return float(1 - np.sum(self.residuals ** 2) / np.sum((self.J - self.J.mean()) ** 2))


def _growth(h: np.ndarray, dJ: np.ndarray, p: float) -> float:
    """The least-squares c >= 0 of dJ = c h^p."""
    return max(0.0, float(np.dot(h ** p, dJ) / np.dot(h ** p, h ** p)))


def cost_fit(h, J) -> CostFit | None:
    """The fit of J against h_t, which needs the flat-ground case and two more; else None."""
    h, J = np.asarray(h, dtype=float), np.asarray(J, dtype=float)
    if np.count_nonzero(h == 0) != 1 or len(h) < 3:
        return None
    dJ = J - J[h == 0][0]
    miss = [np.sum((dJ - _growth(h, dJ, p) * h ** p) ** 2) for p in POWERS]
    power = float(POWERS[int(np.argmin(miss))])
    return CostFit(h, J, _growth(h, dJ, 2.0), power, _growth(h, dJ, power))


def tension_jump(c: CaseData) -> tuple[float, float]:
    """The tow-point tension just before the first pickup and its jump across it, N: each
    side's two samples nearest the pickup extrapolated to its instant (the log samples the
    trajectory at intervals, not at the pickup's both sides)."""
    t, T = c.traj["time"], c.traj["tension"]
    t1 = c.summary.event_times[0]
    before, after = t <= t1 + EVENT_TOL_S, t > t1 + EVENT_TOL_S
    tb, Tb, ta, Ta = t[before][-2:], T[before][-2:], t[after][:2], T[after][:2]
    at_before = Tb[1] + (Tb[1] - Tb[0]) * (t1 - tb[1]) / (tb[1] - tb[0])
    at_after = Ta[0] - (Ta[1] - Ta[0]) * (ta[0] - t1) / (ta[1] - ta[0])
    return float(at_before), float(at_after - at_before)


def reel_jump(c: CaseData) -> float:
    """The reel acceleration's jump across the first pickup, m/s^2 (after - before)."""
    return float(c.plan.phases[1].u[0] - c.plan.phases[0].u[-1])


def phase_costs(c: CaseData) -> list[float]:
    """The integral of u_reel^2 over each phase of the plan, m^2/s^3 (exact for its linear
    or constant control)."""
    out = []
    for ph in c.plan.phases:
        dt, u = np.diff(ph.t), np.asarray(ph.u, dtype=float)
        if c.plan.control_kind == "linear":
            out.append(float(np.sum(dt * (u[:-1] ** 2 + u[:-1] * u[1:] + u[1:] ** 2) / 3)))
        else:
            out.append(float(np.sum(dt * u ** 2)))
    return out


def _height(c: CaseData) -> float:
    return c.scenario.terrain.height


def _wind(c: CaseData) -> float:
    return c.scenario.wind.pulse_amplitude


def _ordered(cases: list[CaseData], param) -> list[tuple[float, CaseData]]:
    """The verified cases as (parameter, case), in the parameter's order."""
    return sorted(((param(c), c) for c in cases if c.ok), key=lambda p: p[0])


def _row(claim: str, quoted: str, ours: str, diff: str, verdict: str) -> str:
    return f"| {claim} | {quoted} | {ours} | {diff} | {verdict} |"


def _diff(ours: float, quoted: float, unit: str, digits: int = 2) -> str:
    """ours - quoted, absolute and relative to the quoted value."""
    d = ours - quoted
    return f"{d:+.{digits}f} {unit} ({100 * d / quoted:+.2f} %)"


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def _unverified(cases: list[CaseData]) -> list[str]:
    """A line naming the cases left out because they were not verified, if any."""
    left = [c.outcome.case.label for c in cases if not c.ok]
    return [f"Not verified, so left out: {', '.join(left)}.", ""] if left else []


def _equilibrium_rows(eq) -> list[str]:
    """The initial tip's offset and altitude error, to the paper's two decimals."""
    trail, err = eq.trail, eq.positions[-1, 1] - paper.TARGET_H_M
    return [_row("initially the cable tip is roughly 405.60 m from the first target", f"{paper.TRAIL_M:.2f} m",
                 f"{trail:.2f} m behind the aircraft (so {trail + paper.FIRST_TARGET_X_M:.2f} m from the target "
                 f"at x = {paper.FIRST_TARGET_X_M:g} m: the paper's number is the trail)",
                 _diff(trail, paper.TRAIL_M, "m", 3),
                 "matched, as the trail" if abs(trail - paper.TRAIL_M) <= HALF_DIGIT_M else "not reproduced"),
            _row("with an altitude error of 122.29 m", f"{paper.ALTITUDE_ERROR_M:.2f} m", f"{err:.2f} m",
                 _diff(err, paper.ALTITUDE_ERROR_M, "m", 3),
                 "matched" if abs(err - paper.ALTITUDE_ERROR_M) <= HALF_DIGIT_M else "not reproduced")]


def _cost_rows(ok: list[tuple[float, CaseData]], fit: CostFit | None) -> list[str]:
    h = [x for x, _ in ok]
    J = np.array([c.summary.J for _, c in ok])
    rising = int(np.sum(np.diff(J) > 0))
    rows = [_row("increasing the terrain height increases the cost (Fig. 3)", "rising",
                 f"J = {J[0]:.2f} at h_t = {h[0]:g} m to {J[-1]:.2f} at {h[-1]:g} m, rising at {rising} of "
                 f"{len(J) - 1} steps", "-", "matched" if rising == len(J) - 1 else "partly")]
    if fit is not None:
        shape = "steeper" if fit.power > 2 else "flatter"
        rows.append(_row("a nearly quadratic increase in cost (Fig. 3)", "power 2",
                         f"J(0) + c h_t^2 with c = {fit.c:.4g} s^-3: R^2 = {fit.r2:.3f}, residuals "
                         f"{fit.residuals.min():+.1f} to {fit.residuals.max():+.1f} m^2/s^3; best power "
                         f"p = {fit.power:.2f}", f"{fit.power - 2:+.2f} in the power",
                         "matched" if abs(fit.power - 2) <= QUADRATIC_P else f"partly: {shape} than quadratic"))
    return rows


def _pickup_rows(ok: list[tuple[float, CaseData]]) -> list[str]:
    h = [x for x, _ in ok]
    du = np.array([reel_jump(c) for _, c in ok])
    t1 = np.array([c.summary.event_times[0] for _, c in ok])
    falling = int(np.sum(np.diff(t1) < 0))
    return [_row("the controls are discontinuous at the first pickup (Fig. 4)", "a jump",
                 f"the reel acceleration jumps by {du.min():+.2f} to {du.max():+.2f} m/s^2 "
                 f"(by more than {REEL_JUMP_M_S2:g} m/s^2 in {np.sum(np.abs(du) > REEL_JUMP_M_S2)} of {len(du)} cases)",
                 "-", "matched" if np.all(np.abs(du) > REEL_JUMP_M_S2) else "partly"),
            _row("the first pickup moves earlier as the terrain rises (Fig. 5)", "earlier",
                 f"{t1[0]:.2f} s at h_t = {h[0]:g} m to {t1[-1]:.2f} s at {h[-1]:g} m, earlier at {falling} of "
                 f"{len(t1) - 1} steps", f"{t1[-1] - t1[0]:+.2f} s over the sweep",
                 "matched" if falling == len(t1) - 1 else "partly" if t1[-1] < t1[0] else "not reproduced")]


def _tension_rows(ok: list[tuple[float, CaseData]]) -> list[str]:
    h = [x for x, _ in ok]
    jumps = np.array([tension_jump(c) for _, c in ok])
    peak = np.array([c.summary.peak_tension_N for _, c in ok])
    low = np.array([c.summary.min_tension_N for _, c in ok])
    steps = np.sum(jumps[:, 1] > TENSION_JUMP_REL * jumps[:, 0])
    k = int(np.argmin(low))
    return [_row("the tension at the aircraft is discontinuous at the first pickup (Fig. 6)", "a jump",
                 f"jumps by {jumps[0, 1]:+.0f} N at h_t = {h[0]:g} m to {jumps[-1, 1]:+.0f} N at {h[-1]:g} m "
                 f"(over {100 * TENSION_JUMP_REL:g} % of the tension in {steps} of {len(h)} cases)", "-",
                 "matched" if steps == len(h) else "partly"),
            _row("the high-terrain cases' reel accelerations cause significant tension peaks (Fig. 6)", "higher",
                 f"peak {peak[0]:.0f} N at h_t = {h[0]:g} m to {peak[-1]:.0f} N at {h[-1]:g} m", "-",
                 "matched" if peak[-1] > peak[0] else "not reproduced"),
            _breaking_row(h, peak, ok[0][1]),
            _row("large positive reel accelerations could slacken the cable (Fig. 6)", "possibly 0 N",
                 f"lowest tension {low[k]:.0f} N (at h_t = {h[k]:g} m)", f"{low[k]:+.0f} N above slack",
                 "matched: slack reached" if low[k] <= 0 else "not reproduced: never slack")]


def _breaking_row(h: list[float], peak: np.ndarray, c: CaseData) -> str:
    """The paper sizes no line: its peaks beside the full-section breaking load of the
    scenario's line (its diameter and cable.tensile_strength)."""
    load = dataclasses.replace(c.scenario.cable, breaking_load=0.0).breaking_load_N
    over = [f"{x:g} m ({p:.0f} N)" for x, p in zip(h, peak) if p >= load]
    d_mm = 1e3 * c.scenario.cable.diameter
    ours = (f"above it at h_t = {', '.join(over)}" if over else "below it in every case") + \
        f"; the highest peak is {peak.max() / load:.2f} of it"
    return _row(f"(the paper sizes no line) the tension peaks against a {d_mm:g} mm line's breaking load, "
                f"{load:.0f} N at {c.scenario.cable.tensile_strength / 1e6:.0f} MPa", "-", ours, "-",
                "a finding: these plans need a stronger line" if over else "within the line's strength")


def _deflection_rows(ok: list[tuple[float, CaseData]]) -> list[str]:
    by = dict(ok)
    rows = []
    for ht, quoted in paper.DEFLECTION_M.items():
        claim = f"the largest lateral deflection is approximately {quoted:g} m at h_t = {ht:g} m (Figs. 7-8)"
        if ht not in by:
            rows.append(_row(claim, f"{quoted:g} m", "not verified", "-", "not comparable"))
            continue
        d = by[ht].summary.max_deflection_m
        rows.append(_row(claim, f"{quoted:g} m", f"{d:.1f} m", _diff(d, quoted, "m", 1),
                         "matched" if abs(d - quoted) <= DEFLECTION_REL * quoted else "not reproduced"))
    return rows


def _quadratic_text(fit: CostFit) -> list[str]:
    """How nearly quadratic the cost grows, in plain words."""
    r = fit.residuals
    lo, hi = int(np.argmin(r)), int(np.argmax(r))
    return [f"How nearly quadratic: with J(0) = {fit.J0:.2f} m^2/s^3 as measured and c >= 0 by least squares, "
            f"J(0) + c h_t^2 has c = {fit.c:.4g} s^-3 and R^2 = {fit.r2:.3f}; it misses by {r[lo]:+.1f} m^2/s^3 at "
            f"h_t = {fit.h[lo]:g} m ({100 * r[lo] / fit.J[lo]:+.0f} % of J) and {r[hi]:+.1f} m^2/s^3 at "
            f"{fit.h[hi]:g} m ({100 * r[hi] / fit.J[hi]:+.0f} %). The best power of J(0) + c h_t^p is p = "
            f"{fit.power:.2f}: the cost grows {'faster' if fit.power > 2 else 'slower'} than quadratically; the "
            f"parabola lies above the measured cost at h_t = {_heights(fit.h[r < 0])} m and below it at "
            f"{_heights(fit.h[r > 0])} m.", ""]


def _heights(h: np.ndarray) -> str:
    return ", ".join(f"{x:g}" for x in h) or "none"


def _terrain_cases(ok: list[tuple[float, CaseData]], fit: CostFit | None) -> list[str]:
    head = ["h_t (m)", "J (m^2/s^3)", "J(0) + c h_t^2", "first pickup (s)", "second pickup (s)",
            "peak tension (N)", "min tension (N)", "tension jump at pickup (N)", "reel-acceleration jump (m/s^2)",
            "max deflection (m)"]
    rows = []
    for h, c in ok:
        sm = c.summary
        rows.append([f"{h:g}", f"{sm.J:.2f}", "-" if fit is None else f"{float(fit(h)):.2f}",
                     f"{sm.event_times[0]:.2f}", f"{sm.event_times[-1]:.2f}", f"{sm.peak_tension_N:.0f}",
                     f"{sm.min_tension_N:.0f}", f"{tension_jump(c)[1]:+.0f}", f"{reel_jump(c):+.2f}",
                     f"{sm.max_deflection_m:.1f}"])
    return _table(head, rows)


def terrain_section(cases: list[CaseData], equilibrium) -> str:
    """The terrain study's comparison with the paper, and its numbers per case."""
    ok = _ordered(cases, _height)
    fit = cost_fit([h for h, _ in ok], [c.summary.J for _, c in ok])
    lines = ["## Terrain study (Figs. 3-8)", "", TABLE_HEAD, *_equilibrium_rows(equilibrium)]
    if ok:
        lines += [*_cost_rows(ok, fit), *_pickup_rows(ok), *_tension_rows(ok)]
    lines += [*_deflection_rows(ok), ""]
    if fit is not None:
        lines += _quadratic_text(fit)
    lines += ["This model's cases:", "", *_terrain_cases(ok, fit), "", *_unverified(cases)]
    return "\n".join(lines).rstrip() + "\n"


def trail_at_pickup(c: CaseData) -> float:
    """How far the tip lags behind the aircraft at the first pickup, m (horizontally)."""
    t = c.traj["time"]
    k = int(np.searchsorted(t, c.summary.event_times[0] + EVENT_TOL_S)) - 1
    return float(c.traj["x_a"][k] - c.traj["x_tip"][k])


def _gust_changes(by: dict, chain: str) -> dict[float, float]:
    """J with the gust over J without it, less 1, per hill height solved both ways."""
    return {h: c.summary.J / by[("none", h)].summary.J - 1
            for (ch, h), c in sorted(by.items()) if ch == chain and ("none", h) in by}


def _gust_row(chain: str, sign: int, r: dict[float, float]) -> str:
    """The paper's 10-20 % against the gust's changes over the hills: their spread, their
    median's distance from the band, and how many lie in it."""
    lo, hi = paper.GUST_COST_CHANGE
    v = np.array(list(r.values()))
    along = sign * v  # positive in the paper's direction
    med = float(np.median(along))
    inside, agree, n = int(np.sum((along >= lo) & (along <= hi))), int(np.sum(along > 0)), len(v)
    edge = lo if med < lo else hi
    beyond = 0.0 if lo <= med <= hi else med - edge
    diff = ("median within the band" if beyond == 0 else
            f"median {100 * sign * beyond:+.1f} points from the band's {100 * sign * edge:+.0f} % edge "
            f"({100 * abs(beyond) / edge:.0f} % of it)")
    verdict = ("matched" if beyond == 0 and agree == n else "partly" if agree > n / 2 or beyond == 0
               else "not reproduced")
    return _row(f"{chain} gusts make the cost about 10-20 % {'lower' if sign < 0 else 'higher'} than no wind "
                "(Fig. 9)", f"{100 * sign * lo:+.0f} to {100 * sign * hi:+.0f} %",
                f"{100 * v.min():+.1f} to {100 * v.max():+.1f} % over h_t = {min(r):g}-{max(r):g} m, median "
                f"{100 * sign * med:+.1f} %; {inside} of {n} heights within the band, {agree} of {n} "
                f"{'lower' if sign < 0 else 'higher'}", diff, verdict)


def _tail_gust_row(cases: list[CaseData]) -> list[str]:
    """The paper's one failed solve, the tail gust over the 110 m hill, against ours."""
    found = [c for c in cases if c.outcome.case.chain == "tail" and c.outcome.case.coords == (110.0,)]
    if not found:
        return []
    c = found[0]
    ours = f"solved and verified, J = {c.summary.J:.2f}" if c.ok else "not verified"
    verdict = (f"not reproduced: the bound l1 >= {c.scenario.solver.l1_min:g} m keeps the first link's length positive"
               if c.ok else "matched")
    return [_row("with a tail gust and 110 m terrain the optimizer failed to find a solution", "no solution", ours,
                 "-", verdict)]


def _lag_row(by: dict) -> list[str]:
    """The tip's lag behind the aircraft at the first pickup, head gust against no gust."""
    pairs = [(trail_at_pickup(c), trail_at_pickup(by[("none", h)]))
             for (ch, h), c in sorted(by.items()) if ch == "head" and ("none", h) in by]
    if not pairs:
        return []
    d = np.array([a - b for a, b in pairs])
    return [_row("a head gust makes the cable lag farther behind the aircraft near the first pickup", "farther",
                 f"the tip's trail at the first pickup {d.min():+.1f} to {d.max():+.1f} m against no gust "
                 f"(farther at {np.sum(d > 0)} of {len(d)} heights)", "-",
                 "matched" if np.all(d > 0) else "partly" if np.any(d > 0) else "not reproduced")]


def _gust_cases(by: dict) -> list[str]:
    head = ["h_t (m)", "J, no gust", "J, head gust", "head vs none", "J, tail gust", "tail vs none",
            "trail at first pickup, none / head / tail (m)"]
    rows = []
    for h in sorted({h for _, h in by}):
        got = {ch: by.get((ch, h)) for ch in ("none", "head", "tail")}
        J = {ch: c.summary.J if c else None for ch, c in got.items()}

        def vs(ch):
            return "-" if J[ch] is None or J["none"] is None else f"{100 * (J[ch] / J['none'] - 1):+.1f} %"

        rows.append([f"{h:g}", *("-" if J[ch] is None else f"{J[ch]:.2f}" for ch in ("none", "head")), vs("head"),
                     "-" if J["tail"] is None else f"{J['tail']:.2f}", vs("tail"),
                     " / ".join("-" if c is None else f"{trail_at_pickup(c):.1f}" for c in got.values())])
    return _table(head, rows)


def gust_section(cases: list[CaseData]) -> str:
    """The gust study's comparison with the paper, and its numbers per hill height."""
    by = {(c.outcome.case.chain, _height(c)): c for c in cases if c.ok}
    lines = ["## Gust study (Figs. 9-10)", "", TABLE_HEAD]
    for chain, sign in (("head", -1), ("tail", +1)):
        r = _gust_changes(by, chain)
        if r:
            lines.append(_gust_row(chain, sign, r))
    lines += [*_tail_gust_row(cases), *_lag_row(by), "", "This model's cases:", "", *_gust_cases(by), "",
              *_unverified(cases)]
    return "\n".join(lines).rstrip() + "\n"


def _tail_wind_rows(by: dict[float, CaseData]) -> list[str]:
    """Small tail winds against large ones, each against no wind."""
    J0 = by[0.0].summary.J
    change = {v: c.summary.J / J0 - 1 for v, c in by.items() if v > 0}
    small = {v: r for v, r in change.items() if v <= SMALL_TAIL_M_S}
    rows = []
    if small:
        v = min(small, key=small.get)
        each = ", ".join(f"{100 * r:+.1f} %" for _, r in sorted(small.items()))
        rows.append(_row("small tail winds can improve the manoeuvre slightly (Fig. 11)", "slightly lower",
                         f"lowest J at v_w = {v:+g} m/s: {100 * small[v]:+.1f} % against no wind (tail winds up "
                         f"to {SMALL_TAIL_M_S:g} m/s: {each})", "-", "matched" if small[v] < 0 else "not reproduced"))
    if change:
        top = max(change)
        above = [v for v in sorted(change) if all(change[w] > 0 for w in change if w >= v)]
        ours = (f"J above no wind's from v_w = {above[0]:+g} m/s on; {100 * change[top]:+.1f} % at {top:+g} m/s"
                if above else f"J never above no wind's ({100 * change[top]:+.1f} % at {top:+g} m/s)")
        rows.append(_row("larger tail winds increase the cost over no wind (Fig. 11)", "higher", ours, "-",
                         "matched" if above else "not reproduced"))
    return rows


def _head_wind_rows(by: dict[float, CaseData]) -> list[str]:
    """The head winds' longer manoeuvre and their control effort, by phase."""
    T0 = by[0.0].summary.event_times[-1]
    head = {v: c for v, c in by.items() if v < 0}
    strongest = -paper.STRONGEST_WIND_M_S
    if strongest not in head:
        return []
    dT = {v: c.summary.event_times[-1] - T0 for v, c in head.items()}
    share = {v: _phase_one_share(c) for v, c in head.items()}
    return [_row("in head winds the manoeuvre takes approximately 5 s longer", f"+{paper.HEAD_WIND_EXTRA_S:g} s",
                 f"{dT[strongest]:+.2f} s at v_w = {strongest:g} m/s ({min(dT.values()):+.2f} to "
                 f"{max(dT.values()):+.2f} s over the head winds)", _diff(dT[strongest], paper.HEAD_WIND_EXTRA_S, "s"),
                 "matched" if abs(dT[strongest] - paper.HEAD_WIND_EXTRA_S) <= TIME_TOL_S else "not reproduced"),
            _row("in head winds the control effort is almost exclusively in the first phase (Fig. 12a)", "almost all",
                 f"{100 * share[strongest]:.0f} % of J in the first phase at v_w = {strongest:g} m/s "
                 f"({100 * min(share.values()):.0f} to {100 * max(share.values()):.0f} % over the head winds)", "-",
                 "matched" if min(share.values()) >= PHASE_ONE_SHARE else
                 "partly" if share[strongest] >= PHASE_ONE_SHARE else "not reproduced")]


def _both_phases_row(by: dict[float, CaseData]) -> list[str]:
    """The strongest tail wind's reeling in each phase, and its lag against the head wind's."""
    top, bottom = paper.STRONGEST_WIND_M_S, -paper.STRONGEST_WIND_M_S
    if top not in by or bottom not in by:
        return []
    second = 1 - _phase_one_share(by[top])
    lag = trail_at_pickup(by[bottom]) - trail_at_pickup(by[top])
    return [_row("in tail winds significant reeling occurs in both phases (Fig. 12b)", "both phases",
                 f"{100 * (1 - second):.0f} % of J in the first phase, {100 * second:.0f} % in the second at "
                 f"v_w = {top:+g} m/s", "-",
                 "matched" if min(second, 1 - second) >= 1 - PHASE_ONE_SHARE else "not reproduced"),
            _row("the towed vehicle lags significantly farther behind the aircraft in the head wind (Fig. 13)",
                 "farther", f"the tip's trail at the first pickup is {lag:+.1f} m longer at v_w = {bottom:g} than "
                 f"at {top:+g} m/s", "-", "matched" if lag > 0 else "not reproduced")]


def _phase_one_share(c: CaseData) -> float:
    costs = phase_costs(c)
    return costs[0] / sum(costs)


def _wind_cases(ok: list[tuple[float, CaseData]], still: CaseData | None) -> list[str]:
    head = ["v_w (m/s)", "J (m^2/s^3)", "vs no wind", "first pickup (s)", "end (s)", "vs no wind (s)",
            "J in the first phase", "trail at first pickup (m)"]
    rows = []
    for v, c in ok:
        sm = c.summary
        vs = "-" if still is None else f"{100 * (sm.J / still.summary.J - 1):+.1f} %"
        dT = "-" if still is None else f"{sm.event_times[-1] - still.summary.event_times[-1]:+.2f}"
        rows.append([f"{v:+g}", f"{sm.J:.2f}", vs, f"{sm.event_times[0]:.2f}", f"{sm.event_times[-1]:.2f}",
                     dT, f"{100 * _phase_one_share(c):.0f} %", f"{trail_at_pickup(c):.1f}"])
    return _table(head, rows)


def wind_section(cases: list[CaseData]) -> str:
    """The wind study's comparison with the paper, and its numbers per wind speed."""
    ok = _ordered(cases, _wind)
    by = dict(ok)
    lines = ["## Wind study (Figs. 11-13)", "", TABLE_HEAD]
    if 0.0 in by:
        lines += [*_tail_wind_rows(by), *_head_wind_rows(by), *_both_phases_row(by)]
    lines += ["", "This model's cases:", "", *_wind_cases(ok, by.get(0.0)), "", *_unverified(cases)]
    return "\n".join(lines).rstrip() + "\n"


def _sections(text: str) -> dict[str, str]:
    """The sections of a REPRODUCTION.md by study name, each as MARK opened it."""
    parts = MARK_LINE.split(text)
    return {name: body.strip() for name, body in zip(parts[1::2], parts[2::2])}


def study_section(name: str, cases: list[CaseData], scenario: Scenario) -> str:
    """The section of REPRODUCTION.md for one of the paper's studies (SECTIONS), from its
    cases and their scenario (whose towed equilibrium the terrain section compares)."""
    if name == "terrain":
        return terrain_section(cases, scenario_equilibrium(scenario))
    return {"gust": gust_section, "wind": wind_section}[name](cases)


def write_reproduction(root: Path, sections: dict[str, str], timing: dict[str, str]) -> Path:
    """REPRODUCTION.md in root: the given studies' sections (each with its timing line) in
    place of their earlier ones, the other studies' sections as they were."""
    path = root / "REPRODUCTION.md"
    kept = _sections(path.read_text()) if path.is_file() else {}
    kept.update({name: (text.strip() + "\n\n" + timing.get(name, "")).strip() for name, text in sections.items()})
    body = "\n\n".join(f"{MARK.format(n)}\n{kept[n]}" for n in SECTIONS if n in kept)
    root.mkdir(parents=True, exist_ok=True)
    path.write_text(INTRO + body + "\n")
    return path
