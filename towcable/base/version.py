"""The package's version, in one place: pyproject.toml and the run logs read it here."""

VERSION = "0.1.0"
