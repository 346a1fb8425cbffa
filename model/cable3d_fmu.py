"""The three-dimensional cable FMU on rigid links as the application sees it
(model_fmu.ModelFMU): the planar facade's instance, with the names a planner in space
needs (x along track, y cross-track, h up; cable3d/cable3d.h)."""

from __future__ import annotations

import numpy as np

from towcable.model.model_fmu import CABLE3D, ModelFMU

TIP_OUTPUTS = ("x_tip", "y_tip", "h_tip", "vx_tip", "vy_tip", "vh_tip")
"""The towed body's position and velocity, m and m/s."""


class Cable3dFMU(ModelFMU):
    """An instance of the 3-D cable FMU for its number of links n; see ModelFMU for the
    parameters (e.g. {"wind_cross": 5.0}), start values (theta and phi are the
    equilibrium solve's first guess) and equilibrium."""

    spec = CABLE3D

    def tip(self, x: np.ndarray, u: np.ndarray) -> dict[str, float]:
        """The tip's position and velocity (TIP_OUTPUTS) at state x and input u."""
        return dict(zip(TIP_OUTPUTS, map(float, self.outputs_at(x, u, list(TIP_OUTPUTS)))))

    def tensions(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The tension of each link at state x and input u, N (tension_link[1..n])."""
        return self.outputs_at(x, u, [f"tension_link[{j + 1}]" for j in range(self.n)])
