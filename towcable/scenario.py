"""A problem statement as data: the scenario TOML file, checked and resolved.

Every field has a type, a default (or is required) and an allowed range; a file
with an unknown key, a missing field or a value out of range is rejected with a
ScenarioError naming the key."""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from towcable.model.variables import Range

REQUIRED = object()


class ScenarioError(ValueError):
    """The scenario is not valid; the message names the offending key."""


@dataclass(frozen=True)
class Field:
    kind: type | tuple
    default: Any = REQUIRED
    range: str | None = None
    choices: tuple | None = None
    doc: str = ""


# Section -> field -> specification. Units are SI.
SPEC: dict[str, dict[str, Field]] = {
    "aircraft": {
        "speed": Field(float, 45.0, "(0, inf)", doc="m/s, straight and level"),
        "altitude": Field(float, 550.0, "(0, inf)", doc="m, of the tow point"),
        "x0": Field(float, 0.0, doc="m, initial position of the tow point"),
    },
    "cable": {
        "n_links": Field(int, 6, "[1, 30]", doc="number of links (one FMU per value)"),
        "link_length": Field(float, 100.0, "(0, inf)", doc="m, links 2..n"),
        "l1_initial": Field(float, 100.0, "(0, inf)", doc="m, initial length of the reeled link 1"),
        "diameter": Field(float, 0.002, "(0, inf)", doc="m"),
        "density": Field(float, 7850.0, "(0, inf)", doc="kg/m^3"),
        "CD_f": Field(float, 0.022, "[0, inf)", doc="skin-friction drag coefficient"),
        "CD_basic": Field(float, 1.1, "[0, inf)", doc="cross-flow drag coefficient"),
    },
    "body": {
        "mass": Field(float, 100.0, "(0, inf)", doc="kg, towed body"),
        "area": Field(float, 0.5, "[0, inf)", doc="m^2, projected area"),
        "CD": Field(float, 0.5, "[0, inf)", doc="drag coefficient"),
    },
    "environment": {
        "rho_air": Field(float, 1.225, "[0, inf)", doc="kg/m^3"),
        "g": Field(float, 9.81, "[0, inf)", doc="m/s^2"),
    },
    "terrain": {
        "kind": Field(str, "none", choices=("none", "hill", "table")),
        "height": Field(float, 0.0, "[0, inf)", doc="m, hill height h_t (eq 67)"),
        "x0": Field(float, 500.0, doc="m, hill start"),
        "x1": Field(float, 900.0, doc="m, hill end"),
        "points": Field(list, [], doc="[[x, height], ...] in m, x increasing"),
        "clearance": Field(float, 1.0, "[0, inf)", doc="m, safety margin y_tol of the tip above the terrain"),
    },
    "wind": {
        "speed": Field(float, 0.0, doc="m/s, constant wind along +x (negative: head wind)"),
        "pulse_amplitude": Field(float, 0.0, doc="m/s, half-sine pulse (eqs 68-69)"),
        "pulse_x0": Field(float, 0.0, doc="m, pulse start"),
        "pulse_x1": Field(float, 1.0, doc="m, pulse end"),
        "points": Field(list, [], doc="[[x, wind], ...] in m and m/s, x increasing, up to 64"),
    },
    "solver": {
        "intervals_per_phase": Field(int, 20, "[1, 1000]"),
        "control": Field(str, "linear", choices=("linear", "constant")),
        "tolerance": Field(float, 1e-7, "(0, 1)", doc="IPOPT tolerance"),
        "max_iterations": Field(int, 300, "[1, 100000]"),
        "steps_per_interval": Field(int, 0, "[0, 10000]", doc="RK4 steps per interval (0: chosen by accuracy)"),
        "integration_tolerance": Field(float, 1e-3, "(0, 1)",
                                       doc="m, largest tip-position error of the shooting integrator "
                                           "(step-doubling estimate); steps are doubled until met"),
        "l1_min": Field(float, 1.0, "(0, inf)", doc="m, lower bound of l1"),
        "l1_dot_max": Field(float, math.inf, "(0, inf]", doc="m/s, bound on |reel rate|"),
        "u_reel_max": Field(float, math.inf, "(0, inf]", doc="m/s^2, bound on |reel acceleration|"),
        "tension_min": Field(float, -math.inf, "[-inf, inf)", doc="N, lower bound on the tow-point tension"),
        "phase_duration_min": Field(float, 1.0, "(0, inf)", doc="s"),
        "phase_duration_max": Field(float, 120.0, "(0, inf)", doc="s"),
        "path_points_per_interval": Field(int, 4, "[1, 100]", doc="terrain checks inside each interval"),
        "lbfgs_history": Field(int, 6, "[1, 100]", doc="pairs kept by IPOPT's limited-memory Hessian"),
        "workers": Field(int, 0, "[0, 64]", doc="processes integrating shooting intervals (0: one per core, at most 4)"),
    },
}
PICKUP_SPEC = {
    "x": Field(float, doc="m, target position"),
    "h": Field(float, 2.0, doc="m, target altitude"),
    "payload_mass": Field(float, 0.0, "[0, inf)", doc="kg, added to the tip at the pickup"),
}


def _in_range(value: float, text: str) -> bool:
    """Range membership; an infinite value is allowed only at a closed infinite end ("inf]")."""
    r = Range.parse(text)
    if math.isinf(value):
        return (value == r.upper and not r.upper_open) or (value == r.lower and not r.lower_open)
    return r.contains(value)


def _check(path: str, value: Any, field: Field) -> Any:
    kinds = field.kind if isinstance(field.kind, tuple) else (field.kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ScenarioError(f"{path}: expected {' or '.join(k.__name__ for k in kinds)}, got {value!r}")
    if isinstance(value, (int, float)):
        allowed = field.range or "(-inf, inf)"
        if not _in_range(value, allowed):
            raise ScenarioError(f"{path} = {value!r} is out of range: allowed {allowed}")
    if field.choices and value not in field.choices:
        raise ScenarioError(f"{path} = {value!r}: allowed values are {', '.join(field.choices)}")
    return value


def _section(path: str, given: dict, spec: dict[str, Field]) -> dict:
    if not isinstance(given, dict):
        raise ScenarioError(f"{path}: expected a table")
    unknown = sorted(set(given) - set(spec))
    if unknown:
        raise ScenarioError(f"{path}.{unknown[0]}: unknown key (known: {', '.join(spec)})")
    out = {}
    for key, field in spec.items():
        if key in given:
            out[key] = _check(f"{path}.{key}", given[key], field)
        elif field.default is REQUIRED:
            raise ScenarioError(f"{path}.{key}: missing (required)")
        else:
            out[key] = copy.deepcopy(field.default)
    return out


def _points(path: str, points: list, limit: int) -> list[list[float]]:
    if len(points) > limit:
        raise ScenarioError(f"{path}: at most {limit} points allowed, got {len(points)}")
    out = []
    for i, p in enumerate(points):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                             and math.isfinite(v) for v in p)):
            raise ScenarioError(f"{path}[{i}]: expected a pair [x, value] of finite numbers, got {p!r}")
        if out and not p[0] > out[-1][0]:
            raise ScenarioError(f"{path}[{i}]: x must be strictly increasing")
        out.append([float(p[0]), float(p[1])])
    return out


def resolve(raw: dict) -> dict:
    """The scenario with every default filled in, checked."""
    unknown = sorted(set(raw) - set(SPEC) - {"pickup", "name", "description"})
    if unknown:
        raise ScenarioError(f"{unknown[0]}: unknown section (known: {', '.join([*SPEC, 'pickup'])})")
    out: dict[str, Any] = {"name": str(raw.get("name", "scenario")), "description": str(raw.get("description", ""))}
    for section, spec in SPEC.items():
        out[section] = _section(section, raw.get(section, {}), spec)
    pickups = raw.get("pickup")
    if not isinstance(pickups, list) or not pickups:
        raise ScenarioError("pickup: at least one [[pickup]] is required")
    out["pickup"] = [_section(f"pickup[{i}]", p, PICKUP_SPEC) for i, p in enumerate(pickups)]
    out["terrain"]["points"] = _points("terrain.points", out["terrain"]["points"], 10000)
    out["wind"]["points"] = _points("wind.points", out["wind"]["points"], 64)
    t = out["terrain"]
    if t["kind"] == "hill" and not t["x1"] > t["x0"]:
        raise ScenarioError("terrain.x1: must be greater than terrain.x0")
    if t["kind"] == "table" and len(t["points"]) < 2:
        raise ScenarioError("terrain.points: a table terrain needs at least 2 points")
    w = out["wind"]
    if w["pulse_amplitude"] != 0.0 and not w["pulse_x1"] > w["pulse_x0"]:
        raise ScenarioError("wind.pulse_x1: must be greater than wind.pulse_x0")
    s = out["solver"]
    if not s["phase_duration_max"] > s["phase_duration_min"]:
        raise ScenarioError("solver.phase_duration_max: must be greater than solver.phase_duration_min")
    if out["cable"]["l1_initial"] < s["l1_min"]:
        raise ScenarioError("cable.l1_initial: must be at least solver.l1_min")
    return out


def paper_path() -> Path:
    """The paper's two-pickup case (Table 1), shipped with the package."""
    return Path(str(resources.files("towcable") / "scenarios" / "paper.toml"))


def read_raw(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict:
    """The scenario as given: the file's tables (None: the paper's case) with `overrides`
    (dotted keys such as "terrain.height") applied, not yet checked."""
    path = Path(path) if path is not None else paper_path()
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"no scenario file at {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    for key, value in (overrides or {}).items():
        section, _, name = key.partition(".")
        if section not in SPEC or not name:
            raise ScenarioError(f"{key}: unknown key (expected section.key, sections: {', '.join(SPEC)})")
        raw.setdefault(section, {})[name] = value
    return raw


def load(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict:
    """Reads and resolves a scenario file (None: the paper's case) with `overrides`."""
    return resolve(read_raw(path, overrides))


def fmu_parameters(s: dict) -> dict[str, float]:
    """FMU parameter and start values of a resolved scenario."""
    c, b, e, w = s["cable"], s["body"], s["environment"], s["wind"]
    values = {
        "m_end": b["mass"], "d": c["diameter"], "rho_cable": c["density"], "A_end": b["area"],
        "CD_end": b["CD"], "rho_air": e["rho_air"], "g": e["g"], "l": c["link_length"],
        "CD_f": c["CD_f"], "CD_basic": c["CD_basic"],
        "wind_speed": w["speed"], "wind_pulse_A": w["pulse_amplitude"],
        "wind_pulse_x0": w["pulse_x0"], "wind_pulse_x1": w["pulse_x1"],
        "wind_table_n": len(w["points"]),
    }
    for i, (x, v) in enumerate(w["points"]):
        values[f"wind_table_x[{i + 1}]"] = x
        values[f"wind_table_v[{i + 1}]"] = v
    return values


def fmu_start(s: dict) -> dict[str, float]:
    """Start values of the FMU's states (the angles come from the equilibrium)."""
    a = s["aircraft"]
    return {"x_a": a["x0"], "h_a": a["altitude"], "vx_a": a["speed"], "vh_a": 0.0,
            "l1": s["cable"]["l1_initial"], "l1_dot": 0.0}
