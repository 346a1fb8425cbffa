"""The truth plant of a guided flight: the elastic line of the scenario's dimensions at a
finer discretisation than the planner's (the reeled first link as the planner's, the rest
of the cable in equal links), in the actual wind, integrated by SUNDIALS' CVode (as fmpy
ships it) with two event functions: the tip's closest approach to the next target, where it
captures the payload if within the capture radius, and its crossing of the ground (under
the tip's x, and in 3-D its y too), where its flight ends. In 3-D the tow point flies
straight and level along aircraft.heading at the aircraft's speed. What the guidance may
know of it goes through a Readout: the measured state (or the true signals its sensors
sample) and the passes.

Its scenario is the truth's, which may differ from the planner's in the physical keys
(TRUTH_KEYS, PICKUP_TRUTH_KEYS) alone: the planner flies on its own belief of them."""

from __future__ import annotations

import math
from ctypes import POINTER, c_double, c_uint
from dataclasses import dataclass
from typing import Callable

import numpy as np
from fmpy.sundials import CVodeSolver

from towcable.flight.actual_wind import ActualWind
from towcable.planning.elastic_line import momentum_capture
from towcable.fmi import FMUError
from towcable.fmu_build import build_elastic3d_fmu, build_elastic_fmu
from towcable.model.elastic_fmu import Elastic3dFMU, ElasticFMU
from towcable.problem.scenario import Scenario
from towcable.problem.terrain import ground_height

RTOL = 1e-8  # CVode's relative tolerance; the absolute one is RTOL times each state's nominal value
MAX_STEPS = 20_000  # CVode steps per output interval: far more than a sound flight takes
TIP = ("x_tip", "h_tip", "vx_tip", "vh_tip")
TIP_3D = ("x_tip", "y_tip", "h_tip", "vx_tip", "vy_tip", "vh_tip")
CVODE_CALLS = ("fmi2GetContinuousStates", "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2SetTime",
               "fmi2SetReal", "fmi2GetReal")  # the FMU's functions CVode's callbacks call


# The scenario keys the truth may hold apart from the plan: the physics of the cable, the body, the
# payloads and the air. The cable's geometry, the targets, the terrain and the aircraft are shared:
# the estimate reads the truth's masses at the planner's material coordinates.
TRUTH_KEYS = ("cable.diameter", "cable.density", "cable.CD_f", "cable.CD_basic", "cable.EA", "cable.damping_ratio",
              "body.mass", "body.area", "body.CD", "environment.rho_air", "environment.g")
PICKUP_TRUTH_KEYS = ("payload_mass",)


def check_truth_key(key: str) -> None:
    """Refuses a key the truth may not hold apart from the plan, naming the ones it may."""
    parts = key.split(".")
    pickup = parts[0] == "pickup" and len(parts) in (2, 3) and parts[-1] in PICKUP_TRUTH_KEYS and (
        len(parts) == 2 or parts[1].isdecimal())
    if key not in TRUTH_KEYS and not pickup:
        raise ValueError(f"truth key {key}: not a physical key the truth may hold apart from the plan; allowed are "
                         f"{', '.join(TRUTH_KEYS)}, pickup.N.payload_mass and pickup.payload_mass")


def check_truth(plan: Scenario, truth: Scenario) -> None:
    """Refuses a truth that differs from the plan's scenario outside the physical keys."""
    for section in ("aircraft", "cable", "body", "environment", "terrain", "wind", "solver"):
        ours, theirs = vars(getattr(plan, section)), vars(getattr(truth, section))
        for name in ours:
            if ours[name] != theirs[name]:
                check_truth_key(f"{section}.{name}")
    if len(plan.pickup) != len(truth.pickup):
        raise ValueError(f"truth: {len(truth.pickup)} pickups, the plan's scenario has {len(plan.pickup)}")
    for k, (ours, theirs) in enumerate(zip(plan.pickup, truth.pickup)):
        for name, value in vars(ours).items():
            if value != vars(theirs)[name]:
                check_truth_key(f"pickup.{k}.{name}")


@dataclass(frozen=True)
class GroundStrike:
    """Where the tip struck the ground, ending the truth's flight: when (s), where (x, h and
    in 3-D y; m) and how fast it went (m/s)."""

    time_s: float
    x_m: float
    h_m: float
    speed_mps: float
    y_m: float = 0.0


@dataclass(frozen=True)
class TargetPass:
    """A target passed: when the tip came closest, how close, and whether it took the payload."""

    target: int  # 0-based
    time_s: float
    miss_m: float
    captured: bool


def truth_parameters(scenario: Scenario, links: int) -> dict:
    """The elastic FMU's parameters for the scenario's cable in `links` links: link 1 reeled
    as the planner's, the rest of the cable in links - 1 equal links."""
    if links < 2:
        raise ValueError(f"truth_links = {links}: allowed range is [2, 30]")
    rest = (scenario.cable.n_links - 1) * scenario.cable.link_length
    return {**scenario.elastic_parameters(), "l": rest / (links - 1)}


class _Input:
    """What fmpy's CVode calls before each event-function evaluation, right after setting
    the time, which sets the control already."""

    def apply(self, t: float) -> None:
        pass


def truth_start(scenario: Scenario) -> dict:
    """The truth's start values: the tow point at the aircraft's start, flying level at its
    speed (in 3-D along aircraft.heading), the cable reeled out to l1_initial, at rest."""
    a = scenario.aircraft
    start = {"x_a": a.x0, "h_a": a.altitude, "vx_a": a.speed, "vh_a": 0.0, "l1": scenario.cable.l1_initial,
             "l1_dot": 0.0}
    if scenario.cable.dims == 3:
        heading = math.radians(a.heading)
        start.update(y_a=0.0, vx_a=a.speed * math.cos(heading), vy_a=a.speed * math.sin(heading))
    return start


class TruthPlant:
    """The elastic line flown from its towed equilibrium at t = 0 under u_reel = control(t),
    until its tip strikes the ground; tip: its position and velocity outputs (TIP, or TIP_3D
    in 3-D)."""

    def __init__(self, scenario: Scenario, wind: ActualWind, links: int = 20, duration_s: float = 60.0,
                 capture_radius: float = 1.5, rtol: float = RTOL):
        self.scenario, self.links, self.capture_radius = scenario, links, capture_radius
        params = {**truth_parameters(scenario, links), **wind.parameters(scenario, duration_s)}
        spatial = scenario.cable.dims == 3
        line, build = (Elastic3dFMU, build_elastic3d_fmu) if spatial else (ElasticFMU, build_elastic_fmu)
        self.fmu = line(build(links), params, truth_start(scenario))
        self.tip = TIP_3D if spatial else TIP
        self._axes = len(self.tip) // 2  # the tip's position components
        self._targets = [(p.x, p.y, p.h) if spatial else (p.x, p.h) for p in scenario.pickup]
        self._ground = ground_height(scenario.terrain, scenario.cable.dims)
        self._component = self.fmu.component
        self._fmi2 = {name: self.fmu.c_function(name) for name in CVODE_CALLS}  # called directly: CVode's hot path
        self._vr_tip = (c_uint * len(self.tip))(*self.fmu.value_references(list(self.tip)))
        self._vr_reel = (c_uint * 1)(*self.fmu.value_references(["u_reel"]))
        self._tip = (c_double * len(self.tip))()
        self._u = (c_double * 1)()
        self.control: Callable[[float], float] = lambda t: 0.0
        self.t = 0.0
        self.mass = scenario.body.mass
        self.target = 0  # the next target
        self.captures: list[TargetPass] = []
        self.ground_strike: GroundStrike | None = None
        self._solver = CVodeSolver(nx=self.fmu.nx, nz=2, get_x=self._get_x, set_x=self._set_x, get_dx=self._get_dx,
                                   get_z=self._get_z, get_nominals=self._get_nominals, set_time=self._set_time,
                                   input=_Input(), startTime=0.0, relativeTolerance=rtol,
                                   maxNumSteps=MAX_STEPS)

    # ------------------------------------------------------------ CVode's callbacks

    def _get_x(self, x, nx):
        self.fmu.check("fmi2GetContinuousStates", self._fmi2["fmi2GetContinuousStates"](self._component, x, nx))

    def _set_x(self, x, nx):
        self.fmu.check("fmi2SetContinuousStates", self._fmi2["fmi2SetContinuousStates"](self._component, x, nx))

    def _get_dx(self, dx, nx):
        self.fmu.check("fmi2GetDerivatives", self._fmi2["fmi2GetDerivatives"](self._component, dx, nx))

    def _get_nominals(self, x, nx):
        np.ctypeslib.as_array(x, (nx,))[:] = self.fmu.nominals

    def _set_time(self, t):
        self.fmu.check("fmi2SetTime", self._fmi2["fmi2SetTime"](self._component, t))
        self._set_input(t)

    def _set_input(self, t: float) -> None:
        self._u[0] = self.control(t)
        self.fmu.check("fmi2SetReal", self._fmi2["fmi2SetReal"](self._component, self._vr_reel, 1, self._u))

    def _get_z(self, z, nz):
        self.fmu.check("fmi2GetReal", self._fmi2["fmi2GetReal"](self._component, self._vr_tip, len(self.tip),
                                                                self._tip))
        tip, k = self._tip, self._axes
        z = np.ctypeslib.as_array(z, (nz,))
        if self.target < len(self._targets):
            target = self._targets[self.target]
            z[0] = sum((tip[i] - target[i]) * tip[k + i] for i in range(k))  # closing on it while negative
        else:
            z[0] = 1.0
        z[1] = tip[k - 1] - self._ground(tip[0], tip[1] if k == 3 else 0.0)

    # ------------------------------------------------------------ flight

    @property
    def state_names(self) -> list[str]:
        """The FMU's states, in the order of x."""
        return self.fmu.state_names

    @property
    def x(self) -> np.ndarray:
        """The FMU's states now."""
        out = np.zeros(self.fmu.nx)
        self._get_x(out.ctypes.data_as(POINTER(c_double)), self.fmu.nx)
        return out

    def outputs(self, names: list[str]) -> np.ndarray:
        """Outputs at the current state and time."""
        self._set_input(self.t)
        return self.fmu.get(names)

    def set_control(self, control: Callable[[float], float]) -> None:
        """u_reel(t) from now on; the integrator restarts here, where the control may jump."""
        self.control = control
        self._solver.reset(self.t)

    def advance(self, t_end: float) -> TargetPass | None:
        """Integrates to t_end; stops early where the tip passes the next target (capturing
        it if within the radius), and says so, or strikes the ground, past which it never
        integrates."""
        while self.t < t_end and self.ground_strike is None:
            try:
                event, roots, t = self._solver.step(self.t, t_end)
            except RuntimeError as e:  # CVode's own failure, e.g. its step cap (MAX_STEPS)
                raise FMUError(f"the truth plant stopped at t = {self.t:.3f} s: {e}") from e
            self.t = t
            if event:
                passed = self._event(roots)
                if passed:
                    return passed
        return None

    def _event(self, roots: np.ndarray) -> TargetPass | None:
        tip = [float(v) for v in self.outputs(list(self.tip))]
        position, velocity = tip[:self._axes], tip[self._axes:]
        passed = None
        if roots[0] > 0 and self.target < len(self.scenario.pickup):
            pickup = self.scenario.pickup[self.target]
            miss = math.hypot(*(a - b for a, b in zip(position, self._targets[self.target])))
            passed = TargetPass(self.target, self.t, miss, miss <= self.capture_radius)
            self.captures.append(passed)
            if passed.captured:
                self._capture(pickup)
            self.target += 1
        if roots[1] < 0:
            self.ground_strike = GroundStrike(self.t, position[0], position[-1], math.hypot(*velocity),
                                              position[1] if self._axes == 3 else 0.0)
        self._solver.reset(self.t)
        return passed

    def _capture(self, pickup) -> None:
        """The payload joins the tip: its mass at once; with an impulsive capture the tip
        mass's velocity drops so that its momentum is conserved."""
        if pickup.capture == "impulsive":
            velocity = ("vx", "vy", "vh") if self._axes == 3 else ("vx", "vh")
            x = momentum_capture(self.fmu, self.x, pickup.payload_mass, velocity)
            self._set_x(x.ctypes.data_as(POINTER(c_double)), self.fmu.nx)
        self.mass += pickup.payload_mass
        self.fmu.set_tunable({"m_end": self.mass})

    def close(self) -> None:
        self.fmu.close()

    def readout(self, measure: Callable[[np.ndarray], "Measurement"] | None = None) -> "Readout":
        """What the guidance may know of this plant: its state through `measure` (None: the
        true signals alone, for the sensors to sample), the clock and the targets passed."""
        return Readout(self, measure)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class Measurement:
    """The state as the estimator gives it: the planner's state, the truth's tip as
    estimated (x, h, vx, vh; m, m/s) and, if the estimator finds it, the uniform wind along
    +x and its 1-sigma (m/s; None: the re-planner fits its own), the 1-sigma of the tip's
    height (m), the tip's mass with its 1-sigma (kg; None: the estimator gives none, the
    planner flies on its belief), and the wind preview's table along x on top of the uniform
    wind ((x m, m/s), ...; empty: none)."""

    x_hat: np.ndarray
    tip: np.ndarray
    wind_mps: float | None = None
    wind_sigma_mps: float | None = None
    tip_sigma_h_m: float | None = None
    tip_mass_kg: float | None = None
    tip_mass_sigma_kg: float | None = None
    wind_preview: tuple[tuple[float, float], ...] = ()


class Readout:
    """The guidance's one window on the truth: the clock, the measured state and the
    targets passed (when, and whether captured). Nothing else of the plant is read."""

    def __init__(self, plant: TruthPlant, measure: Callable[[np.ndarray], Measurement] | None):
        self._plant, self._measure = plant, measure

    @property
    def t(self) -> float:
        return self._plant.t

    def measure(self) -> Measurement:
        """The sensors' reading now (of a readout given a measure of the truth's state)."""
        if self._measure is None:
            raise RuntimeError("this readout measures no state: its estimator reads the sensors' signals")
        return self._measure(self._plant.x)

    def signals(self, names: tuple[str, ...]) -> dict[str, float]:
        """The true values now of the plant's states and outputs `names` (SI units), for
        the sensor layer (sensors.SignalHistory) to sample: the guidance reads them through
        the sensors alone."""
        values = dict(zip(self._plant.state_names, map(float, self._plant.x)))
        outputs = [name for name in names if name not in values]
        if outputs:
            values.update(zip(outputs, map(float, self._plant.outputs(outputs))))
        return {name: values[name] for name in names}

    @property
    def passes(self) -> tuple[TargetPass, ...]:
        """The targets passed so far, in order."""
        return tuple(self._plant.captures)

    @property
    def target(self) -> int:
        """The next target (0-based)."""
        return len(self._plant.captures)
