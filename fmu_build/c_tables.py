"""Generates <model>_tables.h: the field tables of a model's adapter, and compile-time
checks that the model's C layout matches its variable table.

Everything goes by name. For a model whose C name is `spring_mass` (header
spring_mass.h), a parameter feeds the field of its name in SpringMassParams, the field
of an output's name in SpringMassOutputs feeds that output, and its field `xdot` feeds
the state derivatives (a variable's `field`, when the table gives one, names the member
instead, e.g. cable.m_end). The index macros SPRING_MASS_<STATE> and SPRING_MASS_<INPUT> (of
the first element of an array) and the counts SPRING_MASS_NX and SPRING_MASS_NU must
agree with the table's order; a macro takes the argument (n) when its value depends on
the arrays of size "n", as CABLE_OMEGA(n) and CABLE_NX(n) do."""

from __future__ import annotations

import tomllib
from pathlib import Path

from towcable.model import Variable, VariableTable

_FIELD_TYPES = {"Real": "FIELD_REAL", "Integer": "FIELD_INTEGER", "Boolean": "FIELD_BOOLEAN"}
_END = "    {FIELD_REAL, 0, 0, 0} /* end of the table */"


def struct_names(c_name: str) -> tuple[str, str]:
    """The model's parameter and output struct names, e.g. CableParams, CableOutputs."""
    camel = "".join(word.capitalize() for word in c_name.split("_"))
    return f"{camel}Params", f"{camel}Outputs"


def _sized_by_n(table_path: Path) -> set[str]:
    """Names of the table entries with one element per "n"."""
    with open(table_path, "rb") as f:
        raw = tomllib.load(f)
    return {e["name"] for kind in ("state", "input") for e in raw.get(kind, []) if e.get("size") == "n"}


def _entries(table: VariableTable, kind: str) -> list[list[Variable]]:
    """The table entries of a kind in order, each as its scalar variables."""
    entries: dict[str, list[Variable]] = {}
    for v in table.of_kind(kind):
        entries.setdefault(v.base, []).append(v)
    return list(entries.values())


def _count_of(count: int, vtype: str = "Real") -> str:
    return f"{count} {vtype}{'' if count == 1 else 's'}"


def _assert(condition: str, message: str) -> str:
    return f'_Static_assert({condition}, "{message}");'


# the C type the glue keeps each FMI type in (model_adapter.h's Values)
_C_TYPES = {"Real": "double", "Integer": "int", "Boolean": "int"}


def _parameter_rows(table: VariableTable, struct: str, settings: tuple[str, ...]) -> tuple[list[str], list[str]]:
    rows, checks = [], []
    for entry in _entries(table, "parameter"):
        v, count = entry[0], len(entry)
        if v.base in settings or v.glue:
            continue
        member = v.field or v.base
        field = f"(({struct} *)0)->{member}"
        rows.append(f"    {{{_FIELD_TYPES[v.type]}, VR_{v.base}, {count}, offsetof({struct}, {member})}},")
        checks.append(_assert(f"sizeof({field}) == {count} * sizeof({_C_TYPES[v.type]})",
                              f"{struct}.{member} does not hold the {_count_of(count, v.type)} of parameter {v.base} "
                              f"in variables.toml"))
    return rows, checks


def _output_rows(table: VariableTable, struct: str) -> tuple[list[str], list[str]]:
    rows = [f"    {{FIELD_REAL, VR_DERIVATIVES, NX, offsetof({struct}, xdot)}},"]
    checks = [_assert(f"sizeof((({struct} *)0)->xdot) >= NX * sizeof(double)",
                      f"{struct}.xdot cannot hold the derivatives of the {len(table.states)} states in variables.toml")]
    for entry in _entries(table, "output"):
        v, count = entry[0], len(entry)
        if v.type != "Real":
            raise ValueError(f"output {v.base}: outputs must be Real, not {v.type}")
        member = v.field or v.base
        rows.append(f"    {{FIELD_REAL, VR_{v.base}, {count}, offsetof({struct}, {member})}},")
        checks.append(_assert(f"sizeof((({struct} *)0)->{member}) >= {count} * sizeof(double)",
                              f"{struct}.{member} cannot hold the {_count_of(count)} of output {v.base} "
                              "in variables.toml"))
    return rows, checks


def _layout_checks(table: VariableTable, kind: str, prefix: str, count: str, header: str,
                   sized_by_n: set[str]) -> list[str]:
    """The index macro of every entry of a kind, and the count macro, against the table."""
    entries = _entries(table, kind)
    n = table.n

    def macro(name: str, by_n: bool) -> tuple[str, str]:  # (as written in the header, evaluated here)
        return (f"{name}(n)", f"{name}({n})") if by_n else (name, name)

    for_n = f" (n = {n})" if sized_by_n else ""
    shown, value = macro(f"{prefix}_{count}", any(e[0].base in sized_by_n for e in entries))
    total = sum(len(e) for e in entries)
    checks = [_assert(f"{value} == {total}", f"{header}: {shown} is not {total}, the number of {kind}s in "
                                             f"variables.toml{for_n}")]
    index, after_n = 0, False
    for entry in entries:
        v = entry[0]
        shown, value = macro(f"{prefix}_{v.base.upper()}", after_n)
        checks.append(_assert(f"{value} == {index}", f"{header}: {shown} is not {index}, the index of {kind} "
                                                     f"{v.name} in variables.toml{for_n}"))
        index += len(entry)
        after_n = after_n or v.base in sized_by_n
    return checks


def c_tables(table: VariableTable, table_path: Path, c_name: str, settings: tuple[str, ...] = ()) -> str:
    """The header text. `settings` are parameters the adapter reads itself (by their
    VR_ macro) rather than through its parameter struct."""
    unknown = set(settings) - {v.base for v in table.parameters}
    if unknown:
        raise ValueError(f"settings {sorted(unknown)} are not parameters in {table_path}")
    params, outputs = struct_names(c_name)
    prefix, header, guard = c_name.upper(), f"{c_name}.h", f"{c_name.upper()}_TABLES_H"
    param_rows, param_checks = _parameter_rows(table, params, tuple(settings))
    output_rows, output_checks = _output_rows(table, outputs)
    sized_by_n = _sized_by_n(table_path)
    lines = [
        "/* Generated by fmu_build from the model's variables.toml: do not edit.",
        f" * The adapter's tables: the parameters feed the {params} fields of their names,",
        f" * the {outputs} fields feed the outputs of their names (xdot: the derivatives).",
        f" * The checks stop the build when {header} does not lay out the states and inputs",
        " * in the table's order, or a field does not fit its variables. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f'#include "{header}"',
        "",
        "#include <stddef.h>",
        "",
        f"/* Parameters -> {params}" + (f"; read by the adapter itself: {', '.join(settings)}" if settings else "")
        + " */",
        f"static const FieldMap {prefix}_PARAMETERS[] = {{", *param_rows, _END, "};",
        "",
        f"/* {outputs} -> derivatives and outputs */",
        f"static const FieldMap {prefix}_OUTPUTS[] = {{", *output_rows, _END, "};",
        "",
        *param_checks,
        *output_checks,
        "",
        f"/* {header} lays out the states and inputs in the table's order. */",
        *_layout_checks(table, "state", prefix, "NX", header, sized_by_n),
        *_layout_checks(table, "input", prefix, "NU", header, sized_by_n),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)
