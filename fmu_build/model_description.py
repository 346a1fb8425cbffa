"""Generates modelDescription.xml from a model's variable table and its probed structure."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from datetime import datetime, timezone

from towcable.model import Variable, VariableTable

# SI base-unit exponents of every unit the table uses.
UNITS = {
    "m": {"m": 1}, "s": {"s": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1}, "kg/m3": {"kg": 1, "m": -3}, "m2": {"m": 2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.s": {"kg": 1, "m": 1, "s": -1}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
    "1/s2": {"s": -2}, "m2/s2": {"m": 2, "s": -2}, "1": {},
}


# The [model] default_experiment's keys, as DefaultExperiment's attributes.
EXPERIMENT_KEYS = {"startTime": "start", "stopTime": "stop", "tolerance": "tolerance"}


def _base_unit(name: str) -> dict[str, int]:
    try:
        return UNITS[name]
    except KeyError:
        raise ValueError(f"unit {name!r}: add its SI base-unit exponents to UNITS in {__name__}") from None


def _number(x: float) -> str:
    return repr(float(x))


def _start_text(v: Variable, start) -> str:
    if v.type == "Boolean":
        return "true" if start else "false"
    if v.type == "Integer":
        return str(int(start))
    return _number(start)


def variable_attributes(v: Variable, name: str, vr: int, description: str) -> dict[str, str]:
    """What both FMI versions say of a variable, whose first scalar is v: its name, value
    reference, description, causality, variability and initial."""
    attrs = {"name": name, "valueReference": str(vr), "description": description,
             "causality": v.causality, "variability": v.variability}
    initial = _initial(v)
    if initial:
        attrs["initial"] = initial
    return attrs


def type_attributes(v: Variable, members: list[Variable] | tuple[Variable, ...], starts: dict,
                    vr_of: dict[str, int]) -> dict[str, str]:
    """What both FMI versions say of the values of a variable whose scalars are `members`,
    the first v: unit, nominal, the state a derivative is of (its reference in vr_of), min,
    max and the start values (`starts` overriding the table's), one per member."""
    attrs = {}
    if v.type == "Real":
        if v.unit:
            attrs["unit"] = v.unit
        if v.kind == "state":
            attrs["nominal"] = _number(v.nominal)
        if v.kind == "derivative":
            attrs["derivative"] = str(vr_of[v.state])
    if v.type != "Boolean":
        if math.isfinite(v.range.lower):
            attrs["min"] = _start_text(v, v.range.lower)
        if math.isfinite(v.range.upper):
            attrs["max"] = _start_text(v, v.range.upper)
    if v.kind in ("parameter", "state", "input", "discrete"):
        attrs["start"] = " ".join(_start_text(m, starts.get(m.name, m.start)) for m in members)
    return attrs


def definitions(root: ET.Element, table: VariableTable, units: set[str]) -> None:
    """UnitDefinitions (of `units`), LogCategories and DefaultExperiment, as both FMI
    versions write them."""
    unit_definitions = ET.SubElement(root, "UnitDefinitions")
    for name in sorted(units):
        unit = ET.SubElement(unit_definitions, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", **{k: str(e) for k, e in _base_unit(name).items()})

    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", name="logStatusDiscard",
                  description="Points outside the model's domain, always reported; the instance stays usable")
    ET.SubElement(cats, "Category", name="logStatusError", description="Errors, always reported")
    ET.SubElement(cats, "Category", name="logAll", description="Informational messages when debug logging is on")
    experiment = table.model.get("default_experiment")
    if experiment:
        ET.SubElement(root, "DefaultExperiment",
                      **{attr: _number(experiment[key]) for attr, key in EXPERIMENT_KEYS.items()})


def initial_unknowns(table: VariableTable) -> list[Variable]:
    """Variables computed at initialization: outputs, derivatives, and the states whose
    start is "equilibrium" (solved for by the model)."""
    return [v for v in table.variables
            if v.kind in ("output", "derivative") or (v.kind == "state" and v.start == "equilibrium")]


def _initial(v: Variable) -> str | None:
    if v.kind == "state":
        return "approx" if v.start == "equilibrium" else "exact"
    return "exact" if v.kind == "discrete" else None


def now() -> str:
    """The build's time as FMI writes it: UTC, to the second (xs:dateTime)."""
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def model_description(
    table: VariableTable,
    guid: str,
    model_identifier: str,
    description: str,
    source_files: list[str],
    starts: dict[str, float],
    dependencies: dict[str, list[str]],
    initial_dependencies: dict[str, list[str]],
    directional_derivatives: bool = True,
) -> bytes:
    """The XML document. `dependencies` maps each output and derivative to the states
    and inputs it depends on in continuous-time mode; `initial_dependencies` maps each
    initial unknown to the knowns (inputs, exact states, parameters) it depends on;
    `directional_derivatives` is whether the FMU provides them."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0", modelName=table.model["name"], guid=guid, description=description,
        generationTool="TowCable fmu_build", generationDateAndTime=now(), variableNamingConvention="structured",
        numberOfEventIndicators=str(table.event_indicators),
    )
    common = {"modelIdentifier": model_identifier, "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
              "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"}
    me = ET.SubElement(root, "ModelExchange", **common, completedIntegratorStepNotNeeded="true",
                       providesDirectionalDerivative="true" if directional_derivatives else "false")
    # Co-Simulation: any communication step, inputs extrapolated along first derivatives,
    # no output derivatives, no asynchronous steps, no directional derivatives.
    cs = ET.SubElement(root, "CoSimulation", **common, canHandleVariableCommunicationStepSize="true",
                       canInterpolateInputs="true", maxOutputDerivativeOrder="0", canRunAsynchronuously="false",
                       providesDirectionalDerivative="false")
    for interface in (me, cs):
        files = ET.SubElement(interface, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", name=name)

    definitions(root, table, {v.unit for v in table.variables if v.unit})

    index = {v.name: i + 1 for i, v in enumerate(table.variables)}
    mv = ET.SubElement(root, "ModelVariables")
    for v in table.variables:
        sv = ET.SubElement(mv, "ScalarVariable", **variable_attributes(v, v.name, v.vr, v.description))
        ET.SubElement(sv, v.type, **type_attributes(v, [v], starts, index))

    ms = ET.SubElement(root, "ModelStructure")

    def unknowns(parent: str, names: list[str], deps: dict[str, list[str]]) -> None:
        el = ET.SubElement(ms, parent)
        for name in sorted(names, key=index.__getitem__):
            ET.SubElement(el, "Unknown", index=str(index[name]),
                          dependencies=" ".join(str(i) for i in sorted(index[d] for d in deps[name])))

    unknowns("Outputs", [v.name for v in table.outputs], dependencies)
    unknowns("Derivatives", [v.name for v in table.derivatives], dependencies)
    unknowns("InitialUnknowns", list(initial_dependencies), initial_dependencies)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
