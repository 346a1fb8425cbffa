"""A problem statement as data: the scenario, a frozen dataclass tree read from TOML.

Every field has a type, a default and an allowed range. Fields that are FMU
parameters or state start values take their default, range and FMI name from
model/variables.toml (its `plan_range` where the model's own range is wider than a
pickup can use); the others are declared here. A file with an unknown key, a missing
field, a value out of range or a geometry that cannot be a pickup is rejected with a
ScenarioError naming the key and why."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np

from towcable.problem.capture import CAPTURE_MODELS
from towcable.model import CABLE3D_TABLE_PATH, ELASTIC_TABLE_PATH
from towcable.model.variables import Range, VariableTable
from towcable.optimizer.plan import CONTROL_KINDS
from towcable.optimizer.ocp import BACKENDS, HESSIANS
from towcable.problem.terrain import MAP_KINDS, profile

_TABLE = VariableTable(1)  # parameters and scalar states do not depend on the number of links
_ELASTIC_TABLE = VariableTable(1, ELASTIC_TABLE_PATH)
_CABLE3D_TABLE = VariableTable(1, CABLE3D_TABLE_PATH)
_TABLE_KEYS = {id(_ELASTIC_TABLE): "fmu_elastic", id(_CABLE3D_TABLE): "fmu_3d"}  # metadata keys of the other tables
AIRCRAFT_PATHS = ("fixed", "free", "orbit")
MAX_CABLE_LENGTH_M = 10_000.0  # the whole cable: beyond it, no tow aircraft carries it
WIND_TABLE_MAX = _TABLE.array_size("wind_table_x")  # points the FMU's wind table holds
MAP_POINTS_MAX = 2000  # scattered terrain heights: their spline's solve is dense
MAP_GRID_MAX = 250_000  # heights of a grid map
MAP_HEIGHT_RANGE = "[-500, 9000]"  # m, a map's heights: the Dead Sea's shore to the highest summits
MAX_NAME_LENGTH = 100  # characters of `name`: it goes into run logs' file names, which hold 255 bytes


class ScenarioError(ValueError):
    """The scenario is not valid; the message names the offending key."""


def _fmu(name: str, doc: str = "", table: VariableTable = _TABLE) -> Any:
    """A field that is the FMU variable `name` (parameter or state start value) of the
    cable model, or of its elastic or 3-D variant's own table (metadata "fmu_elastic",
    "fmu_3d")."""
    v = table[name]
    key = "fmu" if table is _TABLE else _TABLE_KEYS[id(table)]
    return field(default=v.start, metadata={key: name, "range": str(v.scenario_range), "why": v.plan_why,
                                            "unit": v.unit or "", "doc": doc or v.description})


def _opt(default: Any, range: str | None = None, doc: str = "", choices: tuple = (), why: str = "") -> Any:
    """A field of the scenario's own (not an FMU variable)."""
    return field(default=default, metadata={"range": range, "doc": doc, "choices": choices, "why": why})


@dataclass(frozen=True)
class Aircraft:
    speed: float = _fmu("vx_a", "m/s, straight and level")
    altitude: float = _fmu("h_a", "m, of the tow point")
    x0: float = _fmu("x_a", "m, initial position of the tow point")
    heading: float = _opt(0.0, "[-180, 180]", "deg, the tow point's initial track from +x toward +y (3-D)")
    path: str = _opt("fixed", doc="the flight path: fixed, straight and level at `speed` as in the paper; free, "
                     "a control within the limits below; or orbit, a steady left turn at `speed` around the one "
                     "target, the cable settled into it (3-D)", choices=AIRCRAFT_PATHS)
    orbit_radius: float = _opt(150.0, "(0, 10000]", "m, the orbit's radius (path = orbit): its bank "
                               "atan(speed^2 / (g radius)) at most bank_max")
    bank_max: float = _opt(30.0, "(0, 60]", "deg, the coordinated turn's bank angle at most (path = free)")
    bank_rate_max: float = _opt(10.0, "(0, 90]", "deg/s, the roll rate at most (path = free): the turn rate's "
                                "change is held to g times it over speed_max, a bound on the bank's rate at any speed "
                                "in the band, wings level or banked")
    speed_min: float = _opt(35.0, "(0, 150]", "m/s, the tow point's ground speed at least (path = free)")
    speed_max: float = _opt(60.0, "(0, 150]", "m/s, the tow point's ground speed at most (path = free)")
    accel_max: float = _opt(1.0, "(0, 10]", "m/s^2, |speed change| at most (path = free)")
    climb_rate_max: float = _opt(5.0, "[0, 30]", "m/s, |climb rate| at most (path = free)")
    climb_accel_max: float = _opt(1.0, "(0, 10]", "m/s^2, |climb rate's change| at most (path = free)")
    weight_speed: float = _opt(1.0, "[0, 1e6]", "cost weight of the speed change squared, beside u_reel's "
                               "(path = free)")
    weight_turn: float = _opt(1.0, "[0, 1e6]", "cost weight of the turn's centripetal acceleration (speed times "
                              "turn rate) squared (path = free)")
    weight_climb: float = _opt(1.0, "[0, 1e6]", "cost weight of the climb rate's change squared (path = free)")


@dataclass(frozen=True)
class Cable:
    n_links: int = _opt(6, "[1, 30]", "number of links (one FMU per value)",
                        why="the optimiser's cost grows with the square of the links; 30 resolve any cable shape seen")
    dims: int = _opt(2, "[2, 3]", "2: the cable in the vertical plane of the flight path, as the paper; 3: each "
                     "link also free to swing across it (the 3-D FMU)")
    link_length: float = _fmu("l", "m, links 2..n")
    l1_initial: float = _fmu("l1", "m, initial length of the reeled link 1")
    diameter: float = _fmu("d", "m")
    density: float = _fmu("rho_cable", "kg/m^3")
    CD_f: float = _fmu("CD_f", "skin-friction drag coefficient")
    CD_basic: float = _fmu("CD_basic", "cross-flow drag coefficient")
    EA: float = _fmu("EA", "N, axial stiffness of the elastic line (solve --verify-on elastic)", _ELASTIC_TABLE)
    damping_ratio: float = _fmu("damping_ratio", "axial damping of the elastic line's links", _ELASTIC_TABLE)
    tensile_strength: float = _opt(1.77e9, "(0, 1e11)", "Pa, of the line's material (rope-grade steel wire, "
                                   "EN 10264-2 grade 1770)")
    breaking_load: float = _opt(0.0, "[0, inf]", "N, the line's breaking load, which no link's tension may reach "
                                "(0: the full section's, tensile_strength * pi diameter^2 / 4)")

    @property
    def length(self) -> float:
        """Deployed length at the start, m."""
        return self.l1_initial + (self.n_links - 1) * self.link_length

    @property
    def breaking_load_N(self) -> float:
        """The breaking load in force: breaking_load, or the full section's when that is 0."""
        return self.breaking_load or self.tensile_strength * math.pi * self.diameter ** 2 / 4.0


@dataclass(frozen=True)
class Body:
    mass: float = _fmu("m_end", "kg, towed body")
    area: float = _fmu("A_end", "m^2, projected area")
    CD: float = _fmu("CD_end", "drag coefficient")


@dataclass(frozen=True)
class Environment:
    rho_air: float = _fmu("rho_air", "kg/m^3")
    g: float = _fmu("g", "m/s^2")


@dataclass(frozen=True)
class Terrain:
    kind: str = _opt("none", doc="the ground: flat, the paper's hill, a table along the track, or a height map "
                     "(a grid, or scattered points)", choices=("none", "hill", "table", *MAP_KINDS))
    height: float = _opt(0.0, "[0, 2000]", "m, hill height h_t (eq 67)", why="hills below the tow altitude")
    x0: float = _opt(500.0, doc="m, hill start")
    x1: float = _opt(900.0, doc="m, hill end")
    points: tuple = _opt((), doc="table: [[x, height], ...] in m, x increasing; scattered: [[x, y, height], ...] "
                         f"in m, at least 3 not on one line, up to {MAP_POINTS_MAX}, heights in {MAP_HEIGHT_RANGE}")
    grid_x: tuple = _opt((), doc="m, the grid map's x, increasing, at least 2")
    grid_y: tuple = _opt((), doc="m, the grid map's y, increasing, at least 2")
    grid_height: tuple = _opt((), doc=f"m, the grid map's heights, one row per grid_y of one height per grid_x, "
                              f"each in {MAP_HEIGHT_RANGE}, up to {MAP_GRID_MAX} in all")
    clearance: float = _opt(1.0, "[0, 100]", "m, safety margin y_tol of the tip above the terrain")

    def height_at(self, x: float, y: float = 0.0) -> float:
        """Ground height at (x, y), m."""
        return float(profile(self, x, y))


@dataclass(frozen=True)
class Wind:
    speed: float = _fmu("wind_speed", "m/s, constant wind along +x (negative: head wind)")
    pulse_amplitude: float = _fmu("wind_pulse_A", "m/s, half-sine pulse (eqs 68-69)")
    pulse_x0: float = _fmu("wind_pulse_x0", "m, pulse start")
    pulse_x1: float = _fmu("wind_pulse_x1", "m, pulse end")
    points: tuple = _opt((), doc=f"[[x, wind], ...] in m and m/s, x increasing, up to {WIND_TABLE_MAX}; in 3-D "
                         "[[x, along, across, vertical], ...] too (m/s along +x, +y and up)")
    cross_speed: float = _fmu("wind_cross", "m/s, constant wind along +y, across the track (3-D)", _CABLE3D_TABLE)
    vertical_speed: float = _fmu("wind_vertical", "m/s, constant vertical wind, up (3-D)", _CABLE3D_TABLE)


@dataclass(frozen=True)
class Solver:
    intervals_per_phase: int = _opt(20, "[1, 1000]", "shooting intervals per phase to start from")
    mesh_tolerance: float = _opt(1e-3, "[0, 1)", "relative error of J the control mesh must meet, estimated by a "
                                 "re-solve on the mesh halved; refined where the control needs it (0: the "
                                 "starting mesh alone, no estimate)")
    max_intervals_per_phase: int = _opt(160, "[1, 10000]", "the refinement's largest mesh, the estimate's "
                                        "halved one included")
    control: str = _opt("linear", choices=CONTROL_KINDS)
    tolerance: float = _opt(1e-7, "(0, 1)", "IPOPT tolerance")
    max_iterations: int = _opt(300, "[1, 10000]", "IPOPT iterations in all, over every refinement pass")
    max_wall_s: float = _opt(600.0, "(0, 86400]", "s, wall time of the whole solve; it stops as failed beyond")
    steps_per_interval: int = _opt(0, "[0, 10000]", "RK4 steps per interval (0: chosen by accuracy)")
    integration_tolerance: float = _opt(1e-3, "(0, 1)", "m, largest tip-position error of the shooting "
                                        "integrator (step-doubling estimate); steps are doubled until met")
    l1_min: float = _opt(1.0, "(0, inf)", "m, lower bound of l1")
    l1_dot_max: float = _opt(math.inf, "(0, inf]", "m/s, bound on |reel rate|")
    u_reel_max: float = _opt(math.inf, "(0, inf]", "m/s^2, bound on |reel acceleration|")
    tension_min: float = _opt(100.0, "[-inf, inf)", "N, lower bound on every link's tension along the plan: a "
                              "cable carries no compression, and a rigid link that pushes is outside the model's "
                              "validity, so a margin above 0 keeps the line taut")
    tension_max: float = _opt(math.inf, "(0, inf]", "N, upper bound on every link's tension along the plan")
    phase_duration_min: float = _opt(1.0, "(0, inf)", "s")
    phase_duration_max: float = _opt(120.0, "(0, inf)", "s")
    hessian: str = _opt("auto", doc="the Hessian IPOPT works with: the cost's exact one (constraint curvature "
                        "left out), IPOPT's limited-memory BFGS, or auto: the cost's, handing over to L-BFGS "
                        "where it fails or converges slowly", choices=("auto", *HESSIANS))
    lbfgs_history: int = _opt(6, "[1, 100]", "pairs kept by IPOPT's limited-memory Hessian (hessian = lbfgs)")
    workers: int = _opt(0, "[0, 64]", "workers integrating shooting intervals: threads for the compiled backend, "
                        "processes for the Python one (0: where they pay: 2 threads from 10 links on, 6 in 3-D, else 1; one "
                        "process per core up to 4)")
    backend: str = _opt("compiled", doc="where the RK4 stages run: the compiled kernel or Python",
                        choices=BACKENDS)


@dataclass(frozen=True)
class Pickup:
    x: float = _opt(None, doc="m, target position")
    y: float = _opt(0.0, doc="m, target position across the track (3-D)")
    h: float = _opt(2.0, doc="m, target altitude")
    payload_mass: float = _opt(0.0, "[0, 10000]", "kg, added to the tip at the pickup")
    capture: str = _opt("paper", doc="how the payload joins the tip: as in the paper (the states continuous, the "
                        "payload taken to the tip's speed for free) or impulsive (momentum conserved, the link rates "
                        "jump, the cable carries the impulse)", choices=CAPTURE_MODELS)
    max_capture_speed: float = _opt(math.inf, "(0, inf]", "m/s, the tip's ground speed just before the capture at "
                                    "most (a softer snatch)")
    max_impulse: float = _opt(math.inf, "(0, inf]", "N s, every link's tension impulse in an impulsive capture at "
                              "most (either sign)")
    max_sink_rate: float = _opt(math.inf, "(0, inf]", "m/s, the tip's descent rate just before the capture at most "
                                "(a tip that meets its target sinking sinks on with the payload, toward the ground)")
    reel_rate_at_capture: str = _opt("zero", doc="the reel rate at the capture: zero, as in the paper, or free, so "
                                     "that the winch may pay out to soften the snatch", choices=("zero", "free"))


SECTIONS = {"aircraft": Aircraft, "cable": Cable, "body": Body, "environment": Environment, "terrain": Terrain,
            "wind": Wind, "solver": Solver}


@dataclass(frozen=True)
class Scenario:
    """A whole problem: the system, its environment, the targets and the solver options."""

    name: str = "scenario"
    description: str = ""
    aircraft: Aircraft = field(default_factory=Aircraft)
    cable: Cable = field(default_factory=Cable)
    body: Body = field(default_factory=Body)
    environment: Environment = field(default_factory=Environment)
    terrain: Terrain = field(default_factory=Terrain)
    wind: Wind = field(default_factory=Wind)
    solver: Solver = field(default_factory=Solver)
    pickup: tuple[Pickup, ...] = ()

    def to_dict(self) -> dict:
        """The scenario as TOML-shaped tables (what logs store)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in SECTIONS:
            out[section] = _plain(dataclasses.asdict(getattr(self, section)))
        out["pickup"] = [dataclasses.asdict(p) for p in self.pickup]
        return out

    @classmethod
    def from_dict(cls, raw: dict) -> "Scenario":
        """Checks TOML-shaped tables and fills in every default."""
        return _resolve(raw)

    def replace(self, overrides: dict[str, Any]) -> "Scenario":
        """A copy with dotted keys ("terrain.height", "pickup.0.x") set, checked again."""
        return _resolve(_apply(self.to_dict(), overrides))

    def fmu_parameters(self) -> dict[str, float]:
        """FMU parameter values (the tip mass is the body's, before any pickup)."""
        values: dict[str, float] = {}
        for section in SECTIONS:
            for f in dataclasses.fields(SECTIONS[section]):
                name = f.metadata.get("fmu")
                if name and _TABLE[name].kind == "parameter":
                    values[name] = getattr(getattr(self, section), f.name)
        return {**values, **self.wind_table(dims=2)}

    def wind_table(self, dims: int | None = None) -> dict[str, float]:
        """The FMU's tunable wind table of wind.points for the model of `dims` (None: the
        scenario's; in 3-D the cross-track and vertical columns 0): what a phase sets, so
        that a re-plan's table replaces the last one's."""
        return wind_table_parameters(self.wind.points, dims or self.cable.dims)

    def elastic_parameters(self) -> dict[str, float]:
        """Parameter values of the elastic cable FMU of the scenario's dimensions: the rigid
        cable's (model_parameters) and its own."""
        values = self.model_parameters()
        for section in SECTIONS:
            for f in dataclasses.fields(SECTIONS[section]):
                if "fmu_elastic" in f.metadata:
                    values[f.metadata["fmu_elastic"]] = getattr(getattr(self, section), f.name)
        return values

    def model_parameters(self) -> dict[str, float]:
        """Parameter values of the cable FMU of the scenario's dimensions: the planar one's,
        and in 3-D its own too (the wind across the track and vertical; their table columns 0)."""
        values = self.fmu_parameters()
        if self.cable.dims == 3:
            values.update({**self._fields_of("fmu_3d"), **self.wind_table()})
        return values

    def model_start(self) -> dict[str, float]:
        """Start values of the states of the cable FMU of the scenario's dimensions (the
        angles come from the equilibrium); in 3-D the tow point's flight path: its ground
        speed, its track (aircraft.heading) and a climb rate of 0; in an orbit, due south of
        the target on the orbit (its left turn then circles the target)."""
        if self.cable.dims == 2:
            return self.fmu_start()
        a = self.aircraft
        x, y = (self.pickup[0].x, self.pickup[0].y - a.orbit_radius) if a.path == "orbit" else (a.x0, 0.0)
        return {"x_a": x, "y_a": y, "h_a": a.altitude, "V_a": a.speed, "psi_a": math.radians(a.heading),
                "vh_a": 0.0, "l1": self.cable.l1_initial, "l1_dot": 0.0}

    def _fields_of(self, key: str) -> dict[str, float]:
        """The FMU values of the fields whose metadata `key` names their variable."""
        return {f.metadata[key]: getattr(getattr(self, section), f.name) for section in SECTIONS
                for f in dataclasses.fields(SECTIONS[section]) if key in f.metadata}

    def fmu_start(self) -> dict[str, float]:
        """Start values of the FMU's states (the angles come from the equilibrium)."""
        values = {"vh_a": 0.0, "l1_dot": 0.0}
        for section in SECTIONS:
            for f in dataclasses.fields(SECTIONS[section]):
                name = f.metadata.get("fmu")
                if name and _TABLE[name].kind == "state":
                    values[name] = getattr(getattr(self, section), f.name)
        return values


def _plain(d: dict) -> dict:
    return {k: _listed(v) for k, v in d.items()}


def _listed(value: Any) -> Any:
    """Tuples, nested or not, as lists (TOML's arrays)."""
    return [_listed(v) for v in value] if isinstance(value, tuple) else value


# ---------------------------------------------------------------- checking


def _in_range(value: float, text: str) -> bool:
    """Range membership; an infinite value is allowed only at a closed infinite end ("inf]")."""
    r = Range.parse(text)
    if math.isinf(value):
        return (value == r.upper and not r.upper_open) or (value == r.lower and not r.lower_open)
    return r.contains(value)


def _unbounded(f: dataclasses.Field) -> float | None:
    """The infinite value a field allows (a bound left open), if any: JSON, and so a run
    log, writes it as null."""
    r = Range.parse(f.metadata.get("range"))
    return r.upper if r.upper == math.inf and not r.upper_open else (
        r.lower if r.lower == -math.inf and not r.lower_open else None)


def shown(value: Any) -> str:
    """A value as a message shows it: a number plainly (3000.0, where numpy's own repr says
    np.float64(3000.0)), anything else as Python writes it."""
    if isinstance(value, bool) or not isinstance(value, Real):
        return repr(value)
    return str(int(value)) if isinstance(value, Integral) else repr(float(value))


def _check(path: str, value: Any, f: dataclasses.Field) -> Any:
    kind = {"float": float, "int": int, "str": str, "tuple": list}[str(f.type).split("[")[0]]
    if value is None and f.metadata.get("range") and _unbounded(f) is not None:
        value = _unbounded(f)
    if kind in (int, float) and not isinstance(value, bool) and isinstance(value, Integral if kind is int else Real):
        value = kind(value)  # an int as a float, a numpy number as Python's own
    if isinstance(value, bool) or not isinstance(value, kind):
        raise ScenarioError(f"{path}: expected {'a list' if kind is list else kind.__name__}, got {shown(value)}")
    if isinstance(value, (int, float)):
        if not math.isfinite(value) and not (f.metadata.get("range") and math.isinf(value)):
            raise ScenarioError(f"{path} = {shown(value)}: must be a finite number")
        allowed = f.metadata.get("range") or "(-inf, inf)"
        if not _in_range(value, allowed):
            why = f.metadata.get("why")
            raise ScenarioError(f"{path} = {shown(value)} is out of range: allowed {allowed}"
                                + (f" ({why})" if why else ""))
    if f.metadata.get("choices") and value not in f.metadata["choices"]:
        raise ScenarioError(f"{path} = {value!r}: allowed values are {', '.join(f.metadata['choices'])}")
    return value


def check_key(key: str, value: Any, name: str) -> Any:
    """`value` checked as the section key `key` ("cable.n_links") is, by its type and range,
    the message naming `name` (the command-line option that stands for the key): one range
    for both."""
    section, _, field_name = key.partition(".")
    return _check(name, value, {f.name: f for f in dataclasses.fields(SECTIONS[section])}[field_name])


def wind_table_parameters(points: tuple, dims: int = 2) -> dict[str, float]:
    """The FMU's wind table parameters of points ((x m, along +x m/s[, across +y, up]), ...;
    in 3-D the cross-track and vertical columns of rows of two 0)."""
    values: dict[str, float] = {"wind_table_n": len(points)}
    for i, (x, v, *rest) in enumerate(points):
        values[f"wind_table_x[{i + 1}]"] = x
        values[f"wind_table_v[{i + 1}]"] = v
        if dims == 3:
            cross, vertical = rest or (0.0, 0.0)
            values[f"wind_table_cross[{i + 1}]"], values[f"wind_table_vertical[{i + 1}]"] = cross, vertical
    return values


def _points(path: str, points: list, limit: int, widths: tuple[int, ...] = (2,)) -> tuple:
    """Table rows [x, value, ...] of finite numbers, x strictly increasing, each row of one
    of the widths and all of the first row's."""
    if len(points) > limit:
        raise ScenarioError(f"{path}: at most {limit} points allowed, got {len(points)}")
    shape = "a pair [x, value]" if widths == (2,) else "[x, along] or (3-D) [x, along, across, vertical]"
    out: list[tuple[float, ...]] = []
    for i, p in enumerate(points):
        if not (isinstance(p, (list, tuple)) and len(p) in widths and (not out or len(p) == len(out[0]))
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p)):
            raise ScenarioError(f"{path}[{i}]: expected {shape} of finite numbers, as every row, got {p!r}")
        if out and not p[0] > out[-1][0]:
            raise ScenarioError(f"{path}[{i}]: x must be strictly increasing")
        out.append(tuple(float(v) for v in p))
    return tuple(out)


def _section(path: str, given: Any, cls: type) -> Any:
    if not isinstance(given, dict):
        raise ScenarioError(f"{path}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(given) - set(fields))
    if unknown:
        raise ScenarioError(f"{path}.{unknown[0]}: unknown key (known: {', '.join(fields)})")
    values = {}
    for key, f in fields.items():
        if key in given:
            values[key] = _check(f"{path}.{key}", given[key], f)
        elif f.default is None:
            raise ScenarioError(f"{path}.{key}: missing (required)")
    if cls is Terrain:
        values.update(_terrain_tables(path, values))
    elif "points" in values:
        values["points"] = _points(f"{path}.points", values["points"], WIND_TABLE_MAX, (2, 4))
    return cls(**values)


def _numbers(path: str, row: Any, width: int | None = None) -> tuple[float, ...]:
    """A list of finite numbers (of `width` of them, if given)."""
    if not (isinstance(row, (list, tuple)) and (width is None or len(row) == width)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in row)):
        raise ScenarioError(f"{path}: expected {'a list' if width is None else f'a list of {width}'} of finite "
                            f"numbers, got {shown(row) if not isinstance(row, list) else row!r}")
    return tuple(float(v) for v in row)


def _terrain_tables(path: str, values: dict) -> dict:
    """The terrain's points and grid, each checked as its kind reads it."""
    out = {}
    if "points" in values:
        out["points"] = (_scattered_points(f"{path}.points", values["points"]) if values.get("kind") == "scattered"
                         else _points(f"{path}.points", values["points"], 10_000))
    for axis in ("grid_x", "grid_y"):
        if axis in values:
            out[axis] = _numbers(f"{path}.{axis}", values[axis])
            if any(not b > a for a, b in zip(out[axis], out[axis][1:])):
                raise ScenarioError(f"{path}.{axis}: must be strictly increasing")
    if "grid_height" in values:
        out["grid_height"] = tuple(_numbers(f"{path}.grid_height[{j}]", row) for j, row in
                                   enumerate(values["grid_height"]))
        _heights_in_range(f"{path}.grid_height", [h for row in out["grid_height"] for h in row])
    return out


def _scattered_points(path: str, points: list) -> tuple:
    """Scattered heights [x, y, height]: finite, at most MAP_POINTS_MAX, no two at one place."""
    if len(points) > MAP_POINTS_MAX:
        raise ScenarioError(f"{path}: at most {MAP_POINTS_MAX} points allowed, got {len(points)}")
    out = tuple(_numbers(f"{path}[{i}]", p, 3) for i, p in enumerate(points))
    if len({p[:2] for p in out}) < len(out):
        raise ScenarioError(f"{path}: two points share one (x, y)")
    _heights_in_range(path, [p[2] for p in out])
    return out


def _heights_in_range(path: str, heights: list[float]) -> None:
    r = Range.parse(MAP_HEIGHT_RANGE)
    bad = [h for h in heights if not r.contains(h)]
    if bad:
        raise ScenarioError(f"{path}: height {shown(bad[0])} m is out of range: allowed {MAP_HEIGHT_RANGE} m")


def _text(key: str, value: Any) -> str:
    """A top-level text (name, description), which must be a string."""
    if not isinstance(value, str):
        raise ScenarioError(f"{key}: expected a string, got {shown(value)}")
    return value


def _name(value: Any) -> str:
    """The scenario's name, at most MAX_NAME_LENGTH characters: it names the run logs' files."""
    name = _text("name", value)
    if len(name) > MAX_NAME_LENGTH:
        raise ScenarioError(f"name: {len(name)} characters, allowed at most {MAX_NAME_LENGTH} (it names the run "
                            "logs' files)")
    return name


def _resolve(raw: dict) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError("the scenario must be a table")
    unknown = sorted(set(raw) - set(SECTIONS) - {"pickup", "name", "description"})
    if unknown:
        raise ScenarioError(f"{unknown[0]}: unknown section (known: {', '.join([*SECTIONS, 'pickup'])})")
    sections = {name: _section(name, raw.get(name, {}), cls) for name, cls in SECTIONS.items()}
    pickups = raw.get("pickup")
    if not isinstance(pickups, list) or not pickups:
        raise ScenarioError("pickup: at least one [[pickup]] is required")
    s = Scenario(name=_name(raw.get("name", "scenario")),
                 description=_text("description", raw.get("description", "")),
                 pickup=tuple(_section(f"pickup.{i}", p, Pickup) for i, p in enumerate(pickups)), **sections)
    _check_consistency(s)
    _check_geometry(s)
    return s


def _check_consistency(scenario: Scenario) -> None:
    t, w, sv = scenario.terrain, scenario.wind, scenario.solver
    if t.kind == "hill" and not t.x1 > t.x0:
        raise ScenarioError("terrain.x1: must be greater than terrain.x0")
    if t.kind == "table" and len(t.points) < 2:
        raise ScenarioError("terrain.points: a table terrain needs at least 2 points")
    if t.kind == "grid":
        _check_grid(t)
    if t.kind == "scattered":
        _check_scattered(t)
    if w.pulse_amplitude != 0.0 and not w.pulse_x1 > w.pulse_x0:
        raise ScenarioError("wind.pulse_x1: must be greater than wind.pulse_x0")
    if any(abs(v) > 40.0 for row in w.points for v in row[1:]):
        raise ScenarioError("wind.points: wind values must be in [-40, 40] m/s, as wind.speed")
    if not sv.phase_duration_max > sv.phase_duration_min:
        raise ScenarioError("solver.phase_duration_max: must be greater than solver.phase_duration_min")
    if sv.mesh_tolerance > 0.0 and sv.max_intervals_per_phase < 2 * sv.intervals_per_phase:
        raise ScenarioError(f"solver.max_intervals_per_phase = {sv.max_intervals_per_phase}: with a mesh tolerance it "
                            f"must be at least twice solver.intervals_per_phase ({2 * sv.intervals_per_phase}), "
                            "the first halving that estimates the error")
    _check_dims(scenario)
    for i, p in enumerate(scenario.pickup):
        if math.isfinite(p.max_impulse) and p.capture != "impulsive":
            raise ScenarioError(f"pickup.{i}.max_impulse: needs pickup.{i}.capture = impulsive (the paper's capture "
                                "carries no impulse through the cable)")
    if not sv.tension_max > sv.tension_min:
        raise ScenarioError("solver.tension_max: must be greater than solver.tension_min")
    if scenario.cable.l1_initial < sv.l1_min:
        raise ScenarioError("cable.l1_initial: must be at least solver.l1_min")
    if scenario.cable.length > MAX_CABLE_LENGTH_M:
        raise ScenarioError(f"cable.l1_initial: the whole cable (l1_initial + (n_links - 1) link_length = "
                            f"{scenario.cable.length:g} m) must be at most {MAX_CABLE_LENGTH_M:g} m")


def _check_grid(t: Terrain) -> None:
    """A grid map has 2 or more points on each axis and a height at every node."""
    for axis in ("grid_x", "grid_y"):
        if len(getattr(t, axis)) < 2:
            raise ScenarioError(f"terrain.{axis}: a grid terrain needs at least 2 values, got {len(getattr(t, axis))}")
    if len(t.grid_x) * len(t.grid_y) > MAP_GRID_MAX:
        raise ScenarioError(f"terrain.grid_height: at most {MAP_GRID_MAX} heights allowed, got "
                            f"{len(t.grid_x) * len(t.grid_y)}")
    if len(t.grid_height) != len(t.grid_y) or any(len(row) != len(t.grid_x) for row in t.grid_height):
        raise ScenarioError(f"terrain.grid_height: expected {len(t.grid_y)} rows (one per grid_y) of "
                            f"{len(t.grid_x)} heights (one per grid_x)")


def _check_scattered(t: Terrain) -> None:
    """Scattered heights span an area: 3 or more, not all on one line."""
    if len(t.points) < 3:
        raise ScenarioError(f"terrain.points: a scattered terrain needs at least 3 points [x, y, height], got "
                            f"{len(t.points)}")
    xy = np.array(t.points)[:, :2]
    if np.linalg.matrix_rank(xy - xy.mean(axis=0), tol=1e-9 * max(1.0, float(np.ptp(xy)))) < 2:
        raise ScenarioError("terrain.points: the scattered points lie on one line; they must span an area")


def _check_dims(scenario: Scenario) -> None:
    """The keys of the third dimension need cable.dims = 3; a free flight path needs its
    speed band to hold the aircraft's speed."""
    a, w = scenario.aircraft, scenario.wind
    if scenario.cable.dims == 2:
        given = [("aircraft.heading", a.heading, 0.0), ("aircraft.path", a.path, "fixed"),
                 ("wind.cross_speed", w.cross_speed, 0.0), ("wind.vertical_speed", w.vertical_speed, 0.0),
                 *((f"pickup.{i}.y", p.y, 0.0) for i, p in enumerate(scenario.pickup)),
                 ("wind.points", "[x, along, across, vertical] rows" if w.points and len(w.points[0]) == 4 else
                  "[x, along] rows", "[x, along] rows")]
        for key, value, planar in given:
            if value != planar:
                raise ScenarioError(f"{key} = {shown(value)}: needs cable.dims = 3 (the planar model keeps it at "
                                    f"{shown(planar)})")
    if a.path == "orbit":
        _check_orbit(scenario)
    if a.path == "free" and scenario.solver.control != "linear":
        raise ScenarioError(f"solver.control = {scenario.solver.control}: with aircraft.path = free it must be linear "
                            "(the turn rate's rate is bounded, aircraft.bank_rate_max)")
    if a.path == "free" and not a.speed_min <= a.speed <= a.speed_max:
        raise ScenarioError(f"aircraft.speed = {a.speed:g} m/s: with aircraft.path = free it must lie in "
                            f"[aircraft.speed_min, aircraft.speed_max] = [{a.speed_min:g}, {a.speed_max:g}] m/s")


def orbit_bank_deg(scenario: Scenario) -> float:
    """The coordinated turn's bank angle of the scenario's orbit, deg."""
    a = scenario.aircraft
    return math.degrees(math.atan(a.speed ** 2 / (scenario.environment.g * a.orbit_radius)))


def _check_orbit(scenario: Scenario) -> None:
    """An orbit circles one target in still air, within the bank limit, from its start."""
    a, w = scenario.aircraft, scenario.wind
    if len(scenario.pickup) != 1:
        raise ScenarioError(f"pickup: aircraft.path = orbit circles one target, got {len(scenario.pickup)}")
    bank = orbit_bank_deg(scenario)
    if bank > a.bank_max:
        raise ScenarioError(f"aircraft.orbit_radius = {a.orbit_radius:g} m: at aircraft.speed = {a.speed:g} m/s the "
                            f"orbit banks {bank:.1f} deg, above aircraft.bank_max = {a.bank_max:g} deg (at least "
                            f"{a.speed ** 2 / (scenario.environment.g * math.tan(math.radians(a.bank_max))):.1f} m)")
    windy = [(k, v) for k, v in (("wind.speed", w.speed), ("wind.pulse_amplitude", w.pulse_amplitude),
                                 ("wind.cross_speed", w.cross_speed), ("wind.vertical_speed", w.vertical_speed))
             if v != 0.0] + ([("wind.points", "a table")] if w.points else [])
    if windy:
        raise ScenarioError(f"{windy[0][0]} = {shown(windy[0][1])}: aircraft.path = orbit needs still air (in a wind "
                            "the cable settles into no steady orbit)")
    for key, value, default in (("aircraft.heading", a.heading, 0.0), ("aircraft.x0", a.x0, Aircraft.x0)):
        if value != default:
            raise ScenarioError(f"{key} = {shown(value)}: with aircraft.path = orbit the aircraft starts on its "
                                "orbit, heading +x due south of the target")


def _check_geometry(scenario: Scenario) -> None:
    """Targets that no reel plan can reach are rejected before any solve."""
    reach = scenario.aircraft.altitude - scenario.cable.length
    for i, p in enumerate(scenario.pickup):
        ground = scenario.terrain.height_at(p.x, p.y)
        if p.h < ground + scenario.terrain.clearance:
            raise ScenarioError(f"pickup.{i}.h = {p.h:g} m: the target is below the ground or inside the terrain "
                                f"(ground {ground:g} m at x = {p.x:g} m, y = {p.y:g} m, plus terrain.clearance = "
                                f"{scenario.terrain.clearance:g} m)")
        if p.h >= scenario.aircraft.altitude:
            raise ScenarioError(f"pickup.{i}.h = {p.h:g} m: the target must be below the aircraft "
                                f"(aircraft.altitude = {scenario.aircraft.altitude:g} m)")
        if p.h < reach:
            raise ScenarioError(f"pickup.{i}.h = {p.h:g} m: the cable ({scenario.cable.length:g} m) cannot reach below "
                                f"{reach:g} m from aircraft.altitude = {scenario.aircraft.altitude:g} m")
        if i > 0 and not p.x > scenario.pickup[i - 1].x:
            raise ScenarioError(f"pickup.{i}.x = {p.x:g} m: targets must be in flight order (x increasing; "
                                f"pickup.{i - 1}.x = {scenario.pickup[i - 1].x:g} m)")
    first = scenario.pickup[0]
    if scenario.aircraft.path != "orbit" and first.x <= scenario.aircraft.x0 - scenario.cable.length:
        raise ScenarioError(f"pickup.0.x = {first.x:g} m: the target is behind the tip's starting position (the tip "
                            f"starts within {scenario.cable.length:g} m behind aircraft.x0 = "
                            f"{scenario.aircraft.x0:g} m, and only moves forward)")


# ---------------------------------------------------------------- reading


def paper_path() -> Path:
    """The paper's two-pickup case (Table 1), shipped with the package."""
    return Path(str(resources.files("towcable") / "scenarios" / "paper.toml"))


def _scenario_path(name_or_path: str | Path | None) -> Path:
    if name_or_path is None:
        return paper_path()
    packaged = Path(str(resources.files("towcable") / "scenarios" / f"{name_or_path}.toml"))
    if isinstance(name_or_path, str) and "/" not in name_or_path and packaged.is_file():
        return packaged
    return Path(name_or_path)


def _apply(raw: dict, overrides: dict[str, Any] | None) -> dict:
    """Dotted keys ("terrain.height", "pickup.1.x"; "pickup.capture": every pickup's) set in
    TOML-shaped tables."""
    raw = {k: (dict(v) if isinstance(v, dict) else [dict(p) if isinstance(p, dict) else p for p in v]
               if k == "pickup" and isinstance(v, list) else v) for k, v in raw.items()}
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if len(parts) == 3 and parts[0] == "pickup" and parts[1].isdecimal():
            pickups = raw.get("pickup") or []
            if int(parts[1]) >= len(pickups) or not isinstance(pickups[int(parts[1])], dict):
                raise ScenarioError(f"{key}: there is no pickup {parts[1]} (the scenario has {len(pickups)})")
            pickups[int(parts[1])][parts[2]] = value
            continue
        if len(parts) == 2 and parts[0] == "pickup":
            for pickup in raw.get("pickup") or []:
                if isinstance(pickup, dict):
                    pickup[parts[1]] = value
            continue
        if len(parts) != 2 or parts[0] not in SECTIONS:
            raise ScenarioError(f"{key}: unknown key (expected section.key, pickup.<i>.key or pickup.key, "
                                f"sections: {', '.join(SECTIONS)})")
        section = raw.setdefault(parts[0], {})
        if not isinstance(section, dict):
            raise ScenarioError(f"{parts[0]}: expected a table")
        section[parts[1]] = value
    return raw


def read_raw(name_or_path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict:
    """The scenario as given: the file's tables with `overrides` applied, not yet checked."""
    path = _scenario_path(name_or_path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"no scenario file at {path} (give a path or a packaged name such as 'paper')") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path} is a folder, not a scenario file") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot be read ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not a text file in UTF-8 (byte 0x{e.object[e.start]:02x} at position "
                            f"{e.start}), so not a scenario") from None
    except RecursionError:
        raise ScenarioError(f"{path}: arrays or tables nested too deeply to read") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    return _apply(raw, overrides)


def load_scenario(name_or_path: str | Path = "paper", overrides: dict[str, Any] | None = None) -> Scenario:
    """Reads and checks a scenario: a packaged name ("paper") or a TOML file, with
    `overrides` as dotted keys, e.g. {"terrain.height": 40}."""
    return _resolve(read_raw(name_or_path, overrides))


def reference_table() -> str:
    """Every scenario key with its default, allowed values, meaning and the reason for its
    range, as the Markdown table docs/scenarios.md shows."""
    rows = ["| key | default | allowed | meaning | why this range |", "|---|---|---|---|---|"]
    for section, cls in [*SECTIONS.items(), ("pickup", Pickup)]:
        for f in dataclasses.fields(cls):
            default = "required" if f.default is None else "[]" if f.default == () else repr(f.default)
            allowed = f.metadata.get("range") or " / ".join(f.metadata.get("choices") or ())
            rows.append(f"| `{section}.{f.name}` | {default} | {allowed} | {f.metadata.get('doc', '')} | "
                        f"{f.metadata.get('why', '')} |")
    return "\n".join(rows) + "\n"
