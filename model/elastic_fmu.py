"""The elastic cable FMU as the application sees it: the generic instance, checked against
the elastic model's variable table, initialized from parameters and start values,
optionally at the towed equilibrium."""

from __future__ import annotations

from pathlib import Path

from towcable.fmi import FMUError, FMUInstance
from towcable.model import ELASTIC_TABLE_PATH
from towcable.model.variables import VariableTable


class ElasticFMU(FMUInstance):
    """An instance of the elastic cable FMU for its number of links n.

    parameters: values by FMI name (e.g. {"EA": 1e6}); start: start values of states by
    name (the positions are the equilibrium solve's first guess); equilibrium: solve for
    the towed equilibrium positions at initialization."""

    def __init__(self, fmu_path: str | Path, parameters: dict | None = None, start: dict | None = None,
                 equilibrium: bool = True, instance_name: str = "towcable-elastic"):
        super().__init__(fmu_path, instance_name)
        self.n = sum(1 for name in self.state_names if name.startswith("vx["))
        self.table = VariableTable(self.n, ELASTIC_TABLE_PATH)
        for v in self.table.variables:
            if v.name not in self._variables or self._variables[v.name].valueReference != v.vr:
                raise FMUError(f"{self.path} does not match the elastic model's table (variable {v.name})")
        self.initialize({**(parameters or {}), **(start or {}), "start_at_equilibrium": equilibrium})
