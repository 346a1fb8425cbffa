"""The model's variables, expanded from variables.toml for a given number of links.

Everything that names a variable (modelDescription.xml, the generated C header,
the Python wrappers) goes through VariableTable, so the names, value references,
units and ranges are written down once, in variables.toml."""

from __future__ import annotations

import functools
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

TABLE_PATH = Path(__file__).with_name("variables.toml")
GLUE_TABLE_PATH = Path(__file__).with_name("glue_variables.toml")
"""The FMI glue's own variables, appended to every model's."""

# Unit of the time derivative of a state, by the state's unit.
_DERIVATIVE_UNITS = {"m": "m/s", "m/s": "m/s2", "rad": "rad/s", "rad/s": "rad/s2"}
_RANGE = re.compile(r"^\s*([\[(])\s*(\S+)\s*,\s*(\S+)\s*([\])])\s*$")


@dataclass(frozen=True)
class Range:
    """An interval of allowed values; open ends are excluded."""

    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = True
    upper_open: bool = True

    @classmethod
    def parse(cls, text: str | None) -> "Range":
        if text is None:
            return cls()
        m = _RANGE.match(text)
        if not m:
            raise ValueError(f"bad range {text!r}: expected interval notation like '(0, inf)'")
        return cls(float(m.group(2)), float(m.group(3)), m.group(1) == "(", m.group(4) == ")")

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        above = value > self.lower if self.lower_open else value >= self.lower
        below = value < self.upper if self.upper_open else value <= self.upper
        return above and below

    def __str__(self) -> str:
        def end(v: float) -> str:
            return "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:g}"

        return f"{'(' if self.lower_open else '['}{end(self.lower)}, {end(self.upper)}{')' if self.upper_open else ']'}"


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU."""

    name: str  # FMI name, e.g. "theta[3]" or "der(l1)"
    base: str  # table entry it comes from, e.g. "theta"
    index: int | None  # 1-based array index, None for scalars
    kind: str  # parameter | state | derivative | input | output | discrete
    type: str  # Real | Integer | Boolean
    vr: int  # value reference, unique within its type
    unit: str | None
    description: str
    start: float | int | bool | None
    range: Range
    tunable: bool = False
    nominal: float = 1.0
    state: str | None = None  # for a derivative: the state it belongs to
    plan_range: Range | None = None  # narrower range a scenario may plan in (None: range)
    plan_why: str = ""  # why plan_range is what it is
    field: str = ""  # the C member that holds it in the model's struct ("" for its base name)
    glue: bool = False  # the FMI glue's own (GLUE_TABLE_PATH), not the model's

    @property
    def scenario_range(self) -> Range:
        """The range a scenario value of this variable must lie in."""
        return self.plan_range or self.range

    @property
    def causality(self) -> str:
        return {"parameter": "parameter", "input": "input", "output": "output"}.get(self.kind, "local")

    @property
    def variability(self) -> str:
        if self.kind == "parameter":
            return "tunable" if self.tunable else "fixed"
        return "discrete" if self.kind == "discrete" else "continuous"


def _described(description: str, index: int | None, element: str, count: int | None) -> str:
    """An array element's description names its element, so no two variables share one."""
    return description if index is None else f"{description} ({element} {index} of {count})"


@functools.lru_cache(maxsize=8)
def _parsed(table_path: Path, mtime_ns: int) -> dict:
    """The table file parsed, once per version of it (read only by VariableTable)."""
    with open(table_path, "rb") as f:
        return tomllib.load(f)


def _shared_tables(model: dict) -> list[dict]:
    """The tables a model takes parameters from (`parameters_from`): each {table (a path
    relative to its own), field (the struct member that holds them), excluded, only}: a
    variant of models shares their parameters, each described once."""
    return model.get("parameters_from", [])


def _parameter_entries(raw: dict, table_path: Path) -> list[tuple[dict, str]]:
    """The parameters a table takes from others (_shared_tables): each table's own, less
    its `excluded` (or only its `only`), with the struct member that holds them (`field`)."""
    entries = []
    for shared in _shared_tables(raw["model"]):
        source = (table_path.parent / shared["table"]).resolve()
        own = _parsed(source, source.stat().st_mtime_ns)["parameter"]
        names = {e["name"] for e in own}
        excluded, only = set(shared.get("excluded", [])), shared.get("only")
        unknown = (excluded | set(only or ())) - names
        if unknown:
            raise ValueError(f"{table_path}: {sorted(unknown)} are not parameters of {source}")
        entries += [(e, shared.get("field", "")) for e in own
                    if e["name"] not in excluded and (only is None or e["name"] in only)]
    return entries


def _shared_paths(raw: dict, table_path: Path) -> tuple[Path, ...]:
    """The table files a table takes parameters from."""
    return tuple((table_path.parent / shared["table"]).resolve() for shared in _shared_tables(raw["model"]))


def _output_field(entry: dict, model: dict) -> str:
    """The C member of the model's outputs struct that holds an output: the entry's
    `field`, else its name in the member `outputs_field` of the table's [model] (a model
    around another's outputs keeps them whole there), else its name ("")."""
    if "field" in entry:
        return entry["field"]
    return f"{model['outputs_field']}.{entry['name']}" if "outputs_field" in model else ""


def _max_n(raw: dict, table_path: Path) -> int | None:
    """The most elements an array of size "n" may have: the table's `max_n`, else that of the
    first table it takes parameters from, else None (no limit)."""
    model = raw["model"]
    sources = _shared_paths(raw, table_path)
    if "max_n" in model or not sources:
        return model.get("max_n")
    return _max_n(_parsed(sources[0], sources[0].stat().st_mtime_ns), sources[0])


class VariableTable:
    """The variables of the model built for n links, in modelDescription order."""

    def __init__(self, n: int, table_path: Path = TABLE_PATH):
        raw = _parsed(Path(table_path), Path(table_path).stat().st_mtime_ns)
        self.max_n = _max_n(raw, Path(table_path))  # the most links the model may have (None: no limit)
        if not (1 <= n and (self.max_n is None or n <= self.max_n)):
            raise ValueError(f"n_links = {n}: the number of links must be in [1, {self.max_n or 'inf'}]")
        self.n = n
        inherited = _parameter_entries(raw, Path(table_path))
        # the table files the variables come from
        self.source_paths = (Path(table_path), *_shared_paths(raw, Path(table_path)), GLUE_TABLE_PATH)
        self.model = raw["model"]
        counters = {"Real": 0, "Integer": 0, "Boolean": 0}
        variables: list[Variable] = []

        def add(entry: dict, kind: str, **extra) -> list[Variable]:
            vtype = entry.get("type", "Real")
            size = entry.get("size")
            count = n if size == "n" else size
            indices = [None] if count is None else list(range(1, count + 1))
            made = []
            for i in indices:
                name = entry["name"] if i is None else f"{entry['name']}[{i}]"
                start = entry.get("start")
                made.append(
                    Variable(
                        name=name, base=entry["name"], index=i, kind=kind, type=vtype,
                        vr=counters[vtype], unit=entry.get("unit"),
                        description=_described(entry["description"], i, "link" if size == "n" else "entry", count),
                        start=start,
                        range=Range.parse(entry.get("range")),
                        tunable=entry.get("variability") == "tunable",
                        nominal=float(entry.get("nominal", 1.0)),
                        plan_range=Range.parse(entry["plan_range"]) if "plan_range" in entry else None,
                        plan_why=entry.get("plan_why", ""), **extra,
                    )
                )
                counters[vtype] += 1
            variables.extend(made)
            return made

        for entry, field in inherited:
            add(entry, "parameter", **({"field": f"{field}.{entry['name']}"} if field else {}))
        for entry in raw.get("parameter", []):
            add(entry, "parameter")
        states = [v for entry in raw["state"] for v in add(entry, "state")]
        for s in states:
            add(
                {
                    "name": f"der({s.name})", "unit": _DERIVATIVE_UNITS[s.unit],
                    "description": f"Time derivative of {s.name}",
                },
                "derivative", state=s.name,
            )
        for entry in raw["input"]:
            add(entry, "input")
        for entry in raw["output"]:
            add(entry, "output", field=_output_field(entry, self.model))
        for entry in raw.get("discrete", []):
            add(entry, "discrete")
        for entry in _parsed(GLUE_TABLE_PATH, GLUE_TABLE_PATH.stat().st_mtime_ns)["parameter"]:
            add(entry, "parameter", glue=True)

        self.variables = variables
        self.by_name = {v.name: v for v in variables}
        self.counts = dict(counters)

    def of_kind(self, kind: str) -> list[Variable]:
        return [v for v in self.variables if v.kind == kind]

    @property
    def states(self) -> list[Variable]:
        return self.of_kind("state")

    @property
    def derivatives(self) -> list[Variable]:
        return self.of_kind("derivative")

    @property
    def inputs(self) -> list[Variable]:
        return self.of_kind("input")

    @property
    def outputs(self) -> list[Variable]:
        return self.of_kind("output")

    @property
    def event_indicators(self) -> int:
        """Number of the model's event indicators."""
        return int(self.model.get("event_indicators", 0))

    @property
    def parameters(self) -> list[Variable]:
        return self.of_kind("parameter")

    @property
    def state_names(self) -> list[str]:
        return [v.name for v in self.states]

    def __getitem__(self, name: str) -> Variable:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"the model has no variable {name!r}") from None

    def vr(self, name: str) -> int:
        return self[name].vr

    def array(self, base: str) -> list[Variable]:
        """The scalar variables of a table entry, in index order."""
        return [v for v in self.variables if v.base == base]

    def array_size(self, base: str) -> int:
        """How many scalars the table entry `base` has (n for one of size "n"), e.g. the
        points of a wind table."""
        size = len(self.array(base))
        if not size:
            raise KeyError(f"the model has no variable {base!r}")
        return size
