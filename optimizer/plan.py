"""A solved plan: per phase the node times, states and controls, the NLP point it came
from (to warm-start a neighbouring problem exactly) and its multipliers as functions of
time (to warm-start primal and dual on another mesh or from a later time)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

CONTROL_KINDS = ("linear", "constant")
MESH_MATCH = 1e-12  # node fractions of a phase this close: the same mesh


@dataclass(frozen=True)
class NLPPoint:
    """The decision vector with its multipliers, and the shape of the NLP it solves."""

    z: np.ndarray
    multipliers_g: np.ndarray
    multipliers_lower: np.ndarray
    multipliers_upper: np.ndarray
    n: int
    m: int
    hessian: str = ""  # the Hessian IPOPT ended on ("cost" or "lbfgs")


def _cut(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Rows of values (one per time) from time t on: interpolated at t, then those after."""
    values = np.asarray(values, dtype=float)
    at = np.array([np.interp(t, times, col) for col in values.reshape(len(times), -1).T])
    return np.concatenate([at.reshape((1,) + values.shape[1:]), values[times > t]])


@dataclass(frozen=True)
class PhaseDuals:
    """A phase's NLP multipliers as functions of time: the shooting defects' at the node
    times (they approximate the costate, whatever the mesh); the path constraints' and the
    variable bounds' as densities per second (a point's multiplier over the spacing of its
    points, which changes with the mesh); the terminal and event constraints' and the
    duration bounds' as they are."""

    defect: np.ndarray  # (N+1, nx) at the node times; node 0 repeats node 1
    path_t: np.ndarray  # (P,) s, absolute: where the path constraints are held
    path: np.ndarray  # (P, n_path) 1/s
    state_lower: np.ndarray  # (N+1, nx) 1/s, at the node times
    state_upper: np.ndarray
    control_lower: np.ndarray  # (values, nc) 1/s, at the control's times
    control_upper: np.ndarray
    terminal: np.ndarray  # (n_terminal,)
    duration: np.ndarray  # (2,): lower and upper bound multipliers
    # (n_event,): the event constraints' (on the state just before the phase's event)
    event: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def after(self, t: float, node_t: np.ndarray, control_t: np.ndarray,
              control_from: int | None = None) -> "PhaseDuals":
        """From time t on, for a phase whose nodes and control values were at node_t and
        control_t and now begin at t. control_from: for a constant control, the interval
        holding t, whose value (and its bounds' multipliers) the rest keeps whole."""
        keep = self.path_t > t
        return PhaseDuals(_cut(node_t, self.defect, t), np.concatenate([[t], self.path_t[keep]]),
                          _cut(self.path_t, self.path, t), _cut(node_t, self.state_lower, t),
                          _cut(node_t, self.state_upper, t), *self._control_after(t, control_t, control_from),
                          self.terminal, self.duration, self.event)

    def _control_after(self, t: float, control_t: np.ndarray, control_from: int | None):
        """The control bounds' multipliers from t on: interpolated at t (a linear control's
        node values) or from the interval holding t (a constant control's)."""
        if control_from is None:
            return _cut(control_t, self.control_lower, t), _cut(control_t, self.control_upper, t)
        return self.control_lower[control_from:], self.control_upper[control_from:]

    def to_dict(self) -> dict:
        return {name: np.asarray(getattr(self, name)).tolist() for name in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict) -> "PhaseDuals":
        return cls(**{name: np.array(d.get(name, []), dtype=float) for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class PhasePlan:
    """One phase: node times t (s, absolute), node states x (N+1, nx) and the control u:
    its node values (N+1,) for a linear control, its interval values (N,) for a constant one."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    duals: PhaseDuals | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def intervals(self) -> int:
        return len(self.t) - 1

    def control(self, t: np.ndarray, kind: str) -> np.ndarray:
        """u(t) inside this phase (vectorised): linear between node values, or constant
        over each interval (an interval owns its start, the last one also its end)."""
        t = np.asarray(t, dtype=float)
        if kind == "linear":
            if self.u.ndim == 1:
                return np.interp(t, self.t, self.u)
            return np.column_stack([np.interp(t, self.t, col) for col in self.u.T])
        k = np.searchsorted(self.t, t, side="right") - 1
        return self.u[np.clip(k, 0, len(self.u) - 1)]

    def on_mesh(self, node_fractions: np.ndarray) -> bool:
        """Whether its nodes sit at these fractions of its duration (to MESH_MATCH)."""
        return len(self.t) == len(node_fractions) and np.allclose(
            (self.t - self.t[0]) / self.duration, node_fractions, rtol=0.0, atol=MESH_MATCH)

    def control_times(self, kind: str) -> np.ndarray:
        """Where the control's values sit: the nodes (linear) or the interval midpoints."""
        return self.t if kind == "linear" else 0.5 * (self.t[:-1] + self.t[1:])


@dataclass(frozen=True)
class Plan:
    """A multi-phase plan: one control has values u of shape (values,), several (values, nc)."""

    phases: tuple[PhasePlan, ...]
    control_kind: str
    point: NLPPoint | None = None
    controls: tuple[str, ...] = ()  # the controls' names, in the order of u's columns
    steps_per_interval: int = 0  # RK4 steps per interval of the NLP it solved (0: none); its rest keeps them

    def __post_init__(self):
        if self.control_kind not in CONTROL_KINDS:
            raise ValueError(f"control_kind = {self.control_kind!r}: allowed values are {', '.join(CONTROL_KINDS)}")
        if not isinstance(self.steps_per_interval, (int, np.integer)) or self.steps_per_interval < 0:
            raise ValueError(f"steps_per_interval = {self.steps_per_interval!r}: allowed values are whole numbers "
                             f">= 0 (0: not from a solve)")
        for p, ph in enumerate(self.phases):
            expected = ph.intervals + 1 if self.control_kind == "linear" else ph.intervals
            if len(ph.u) != expected:
                raise ValueError(f"phase {p}: a {self.control_kind} control over {ph.intervals} intervals has "
                                 f"{expected} values, got {len(ph.u)}")

    @property
    def event_times(self) -> tuple[float, ...]:
        """End time of every phase, s (the last is the final time)."""
        return tuple(float(ph.t[-1]) for ph in self.phases)

    @property
    def intervals(self) -> tuple[int, ...]:
        return tuple(ph.intervals for ph in self.phases)

    def phase_index(self, t: np.ndarray) -> np.ndarray:
        """The phase each time falls in (an event time belongs to the phase it ends)."""
        ends = np.array(self.event_times)
        return np.minimum(np.searchsorted(ends, np.asarray(t, dtype=float), side="left"), len(ends) - 1)

    def control(self, t) -> np.ndarray | float:
        """The control at time(s) t, s, for linear and constant control alike: shape
        t.shape for one control, (len(t), nc) for several."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((len(t),) + self.phases[0].u.shape[1:])
        which = self.phase_index(t)
        for p, ph in enumerate(self.phases):
            mask = which == p
            if mask.any():
                out[mask] = ph.control(t[mask], self.control_kind)
        return (float(out[0]) if out.ndim == 1 else out[0]) if scalar else out

    def after(self, t: float) -> "Plan":
        """The rest of the plan from time t (s): the phases not yet ended, the current one cut
        at t (its state, control and multipliers interpolated there). It has no NLP point: it
        is the start of another problem, the re-plan from t."""
        p = int(self.phase_index(t))
        if t >= self.phases[p].t[-1] and p + 1 < len(self.phases):
            p += 1  # at an event, the rest begins with the next phase
        ph = self.phases[p]
        keep = ph.t > t
        times = np.concatenate([[t], ph.t[keep]])
        interval = None if self.control_kind == "linear" else int(np.searchsorted(ph.t, t, side="right") - 1)
        u = _cut(ph.t, ph.u, t) if interval is None else ph.u[interval:]
        duals = None
        if ph.duals is not None:
            duals = ph.duals.after(t, ph.t, ph.control_times(self.control_kind), interval)
        cut = PhasePlan(times, _cut(ph.t, ph.x, t), u, duals)
        return Plan((cut, *self.phases[p + 1:]), self.control_kind, None, self.controls, self.steps_per_interval)

    def shifted(self, dt: float) -> "Plan":
        """The same plan dt seconds later (its NLP point kept: the problem is the same)."""
        def moved(ph: PhasePlan) -> PhasePlan:
            duals = None if ph.duals is None else replace(ph.duals, path_t=ph.duals.path_t + dt)
            return PhasePlan(ph.t + dt, ph.x, ph.u, duals)
        return Plan(tuple(moved(ph) for ph in self.phases), self.control_kind, self.point, self.controls,
                    self.steps_per_interval)

    def from_phase(self, p: int) -> "Plan":
        """Phases p on, as the start of the problem that remains after p events."""
        return Plan(self.phases[p:], self.control_kind, None, self.controls, self.steps_per_interval)

    def to_dict(self) -> dict:
        """What a run log stores (the /solution message)."""
        out = {
            "shape": {"intervals": list(self.intervals), "control": self.control_kind,
                      "n_states": int(self.phases[0].x.shape[1]), "steps_per_interval": self.steps_per_interval},
            "phases": [{"t": ph.t.tolist(), "x": ph.x.tolist(), "u": ph.u.tolist(), "duration": ph.duration,
                        **({"duals": ph.duals.to_dict()} if ph.duals is not None else {})}
                       for ph in self.phases],
            "event_times": list(self.event_times),
            "controls": list(self.controls),
        }
        if self.point is not None:
            point = self.point
            out.update({"z": point.z.tolist(), "lambda": point.multipliers_g.tolist(),
                        "zl": point.multipliers_lower.tolist(), "zu": point.multipliers_upper.tolist()})
            out["shape"].update({"n": point.n, "m": point.m, "hessian": point.hessian})
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Plan":
        """A plan from its dict (a log's /solution message)."""
        shape = d["shape"]
        phases = tuple(PhasePlan(np.array(p["t"], dtype=float), np.array(p["x"], dtype=float),
                                 np.array(p["u"], dtype=float),
                                 PhaseDuals.from_dict(p["duals"]) if "duals" in p else None) for p in d["phases"])
        point = None
        if "z" in d:
            point = NLPPoint(np.array(d["z"], dtype=float), np.array(d["lambda"], dtype=float),
                             np.array(d["zl"], dtype=float), np.array(d["zu"], dtype=float),
                             int(shape["n"]), int(shape["m"]), shape.get("hessian", ""))
        return cls(phases, shape["control"], point, tuple(d.get("controls", ())),
                   int(shape.get("steps_per_interval", 0)))


BOUND_DUALS = ("state_lower", "state_upper", "control_lower", "control_upper", "duration")  # >= 0, as IPOPT's z


def _ahead(earlier: np.ndarray, later: np.ndarray, ratio: float) -> np.ndarray:
    """later moved on by ratio times the step from earlier to it."""
    return later + ratio * (later - earlier)


def _same_nlp(earlier: Plan, later: Plan) -> bool:
    """Whether two plans solved NLPs of one shape: controls, meshes, multipliers."""
    first, second = earlier.point, later.point
    if first is None or second is None or (first.n, first.m) != (second.n, second.m) \
            or earlier.intervals != later.intervals \
            or (earlier.control_kind, earlier.controls) != (later.control_kind, later.controls):
        return False
    for pe, pl in zip(earlier.phases, later.phases):
        if pe.x.shape != pl.x.shape or pe.u.shape != pl.u.shape or (pe.duals is None) != (pl.duals is None) \
                or not pe.on_mesh((pl.t - pl.t[0]) / pl.duration):
            return False
        if pe.duals is not None and any(np.shape(getattr(pe.duals, f)) != np.shape(getattr(pl.duals, f))
                                        for f in PhaseDuals.__dataclass_fields__):
            return False
    return True


def secant(earlier: Plan, later: Plan, ratio: float) -> Plan | None:
    """The secant predictor of a continuation: `later` moved on by `ratio` times the step from
    `earlier` to it, in its NLP point (primal values and multipliers) and its phases, as the
    start of the problem one step on (ratio: that step over the last one; negative between
    the two). Bound multipliers stay >= 0. None unless both solved NLPs of one shape and mesh."""
    for name, plan in (("earlier", earlier), ("later", later)):
        if not isinstance(plan, Plan):
            raise TypeError(f"secant: {name} must be a Plan, got {type(plan).__name__}")
    if isinstance(ratio, bool) or not isinstance(ratio, (int, float, np.integer, np.floating)) \
            or not np.isfinite(ratio):
        raise ValueError(f"secant: ratio = {ratio!r}: must be a finite number (the next step over the last)")
    if not _same_nlp(earlier, later):
        return None
    first, second = earlier.point, later.point
    point = replace(second, z=_ahead(first.z, second.z, ratio),
                    multipliers_g=_ahead(first.multipliers_g, second.multipliers_g, ratio),
                    multipliers_lower=np.maximum(_ahead(first.multipliers_lower, second.multipliers_lower, ratio), 0.0),
                    multipliers_upper=np.maximum(_ahead(first.multipliers_upper, second.multipliers_upper, ratio), 0.0))

    def duals(de: PhaseDuals | None, dl: PhaseDuals | None) -> PhaseDuals | None:
        if dl is None:
            return None
        moved = {f: _ahead(getattr(de, f), getattr(dl, f), ratio) for f in PhaseDuals.__dataclass_fields__}
        return PhaseDuals(**{f: np.maximum(v, 0.0) if f in BOUND_DUALS else v for f, v in moved.items()})

    phases = tuple(PhasePlan(_ahead(pe.t, pl.t, ratio), _ahead(pe.x, pl.x, ratio), _ahead(pe.u, pl.u, ratio),
                             duals(pe.duals, pl.duals)) for pe, pl in zip(earlier.phases, later.phases))
    return Plan(phases, later.control_kind, point, later.controls, later.steps_per_interval)
