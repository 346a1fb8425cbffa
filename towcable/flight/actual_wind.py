"""The wind a flight meets, which the planner does not know: the scenario's own wind plus
a steady wind (uniform, or along +x changing with altitude by a power or log law), the
paper's half-sine gust (eq 68), a "1 - cosine" discrete gust and frozen Dryden turbulence,
horizontal and vertical, as the elastic truth FMU's parameters. In a flight in three
dimensions the steady wind may blow across the track, the paper's gust from any direction
and the turbulence has its lateral component too."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from towcable.problem import paper
from towcable.model import ELASTIC_TABLE_PATH
from towcable.model.variables import VariableTable
from towcable.problem.scenario import Scenario
from towcable.flight.turbulence import W20_KNOTS, dryden_field, dryden_lateral, one_minus_cosine

FIELD_POINTS = VariableTable(1, ELASTIC_TABLE_PATH).array_size("field_x")  # the elastic FMU's frozen-field table
FIELD_AHEAD_S = 10.0  # the field reaches this far past the manoeuvre's planned end at the aircraft's speed
INTENSITIES = ("none", *W20_KNOTS)
TURBULENCE_RAMP_M = 200.0  # the turbulence fades in over this stretch ahead of the tow point's start
GUST_MAX_MPS = 50.0  # a gust's amplitude at most, either sign
SHEAR_LAWS = {"power": 1, "log": 2}  # the elastic FMU's shear_law
SHEAR_LIMITS = {"power": (0.0, 1.0, "exponent alpha", "1"), "log": (1e-6, 10.0, "roughness length z0", "m")}


def numbers(values: tuple[float, ...]) -> str:
    """Numbers as a message shows them: 8,150,nan (as the command line gives them)."""
    return ",".join(f"{float(v):g}" for v in values)


def check_cosine(cosine: tuple[float, ...], name: str = "cosine") -> None:
    """Refuses, by `name`, a 1 - cosine gust (amplitude m/s, length m, start m) that could not
    blow: each a finite number, |amplitude| at most GUST_MAX_MPS, the length positive."""
    if not (len(cosine) == 3 and all(math.isfinite(v) for v in cosine) and abs(cosine[0]) <= GUST_MAX_MPS
            and cosine[1] > 0.0):
        raise ValueError(f"{name} = {numbers(cosine)}: allowed amplitude in [-{GUST_MAX_MPS:g}, {GUST_MAX_MPS:g}] "
                         "m/s, length in (0, inf) m, start in (-inf, inf) m, each a finite number")


def check_steady(steady: tuple[float, ...], name: str = "steady") -> None:
    """Refuses, by `name`, a steady wind (u along +x, w up; m/s) that is not two finite
    numbers each of size at most GUST_MAX_MPS."""
    if not (len(steady) == 2 and all(math.isfinite(v) and abs(v) <= GUST_MAX_MPS for v in steady)):
        raise ValueError(f"{name} = {numbers(steady)}: allowed u and w in [-{GUST_MAX_MPS:g}, {GUST_MAX_MPS:g}] m/s, "
                         "each a finite number")


def check_shear(shear: tuple, name: str = "shear") -> None:
    """Refuses, by `name`, a shear that is not (law, reference altitude m, parameter): the
    law "power" (parameter: exponent alpha in [0, 1]) or "log" (roughness length z0 in
    (0, 10] m, below the reference altitude), the reference altitude positive and finite."""
    law = shear[0] if shear else None
    if law not in SHEAR_LAWS or len(shear) != 3:
        raise ValueError(f"{name} = {numbers(shear[1:]) if law in SHEAR_LAWS else shear!r}: give LAW,H_REF,PARAMETER "
                         f"with LAW {' or '.join(SHEAR_LAWS)}")
    lo, hi, what, unit = SHEAR_LIMITS[law]
    h_ref, parameter = shear[1], shear[2]
    if not (math.isfinite(h_ref) and h_ref > 0.0):
        raise ValueError(f"{name} reference altitude = {h_ref:g} m: allowed range is (0, inf)")
    if not (math.isfinite(parameter) and lo <= parameter <= hi and (law == "power" or parameter < h_ref)):
        raise ValueError(f"{name} {what} = {parameter:g} {unit}: allowed range is [{lo:g}, {hi:g}]"
                         + ("" if law == "power" else " and below the reference altitude"))


@dataclass(frozen=True)
class ActualWind:
    """What blows on top of the scenario's wind. steady: (u along +x, w up; m/s) everywhere,
    the truth's towed equilibrium at the start in it; gust: the paper's eq-68 half-sine
    pulse of that amplitude (m/s, along +x) over gust_x; cosine: (amplitude m/s, length m, start m)
    of a 1 - cosine gust, or None; turbulence: a Dryden intensity (or "none"), frozen from
    `seed`, at `turbulence_altitude_m` (None: half the tow altitude); shear: (law "power" or
    "log", reference altitude m, exponent alpha or roughness length z0 m), the steady u then
    the wind at the reference altitude and at each mass's altitude by that law, or None
    (uniform). In 3-D alone: gust_direction_deg, the direction the paper's gust blows
    toward, from +x toward +y (90: the gust across the track, along +y); cross, a steady
    wind along +y (m/s); and the turbulence's lateral component."""

    gust: float = 0.0
    gust_x: tuple[float, float] = paper.GUST_X_M
    cosine: tuple[float, float, float] | None = None
    turbulence: str = "none"
    seed: int = 0
    turbulence_altitude_m: float | None = None
    steady: tuple[float, float] = (0.0, 0.0)
    shear: tuple[str, float, float] | None = None
    gust_direction_deg: float = 0.0
    cross: float = 0.0

    def __post_init__(self):
        if self.turbulence not in INTENSITIES:
            raise ValueError(f"turbulence = {self.turbulence!r}: allowed values are {', '.join(INTENSITIES)}")
        if not math.isfinite(self.gust) or abs(self.gust) > GUST_MAX_MPS:
            raise ValueError(f"gust = {self.gust:g} m/s: allowed range is [-{GUST_MAX_MPS:g}, {GUST_MAX_MPS:g}]")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed = {self.seed}: allowed range is [0, 2^63)")
        if not (all(math.isfinite(x) for x in self.gust_x) and self.gust_x[1] > self.gust_x[0]):
            raise ValueError(f"gust_x = {numbers(self.gust_x)}: the gust must end after it starts, both finite (m)")
        if self.cosine is not None:
            check_cosine(self.cosine)
        check_steady(self.steady)
        if self.shear is not None:
            check_shear(self.shear)
        if not (math.isfinite(self.gust_direction_deg) and -180.0 <= self.gust_direction_deg <= 180.0):
            raise ValueError(f"gust_direction_deg = {self.gust_direction_deg:g}: allowed range is [-180, 180]")
        if not (math.isfinite(self.cross) and abs(self.cross) <= GUST_MAX_MPS):
            raise ValueError(f"cross = {self.cross:g} m/s: allowed range is [-{GUST_MAX_MPS:g}, {GUST_MAX_MPS:g}]")

    def check(self, scenario: Scenario) -> None:
        """Refuses a gust that the scenario's own wind pulse would clash with (the truth FMU
        has one pulse), and in a planar flight a wind across the track, before anything is
        flown or written."""
        if scenario.wind.pulse_amplitude and self.gust:
            raise ValueError("gust: the scenario already has a wind pulse (wind.pulse_amplitude); the actual gust "
                             "would replace it")
        if scenario.cable.dims == 2:
            for name, value in (("gust_direction_deg", self.gust_direction_deg), ("cross", self.cross)):
                if value:
                    raise ValueError(f"{name} = {value:g}: a planar flight's wind blows along the track and up "
                                     "alone (0 allowed); fly with cable.dims = 3")

    @property
    def calm(self) -> bool:
        return (self.gust == 0.0 and self.cosine is None and self.turbulence == "none" and not any(self.steady)
                and not self.cross)

    def field(self, scenario: Scenario, x0_m: float, x1_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The 1 - cosine gust, the turbulence and the steady vertical wind on FIELD_POINTS
        points over [x0, x1]: x (m), u along +x and w up (m/s). The turbulence fades in over
        the TURBULENCE_RAMP_M ahead of the tow point's start: the flight starts from the
        towed equilibrium, which a cable in a frozen turbulent field does not have."""
        x = np.linspace(x0_m, x1_m, FIELD_POINTS)
        u, w = np.zeros_like(x), np.full_like(x, self.steady[1])
        if self.cosine is not None:
            u += one_minus_cosine(x, *self.cosine)
        if self.turbulence != "none":
            altitude = self.turbulence_altitude_m or 0.5 * scenario.aircraft.altitude
            dx = (x1_m - x0_m) / (FIELD_POINTS - 1)
            xt, ut, wt = dryden_field(self.turbulence, altitude, x0_m, x1_m - x0_m + dx, dx, self.seed)
            ramp = _ramp(scenario, x)
            u += ramp * np.interp(x, xt, ut)
            w += ramp * np.interp(x, xt, wt)
        return x, u, w

    @staticmethod
    def extent(scenario: Scenario, duration_s: float) -> tuple[float, float]:
        """Where the field is laid out for a flight of about duration_s, m: from a cable
        length behind the tow point's start to FIELD_AHEAD_S past the end."""
        aircraft = scenario.aircraft
        return aircraft.x0 - scenario.cable.length, aircraft.x0 + aircraft.speed * (duration_s + FIELD_AHEAD_S)

    def pulse(self, x: np.ndarray) -> np.ndarray:
        """The paper's gust (eq 68) at x, m/s."""
        x0, x1 = self.gust_x
        inside = (x >= x0) & (x <= x1)
        return np.where(inside, self.gust * np.sin(math.pi * (x - x0) / (x1 - x0)), 0.0)

    @property
    def gust_parts(self) -> tuple[float, float]:
        """The paper's gust's parts along +x and along +y, as fractions of it (exact on the axes)."""
        angle = math.radians(self.gust_direction_deg)
        return tuple(0.0 if abs(c) < 1e-12 else c for c in (math.cos(angle), math.sin(angle)))

    def lateral(self, scenario: Scenario, x: np.ndarray) -> np.ndarray:
        """The wind along +y on the field's points x (m) of a flight in 3-D, m/s: the paper's
        gust's part across the track and the turbulence's lateral component (faded in as
        the rest of it is; see field); the steady cross wind is the FMU's uniform one."""
        v = self.gust_parts[1] * self.pulse(x)
        if self.turbulence != "none":
            altitude = self.turbulence_altitude_m or 0.5 * scenario.aircraft.altitude
            dx = (x[-1] - x[0]) / (len(x) - 1)
            vt = dryden_lateral(self.turbulence, altitude, x[0], x[-1] - x[0] + dx, dx, self.seed)
            xt = x[0] + dx * np.arange(len(vt))
            v = v + _ramp(scenario, x) * np.interp(x, xt, vt)
        return v

    def profile(self, scenario: Scenario, duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All of the actual wind on the field's points: x (m), u along +x, w up (m/s); with a shear, the
        steady u at its reference altitude."""
        x, u, w = self.field(scenario, *self.extent(scenario, duration_s))
        return x, u + self.pulse(x) + self.steady[0], w

    def parameters(self, scenario: Scenario, duration_s: float) -> dict:
        """The truth FMU's wind parameters for a flight of about duration_s: the steady
        along-track wind added to the cable's own (which the towed equilibrium's first guess
        sees, so that the truth starts from the equilibrium in it), the gust as the model's
        pulse, the rest as its frozen field (see extent)."""
        self.check(scenario)
        values: dict = {"field_n": 0}
        if self.shear is not None:
            law, h_ref, parameter = self.shear
            values.update({"shear_law": SHEAR_LAWS[law], "shear_u_ref": self.steady[0], "shear_h_ref": h_ref,
                           "shear_alpha" if law == "power" else "shear_z0": parameter})
        elif self.steady[0]:
            values["wind_speed"] = scenario.wind.speed + self.steady[0]
        spatial = scenario.cable.dims == 3
        if self.cross:
            values["wind_cross"] = scenario.wind.cross_speed + self.cross
        along, across = self.gust_parts
        if self.gust and along:
            values.update({"wind_pulse_A": self.gust * along, "wind_pulse_x0": self.gust_x[0],
                           "wind_pulse_x1": self.gust_x[1]})
        across = spatial and (self.turbulence != "none" or bool(self.gust and across))
        if self.cosine is None and self.turbulence == "none" and not self.steady[1] and not across:
            return values
        x, u, w = self.field(scenario, *self.extent(scenario, duration_s))
        values["field_n"] = FIELD_POINTS
        for i in range(FIELD_POINTS):
            values.update({f"field_x[{i + 1}]": x[i], f"field_u[{i + 1}]": u[i], f"field_w[{i + 1}]": w[i]})
        if spatial:
            values.update({f"field_v[{i + 1}]": v for i, v in enumerate(self.lateral(scenario, x))})
        return values

    def to_dict(self) -> dict:
        d = asdict(self)
        return {**d, "gust_x": list(self.gust_x), "cosine": None if self.cosine is None else list(self.cosine),
                "steady": list(self.steady), "shear": None if self.shear is None else list(self.shear)}

    @classmethod
    def from_dict(cls, d: dict) -> "ActualWind":
        cosine, shear = d.get("cosine"), d.get("shear")
        return cls(**{**d, "gust_x": tuple(d["gust_x"]), "cosine": None if cosine is None else tuple(cosine),
                      "steady": tuple(d.get("steady", (0.0, 0.0))), "shear": None if shear is None else tuple(shear)})


def _ramp(scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """The turbulence's fade-in at x (m): 0 at the tow point's start, 1 from
    TURBULENCE_RAMP_M ahead of it on, half a cosine between."""
    ramp = np.clip((x - scenario.aircraft.x0) / TURBULENCE_RAMP_M, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(math.pi * ramp))
