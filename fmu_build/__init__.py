"""Builds FMI 2.0 Model-Exchange FMUs: the cable's for n links (rigid or elastic links, in
the plane or in three dimensions), and any model's from its folder."""

from towcable.fmu_build.build import BuildError, build_cable3d_fmu, build_elastic3d_fmu, build_elastic_fmu, build_fmu
from towcable.fmu_build.package import build_model_fmu

__all__ = ["BuildError", "build_cable3d_fmu", "build_elastic3d_fmu", "build_elastic_fmu", "build_fmu", "build_model_fmu"]
