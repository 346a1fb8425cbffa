"""Builds the cable model into an FMI 2.0 Model-Exchange FMU."""

from towcable.fmu_build.build import BuildError, build_fmu

__all__ = ["BuildError", "build_fmu"]
