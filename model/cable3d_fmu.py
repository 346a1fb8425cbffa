"""The three-dimensional cable FMU on rigid links as the application sees it
(model_fmu.ModelFMU): the planar facade's instance, with the names a planner in space
needs (x, y horizontal with +y to the left of +x, h up; cable3d/cable3d.h). Its tow point
is flown by an aircraft (cable3d/aircraft_cable3d.h): the states x_a, y_a, h_a, then the
flight path V_a (ground speed), psi_a (track angle from +x toward +y) and vh_a (climb
rate), and the inputs u_reel, then a_speed, turn_rate and a_climb, their rates."""

from __future__ import annotations

import numpy as np

from towcable.model.model_fmu import CABLE3D, ModelFMU

TIP_OUTPUTS = ("x_tip", "y_tip", "h_tip", "vx_tip", "vy_tip", "vh_tip")
"""The towed body's position and velocity, m and m/s."""

AIRCRAFT_OUTPUTS = ("bank", "vx_a", "vy_a")
"""The aircraft's coordinated-turn bank angle, rad, and its tow point's ground velocity, m/s."""


class Cable3dFMU(ModelFMU):
    """An instance of the 3-D cable FMU for its number of links n; see ModelFMU for the
    parameters (e.g. {"wind_cross": 5.0}), start values (theta and phi are the
    equilibrium solve's first guess, taken with every input 0: straight flight along
    psi_a at constant speed and climb rate) and equilibrium."""

    spec = CABLE3D

    def tip(self, x: np.ndarray, u: np.ndarray) -> dict[str, float]:
        """The tip's position and velocity (TIP_OUTPUTS) at state x and input u."""
        return dict(zip(TIP_OUTPUTS, map(float, self.outputs_at(x, u, list(TIP_OUTPUTS)))))

    def aircraft(self, x: np.ndarray, u: np.ndarray) -> dict[str, float]:
        """The aircraft's bank angle and ground velocity (AIRCRAFT_OUTPUTS) at state x and input u."""
        return dict(zip(AIRCRAFT_OUTPUTS, map(float, self.outputs_at(x, u, list(AIRCRAFT_OUTPUTS)))))

    def tensions(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The tension of each link at state x and input u, N (tension_link[1..n])."""
        return self.outputs_at(x, u, [f"tension_link[{j + 1}]" for j in range(self.n)])
