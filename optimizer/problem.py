"""A multi-phase optimal control problem on a Model-Exchange FMU, stated as data, and
the options of its transcription.

The model is any FMU instance with the runtime's interface (towcable.fmi.FMUInstance):
states, inputs, outputs and exact directional derivatives. One input is the control;
the others are held at fixed values. Each phase has a free duration within bounds, FMU
tunable parameters that hold during it, and terminal constraints at its end; path
constraints hold throughout. The cost is the integral of a function of the control."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from towcable.optimizer.plan import CONTROL_KINDS

# Three-point Gauss-Legendre rule on [0, 1]: exact for polynomials of degree 5, so the
# integral of any quadratic function of a piecewise-linear control is exact.
_GL_TAU = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GL_W = np.array([5.0, 8.0, 5.0]) / 18.0


@dataclass(frozen=True)
class Constraint:
    """lower <= g(signals) <= upper, with g returning (value, d value / d signals)."""

    name: str
    signals: list[str]
    g: Callable[[np.ndarray], tuple[float, np.ndarray]]
    lower: float = 0.0
    upper: float = 0.0
    scale: float = 1.0


@dataclass(frozen=True)
class IntegralCost:
    """J = integral of L(u(t)) dt; `integrand` returns (L(u), dL/du) for an array of u.
    Integrated by Gauss-Legendre over each interval: exact when L is a polynomial of
    degree up to 5 in a linear control."""

    integrand: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

    def intervals(self, a: np.ndarray, b: np.ndarray, h: np.ndarray):
        """Cost of intervals of lengths h with the control from a to b, and its
        derivatives wrt a, b and h."""
        u = a[:, None] * (1.0 - _GL_TAU) + b[:, None] * _GL_TAU
        L, dL = self.integrand(u)
        J = h * (L @ _GL_W)
        return J, h * ((dL * (1.0 - _GL_TAU)) @ _GL_W), h * ((dL * _GL_TAU) @ _GL_W), L @ _GL_W


def control_effort(weight: float = 1.0) -> IntegralCost:
    """The integral of weight * u^2: the paper's minimum reel-acceleration cost."""
    return IntegralCost(lambda u: (weight * u * u, 2.0 * weight * u))


@dataclass(frozen=True)
class Phase:
    duration_guess: float  # s
    duration_bounds: tuple[float, float]  # s
    tunables: dict = field(default_factory=dict)  # FMU tunable parameters during the phase
    terminal: list[Constraint] = field(default_factory=list)


@dataclass(frozen=True)
class OCP:
    """The problem statement the transcription works from."""

    model: Any  # an FMU instance with the runtime's interface
    control: str  # the input that is optimised
    x_initial: np.ndarray  # state at t = 0
    phases: list[Phase]
    cost: IntegralCost = field(default_factory=control_effort)
    fixed_inputs: dict = field(default_factory=dict)  # the other inputs' values
    path: list[Constraint] = field(default_factory=list)
    control_bounds: tuple[float, float] = (-np.inf, np.inf)
    state_bounds: dict = field(default_factory=dict)  # state name -> (lower, upper) at the nodes
    rates: dict = field(default_factory=dict)  # signal -> signal that is its time derivative

    def __post_init__(self):
        if self.control not in self.model.input_names:
            raise ValueError(f"control {self.control!r} is not an input of the model "
                             f"(inputs: {', '.join(self.model.input_names)})")
        unknown = set(self.fixed_inputs) - set(self.model.input_names)
        if unknown:
            raise ValueError(f"fixed input {sorted(unknown)[0]!r} is not an input of the model")
        if len(self.x_initial) != self.model.nx:
            raise ValueError(f"x_initial has {len(self.x_initial)} values; the model has {self.model.nx} states")

    def input_vector(self) -> np.ndarray:
        """The model's inputs with the fixed ones set and the control at 0."""
        u = np.zeros(self.model.nu)
        for name, value in self.fixed_inputs.items():
            u[self.model.input_names.index(name)] = value
        return u


@dataclass(frozen=True)
class Discretisation:
    """How the problem is transcribed: shooting intervals per phase, the control's
    parameterisation, RK4 steps per interval (0: chosen from the model's fastest mode,
    then doubled until the step-doubling error of `error_signals` is below
    `integration_tolerance`) and the processes that integrate the intervals."""

    intervals: tuple[int, ...]
    control_kind: str = "linear"
    steps_per_interval: int = 0
    integration_tolerance: float = 1e-3
    error_signals: tuple[str, ...] = ()
    max_steps: int = 64
    max_step_s: float = 0.25  # first step bound when the steps are chosen here
    workers: int = 1

    def __post_init__(self):
        if self.control_kind not in CONTROL_KINDS:
            raise ValueError(f"control_kind = {self.control_kind!r}: allowed values are {', '.join(CONTROL_KINDS)}")
        if not self.intervals or min(self.intervals) < 1:
            raise ValueError(f"intervals = {self.intervals}: every phase needs at least one interval")
