"""The cable's FMUs as the application sees them: the generic instance, checked against
its model's variable table, initialized from parameters and start values, optionally at
the towed equilibrium. One class for every model of the cable, told apart by its
ModelSpec (CableFMU, ElasticFMU and Cable3dFMU name the three)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from towcable.fmi import FMUError, FMUInstance
from towcable.model import CABLE3D_TABLE_PATH, ELASTIC3D_TABLE_PATH, ELASTIC_TABLE_PATH, TABLE_PATH
from towcable.model.variables import VariableTable


@dataclass(frozen=True)
class ModelSpec:
    """What tells one model of the cable apart to the application."""

    table_path: Path  # its variables.toml
    link_array: str  # a state array with one entry per link: its length is the FMU's n
    table_label: str  # the table as a mismatch's error names it
    instance_name: str  # the instances' default name


RIGID_CABLE = ModelSpec(TABLE_PATH, "theta", "the model table", "towcable")
ELASTIC_CABLE = ModelSpec(ELASTIC_TABLE_PATH, "vx", "the elastic model's table", "towcable-elastic")
CABLE3D = ModelSpec(CABLE3D_TABLE_PATH, "theta", "the 3-D model's table", "towcable-3d")
ELASTIC3D = ModelSpec(ELASTIC3D_TABLE_PATH, "vy", "the 3-D elastic model's table", "towcable-elastic-3d")


class ModelFMU(FMUInstance):
    """An instance of one of the cable's FMUs (the class's spec) for its number of links n.

    parameters: values by FMI name (e.g. {"m_end": 150.0, "wind_speed": -5.0});
    start: start values of states by name (before the equilibrium solve, whose first
    guess they are); equilibrium: solve for the towed equilibrium at initialization."""

    spec: ClassVar[ModelSpec]

    def __init__(self, fmu_path: str | Path, parameters: dict | None = None, start: dict | None = None,
                 equilibrium: bool = True, instance_name: str | None = None):
        super().__init__(fmu_path, instance_name or self.spec.instance_name)
        self.n = sum(1 for name in self.state_names if name.startswith(f"{self.spec.link_array}["))
        self.table = VariableTable(self.n, self.spec.table_path)
        for v in self.table.variables:
            if v.name not in self._variables or self._variables[v.name].valueReference != v.vr:
                raise FMUError(f"{self.path} does not match {self.spec.table_label} (variable {v.name})")
        self.setup(parameters, start, equilibrium)

    def setup(self, parameters: dict | None = None, start: dict | None = None, equilibrium: bool = True) -> None:
        """(Re)initializes with these parameters and state start values."""
        self.initialize({**(parameters or {}), **(start or {}), "start_at_equilibrium": equilibrium})
