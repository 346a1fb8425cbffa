"""A model's variables as FMI 3.0 declares them: each table entry one variable, a
scalar or an array of its elements (the derivatives of a state array one array too),
after the independent variable time (value reference 0) and, for a model with events,
before the array of its event indicators. The glue keeps the values per scalar, as FMI
2.0 numbers them; these variables say which run of those scalars each one is."""

from __future__ import annotations

from dataclasses import dataclass

from towcable.model import Variable, VariableTable

TIME_VR = 0
EVENT_INDICATORS = "event_indicators"  # the name of the event indicators' array


@dataclass(frozen=True)
class ArrayVariable:
    """One FMI 3.0 variable: its name, value reference and the table's scalars it holds
    (none for time and the event indicators, which the glue computes)."""

    name: str
    vr: int
    members: tuple[Variable, ...] = ()
    size: int = 1
    is_array: bool = False

    @property
    def first(self) -> Variable:
        return self.members[0]


def _key(table: VariableTable, v: Variable) -> str:
    """The FMI 3.0 variable a scalar belongs to: its entry, a derivative its state's array's."""
    if v.kind == "derivative":
        state = table[v.state]
        return f"der({state.base})" if state.index is not None else v.name
    return v.base


def array_variables(table: VariableTable) -> list[ArrayVariable]:
    """The FMI 3.0 variables in value-reference order (see the module's docstring)."""
    groups: list[tuple[str, list[Variable]]] = []
    for v in table.variables:
        key = _key(table, v)
        if groups and groups[-1][0] == key:
            groups[-1][1].append(v)
        else:
            groups.append((key, [v]))
    made = [ArrayVariable("time", TIME_VR)]
    for name, members in groups:
        v = members[0]
        is_array = (table[v.state] if v.kind == "derivative" else v).index is not None
        made.append(ArrayVariable(name, len(made), tuple(members), len(members), is_array))
    if table.event_indicators:
        made.append(ArrayVariable(EVENT_INDICATORS, len(made), (), table.event_indicators, True))
    return made


def by_scalar(variables: list[ArrayVariable]) -> dict[str, ArrayVariable]:
    """The FMI 3.0 variable of each of the table's scalars, by the scalar's name."""
    return {m.name: v for v in variables for m in v.members}
