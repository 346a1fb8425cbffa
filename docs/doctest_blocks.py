"""A griffe extension for the API pages: a docstring's doctest lines (`>>>`, `...` and
their output, up to a blank line) shown as a Python console block, not read as Markdown
(where `x[0]["key"]` would be a reference link)."""

from __future__ import annotations

from typing import Any

import griffe


def fenced(text: str) -> str:
    """The docstring with each run of doctest lines between ```pycon fences."""
    out: list[str] = []
    inside = False
    for line in text.split("\n"):
        if not inside and line.startswith(">>>"):
            out.append("```pycon")
            inside = True
        elif inside and not line.strip():
            out.append("```")
            inside = False
        out.append(line)
    return "\n".join(out + (["```"] if inside else []))


class DoctestBlocks(griffe.Extension):
    """Fences the doctests of every object's docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None and ">>>" in obj.docstring.value:
            obj.docstring.value = fenced(obj.docstring.value)
