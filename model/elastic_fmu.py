"""The elastic cable FMUs, planar and in three dimensions, as the application sees them
(model_fmu.ModelFMU)."""

from __future__ import annotations

from towcable.model.model_fmu import ELASTIC3D, ELASTIC_CABLE, ModelFMU


class ElasticFMU(ModelFMU):
    """An instance of the elastic cable FMU for its number of links n; see ModelFMU for
    the parameters (e.g. {"EA": 1e6}), start values (the positions are the equilibrium
    solve's first guess) and equilibrium."""

    spec = ELASTIC_CABLE


class Elastic3dFMU(ModelFMU):
    """An instance of the three-dimensional elastic cable FMU for its number of links n
    (its tow point driven by ax_a, ay_a, ah_a); as ElasticFMU otherwise."""

    spec = ELASTIC3D
