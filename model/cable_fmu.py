"""The cable FMU on rigid links as the application sees it (model_fmu.ModelFMU)."""

from __future__ import annotations

from towcable.model.model_fmu import RIGID_CABLE, ModelFMU


class CableFMU(ModelFMU):
    """An instance of the cable FMU for its number of links n; see ModelFMU for the
    parameters, start values and equilibrium."""

    spec = RIGID_CABLE
