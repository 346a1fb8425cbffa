"""An FMI 3.0 model description seen as FMI 2.0 declares variables: every element of an
array a scalar, named as FMI 2.0 names it (x[2], der(x[2])), with a value reference of
its own, each type's scalars counted in declaration order (the independent variable left
out), and the dependencies of the structure on whole arrays expanded to their elements.
The rest of the runtime, and whatever runs on it, sees one kind of FMU."""

from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}  # the types the runtime moves


@dataclass(eq=False)
class ScalarVariable:
    """One scalar: FMI 2.0's view of it, and where it sits in its FMI 3.0 variable."""

    name: str
    valueReference: int  # FMI 2.0's: unique within its type
    type: str  # Real | Integer | Boolean
    causality: str
    variability: str
    start: str | None
    nominal: float | None
    declared: int  # the FMI 3.0 variable's value reference
    element: int  # 0-based, in it
    size: int  # of it
    derivative: "ScalarVariable | None" = None


@dataclass(eq=False)
class Unknown:
    variable: ScalarVariable
    dependencies: list[ScalarVariable] | None  # None: on every known


@dataclass(eq=False)
class ScalarView:
    """What the runtime reads of a model description, as fmpy gives it for FMI 2.0."""

    fmiVersion: str
    guid: str
    modelExchange: object  # fmpy's, for its modelIdentifier
    numberOfEventIndicators: int
    provides_directional_derivatives: bool
    modelVariables: list[ScalarVariable] = field(default_factory=list)
    derivatives: list[Unknown] = field(default_factory=list)
    outputs: list[Unknown] = field(default_factory=list)


def _element_name(name: str, index: int) -> str:
    if name.startswith("der(") and name.endswith(")"):
        return f"der({name[4:-1]}[{index}])"
    return f"{name}[{index}]"


def _size(v) -> int:
    if not v.dimensions:
        return 1
    if len(v.dimensions) > 1 or v.dimensions[0].start is None:
        raise ValueError(f"{v.name}: only arrays of one dimension of a fixed size are supported")
    return int(v.dimensions[0].start)


def _provides_directional_derivatives(path: Path) -> bool:
    """The Model-Exchange element's own attribute (FMI 3.0 spells it in the plural)."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    me = root.find("ModelExchange")
    return me is not None and me.get("providesDirectionalDerivatives") == "true"


def scalar_view(md, path: str | Path) -> ScalarView:
    """The FMI 3.0 model description md (fmpy's, of the FMU at path) as scalars."""
    counters: dict[str, int] = {}
    scalars: dict[int, list[ScalarVariable]] = {}  # by FMI 3.0 value reference
    view = ScalarView(md.fmiVersion, md.guid, md.modelExchange, md.numberOfEventIndicators,
                      _provides_directional_derivatives(Path(path)))
    for v in md.modelVariables:
        if v.causality == "independent":
            continue
        kind = TYPES.get(v.type, v.type)
        size = _size(v)
        starts = v.start.split() if isinstance(v.start, str) and size > 1 else [v.start] * size
        made = []
        for i in range(size):
            made.append(ScalarVariable(
                name=v.name if not v.dimensions else _element_name(v.name, i + 1),
                valueReference=counters.setdefault(kind, 0), type=kind, causality=v.causality,
                variability=v.variability, start=starts[i] if i < len(starts) else None,
                nominal=v.nominal, declared=v.valueReference, element=i, size=size))
            counters[kind] += 1
        scalars[v.valueReference] = made
        view.modelVariables.extend(made)
    for v in md.modelVariables:
        if v.derivative is not None:
            for element, state in zip(scalars[v.valueReference], scalars[v.derivative.valueReference]):
                element.derivative = state

    def expanded(unknowns) -> list[Unknown]:
        return [Unknown(s, None if u.dependencies is None
                        else [d for dep in u.dependencies for d in scalars[dep.valueReference]])
                for u in unknowns for s in scalars[u.variable.valueReference]]

    view.derivatives = expanded(md.derivatives)
    view.outputs = expanded(md.outputs)
    return view
