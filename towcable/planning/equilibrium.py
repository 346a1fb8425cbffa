"""The steady towed configuration: every angular acceleration zero at rest in the
aircraft frame (the FMU's Newton solve at initialization), checked here."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from towcable.model.cable_fmu import CableFMU

if TYPE_CHECKING:
    from towcable.problem.scenario import Scenario


@dataclass
class Equilibrium:
    x: np.ndarray  # full state vector at equilibrium
    positions: np.ndarray  # (n, 2) mass positions x, h in m
    tension: float  # N, at the tow point
    tip_offset: tuple[float, float]  # tip relative to the tow point (dx, dh), m
    residual: float  # max |theta''| in rad/s^2

    @property
    def trail(self) -> float:
        """Horizontal distance of the tip behind the aircraft, m."""
        return -self.tip_offset[0]


def towed_equilibrium(fmu: CableFMU) -> Equilibrium:
    """Equilibrium of an FMU initialized with start_at_equilibrium (its x0)."""
    n = fmu.n
    x = fmu.x0.copy()
    u = np.zeros(fmu.nu)
    xdot = fmu.derivatives(x, u)
    residual = float(np.max(np.abs(xdot[4 + n:4 + 2 * n])))
    names = [f"x[{j}]" for j in range(1, n + 1)] + [f"h[{j}]" for j in range(1, n + 1)] + ["tension"]
    values = fmu.get(names)
    positions = np.column_stack([values[:n], values[n:2 * n]])
    tip = positions[-1]
    return Equilibrium(x=x, positions=positions, tension=float(values[-1]),
                       tip_offset=(float(tip[0] - x[0]), float(tip[1] - x[1])), residual=residual)


def scenario_equilibrium(scenario: Scenario) -> Equilibrium:
    """The towed equilibrium of a scenario's rigid-link cable at its start."""
    from towcable.fmu_build import build_fmu

    with CableFMU(build_fmu(scenario.cable.n_links), scenario.fmu_parameters(), scenario.fmu_start()) as fmu:
        return towed_equilibrium(fmu)
