"""Generates an FMI 3.0 modelDescription.xml and sources/buildDescription.xml from a
model's variable table and the structure probed for its FMI 2.0 build: the same
variables, units, experiment and dependencies, declared as FMI 3.0 scalars and arrays
(fmu_build.arrays)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from towcable.fmu_build.arrays import EVENT_INDICATORS, TIME_VR, ArrayVariable, by_scalar
from towcable.fmu_build.model_description import (definitions, initial_unknowns, now, type_attributes,
                                                  variable_attributes)
from towcable.model import VariableTable

TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _description(a: ArrayVariable) -> str:
    """The entry's description; an array's without the element its first scalar names."""
    text = a.first.description
    return text.rsplit(" (", 1)[0] if a.is_array and text.endswith(")") and " of " in text else text


def _variable(parent: ET.Element, a: ArrayVariable, starts: dict, vr_of: dict[str, int]) -> None:
    v = a.first
    attrs = {**variable_attributes(v, a.name, a.vr, _description(a)), **type_attributes(v, a.members, starts, vr_of)}
    element = ET.SubElement(parent, TYPES[v.type], **attrs)
    if a.is_array:
        ET.SubElement(element, "Dimension", start=str(a.size))


def model_description3(
    table: VariableTable,
    arrays: list[ArrayVariable],
    token: str,
    model_identifier: str,
    description: str,
    starts: dict[str, float],
    dependencies: dict[str, list[str]],
    initial_dependencies: dict[str, list[str]],
) -> bytes:
    """The XML document; `dependencies` and `initial_dependencies` by scalar name, as
    model_description takes them, each FMI 3.0 variable depending on the union of its
    scalars'."""
    root = ET.Element(
        "fmiModelDescription", fmiVersion="3.0", modelName=table.model["name"], instantiationToken=token,
        description=description, generationTool="TowCable fmu_build", generationDateAndTime=now(),
        variableNamingConvention="structured",
    )
    common = {"modelIdentifier": model_identifier, "canGetAndSetFMUState": "true", "canSerializeFMUState": "true"}
    ET.SubElement(root, "ModelExchange", **common, needsCompletedIntegratorStep="false",
                  providesDirectionalDerivatives="true", providesAdjointDerivatives="true")
    # Co-Simulation: any communication step, events handled inside the step (no event mode),
    # inputs held over it, no output derivatives, no directional derivatives
    ET.SubElement(root, "CoSimulation", **common, canHandleVariableCommunicationStepSize="true",
                  hasEventMode="false", maxOutputDerivativeOrder="0")

    definitions(root, table, {v.unit for v in table.variables if v.unit} | {"s"})

    owner = by_scalar(arrays)
    vr_of = {name: a.vr for name, a in owner.items()}
    mv = ET.SubElement(root, "ModelVariables")
    for a in arrays:
        if a.vr == TIME_VR:
            ET.SubElement(mv, "Float64", name="time", valueReference=str(a.vr), causality="independent",
                          variability="continuous", unit="s", description="Simulation time")
        elif a.name == EVENT_INDICATORS and not a.members:
            element = ET.SubElement(mv, "Float64", name=a.name, valueReference=str(a.vr), causality="local",
                                    variability="continuous",
                                    description="The model's event indicators: an event where one changes sign")
            ET.SubElement(element, "Dimension", start=str(a.size))
        else:
            _variable(mv, a, starts, vr_of)

    ms = ET.SubElement(root, "ModelStructure")

    def unknowns(element: str, names: list[str], deps: dict[str, list[str]]) -> None:
        """One element per FMI 3.0 variable of the named scalars, in value-reference order."""
        variables = sorted({owner[name].vr: owner[name] for name in names}.values(), key=lambda a: a.vr)
        for a in variables:
            on = sorted({owner[d].vr for m in a.members if m.name in deps for d in deps[m.name]})
            ET.SubElement(ms, element, valueReference=str(a.vr), dependencies=" ".join(map(str, on)))

    unknowns("Output", [v.name for v in table.outputs], dependencies)
    unknowns("ContinuousStateDerivative", [v.name for v in table.derivatives], dependencies)
    unknowns("InitialUnknown", [v.name for v in initial_unknowns(table)], initial_dependencies)
    for a in arrays:
        if a.name == EVENT_INDICATORS and not a.members:
            ET.SubElement(ms, "EventIndicator", valueReference=str(a.vr))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def build_description(model_identifier: str, c_files: list[str]) -> bytes:
    """sources/buildDescription.xml: the C files to compile, all in sources/ with their
    headers, linked with the math library; no preprocessor definitions are needed."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C11")
    for name in c_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(files, "IncludeDirectory", name=".")
    ET.SubElement(config, "Library", name="m", description="the C math library")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
