"""The elastic cable FMU as the application sees it (model_fmu.ModelFMU)."""

from __future__ import annotations

from towcable.model.model_fmu import ELASTIC_CABLE, ModelFMU


class ElasticFMU(ModelFMU):
    """An instance of the elastic cable FMU for its number of links n; see ModelFMU for
    the parameters (e.g. {"EA": 1e6}), start values (the positions are the equilibrium
    solve's first guess) and equilibrium."""

    spec = ELASTIC_CABLE
