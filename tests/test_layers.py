"""The architecture as the imports show it: every package imports only the layers below
it, never a sibling's private names; the application's groups stand in one order."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"fmi": "fmi", "model": "model", "fmu_build": "fmu_build", "optimizer": "optimizer"}
# Each layer may import those on its left; the CLI, report, replay and the API sit on all.
LAYERS = ("fmi", "model", "fmu_build", "optimizer", "base", "problem", "logs", "planning",
          ("flight", "studies"), "figures", "top")
TOP = {"cli", "report", "replay", "__init__"}


def rank(layer: str) -> int:
    return next(k for k, entry in enumerate(LAYERS) if layer == entry or layer in entry)


def layer_of(path: Path) -> str:
    rel = path.relative_to(ROOT)
    if rel.parts[0] in FOLDERS:
        return rel.parts[0]
    return "top" if len(rel.parts) == 2 and path.stem in TOP else rel.parts[1]


def layer_of_module(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "towcable" or len(parts) < 2:
        return None
    return "top" if parts[1] in TOP else parts[1]


def sources() -> list[Path]:
    files = [p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py")]
    return files + [p for p in (ROOT / "towcable").rglob("*.py")]


def imports(path: Path):
    """(module, names) of every import, at any depth (a function's too)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_module_imports_only_the_layers_below_it_and_no_private_name_of_another_group(path):
    here = layer_of(path)
    for module, names in imports(path):
        there = layer_of_module(module)
        if there is None or there == here:
            continue
        assert rank(there) < rank(here), f"{path.relative_to(ROOT)} ({here}) imports {module} ({there})"
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        assert not private, f"{path.relative_to(ROOT)} imports {module}'s private {', '.join(private)}"


def test_every_group_is_placed_in_the_layers():
    groups = {p.name for p in (ROOT / "towcable").iterdir() if (p / "__init__.py").is_file()}
    placed = {g for entry in LAYERS for g in ((entry,) if isinstance(entry, str) else entry)}
    assert groups - {"schemas", "scenarios"} <= placed
