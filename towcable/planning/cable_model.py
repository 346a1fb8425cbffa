"""The cable FMU of a scenario's dimensions (cable.dims): the planar rigid-link model's, or
the 3-D one's, built once and opened at the scenario's parameters."""

from __future__ import annotations

from pathlib import Path

from towcable.fmu_build import build_cable3d_fmu, build_fmu
from towcable.fmu_build.build import build_key, cable3d_model_identifier, cable3d_sources
from towcable.fmu_build.package import source_key
from towcable.model import CABLE3D_TABLE_PATH, TABLE_PATH
from towcable.model.cable3d_fmu import Cable3dFMU
from towcable.model.cable_fmu import CableFMU
from towcable.model.model_fmu import ModelFMU
from towcable.model.variables import VariableTable
from towcable.problem.scenario import Scenario


def model_fmu_path(scenario: Scenario) -> Path:
    """The scenario's cable FMU, built unless cached."""
    n = scenario.cable.n_links
    return build_cable3d_fmu(n) if scenario.cable.dims == 3 else build_fmu(n)


def model_build_key(scenario: Scenario) -> str:
    """Hash of everything the scenario's cable FMU is made from."""
    n = scenario.cable.n_links
    if scenario.cable.dims == 3:
        return source_key(cable3d_sources(n), cable3d_model_identifier(n))
    return build_key(n)


def model_table(scenario: Scenario) -> VariableTable:
    """The variable table of the scenario's cable FMU."""
    return VariableTable(scenario.cable.n_links, CABLE3D_TABLE_PATH if scenario.cable.dims == 3 else TABLE_PATH)


def open_model(scenario: Scenario, fmu_path: Path | None = None, equilibrium: bool = True) -> ModelFMU:
    """An instance of the scenario's cable FMU at its parameters and start values (at the
    towed equilibrium unless told not to); the caller closes it."""
    kind = Cable3dFMU if scenario.cable.dims == 3 else CableFMU
    return kind(fmu_path or model_fmu_path(scenario), scenario.model_parameters(), scenario.model_start(),
                equilibrium=equilibrium)
