"""The cable model: its C sources and the table that describes its variables."""

from pathlib import Path

from towcable.model.variables import Variable, VariableTable

SOURCE_DIR = Path(__file__).parent
"""Folder with the C sources (cable.c physics, fmi2.c FMI glue) and variables.toml."""

C_SOURCES = ("cable.c", "fmi2.c")
C_HEADERS = ("cable.h", "dual.h")

__all__ = ["SOURCE_DIR", "C_SOURCES", "C_HEADERS", "Variable", "VariableTable"]
