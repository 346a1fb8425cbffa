"""The cable FMU as the application sees it: the generic instance, checked against the
variable table, initialized from parameters and start values, optionally at the towed
equilibrium."""

from __future__ import annotations

from pathlib import Path

from towcable.fmi import FMUError, FMUInstance
from towcable.model.variables import VariableTable


class CableFMU(FMUInstance):
    """An instance of the cable FMU for its number of links n.

    parameters: values by FMI name (e.g. {"m_end": 150.0, "wind_speed": -5.0});
    start: start values of states by name (before the equilibrium solve);
    equilibrium: solve for the towed equilibrium angles at initialization."""

    def __init__(self, fmu_path: str | Path, parameters: dict | None = None, start: dict | None = None,
                 equilibrium: bool = True, instance_name: str = "towcable"):
        super().__init__(fmu_path, instance_name)
        self.n = sum(1 for name in self.state_names if name.startswith("theta["))
        self.table = VariableTable(self.n)
        for v in self.table.variables:
            if v.name not in self._variables or self._variables[v.name].valueReference != v.vr:
                raise FMUError(f"{self.path} does not match the model table (variable {v.name})")
        self.setup(parameters, start, equilibrium)

    def setup(self, parameters: dict | None = None, start: dict | None = None, equilibrium: bool = True) -> None:
        """(Re)initializes with these parameters and state start values."""
        self.initialize({**(parameters or {}), **(start or {}), "start_at_equilibrium": equilibrium})
