"""The cable model: its C sources and the table that describes its variables; and the
model-agnostic FMI glue (2.0 and 3.0) that fmu_build compiles with any model."""

from pathlib import Path

from towcable.model.variables import TABLE_PATH, Variable, VariableTable

SOURCE_DIR = Path(__file__).parent
"""Folder with the C sources and variables.toml."""

SHARED_GLUE_SOURCES = ("glue.c", "glue_jacobian.c", "glue_solver.c")
GLUE_SOURCES = ("fmi2.c", "fmi2_cosim.c", *SHARED_GLUE_SOURCES)
GLUE_HEADERS = ("model_adapter.h", "glue.h", "fmi2_front.h")
"""The generic FMI glue: its FMI 2.0 front (common and Model Exchange; Co-Simulation) on
the shared instance, Jacobian and embedded solver, and the adapter contract a model
implements for it."""
FMI3_GLUE_SOURCES = ("fmi3.c", *SHARED_GLUE_SOURCES)
FMI3_GLUE_HEADERS = ("model_adapter.h", "glue.h")
"""The same glue behind its FMI 3.0 front, which replaces the 2.0 one in a 3.0 FMU."""

C_SOURCES = ("cable.c", "cable_adapter.c", *GLUE_SOURCES)
C_HEADERS = ("cable.h", "cable_loads.h", "damped_newton.h", "dense_lu.h", "dual.h", "cable_equations.inc",
             "adapter_evaluate.inc", "adapter_targets.inc", *GLUE_HEADERS)
"""Everything the cable FMU is compiled from, besides the headers fmu_build generates: the
sources compiled, and the headers and templates (.inc) they include."""

ELASTIC_DIR = SOURCE_DIR / "elastic"
ELASTIC_TABLE_PATH = ELASTIC_DIR / "variables.toml"
ELASTIC_SOURCES = (ELASTIC_DIR / "elastic.c", ELASTIC_DIR / "elastic_adapter.c", SOURCE_DIR / "cable.c",
                   *(SOURCE_DIR / f for f in GLUE_SOURCES))
ELASTIC_HEADERS = (*(ELASTIC_DIR / f for f in ("elastic.h", "elastic_laws.h", "elastic_adapter.inc")),
                   *(SOURCE_DIR / f for f in C_HEADERS))
"""The elastic variant: its own equations and table on the rigid model's loads and parameters."""

CABLE3D_DIR = SOURCE_DIR / "cable3d"
CABLE3D_TABLE_PATH = CABLE3D_DIR / "variables.toml"
CABLE3D_SOURCES = (CABLE3D_DIR / "cable3d.c", CABLE3D_DIR / "cable3d_adapter.c", SOURCE_DIR / "cable.c",
                   *(SOURCE_DIR / f for f in GLUE_SOURCES))
CABLE3D_HEADERS = (*(CABLE3D_DIR / f for f in ("cable3d.h", "cable3d_equations.inc", "cable3d_loads.h", "dvec3.h",
                                                "aircraft.h", "aircraft_cable3d.h")),
                   *(SOURCE_DIR / f for f in C_HEADERS))
"""The three-dimensional variant: its own equations and table on the planar model's loads
and parameters (cable.c checks those); its FMU's tow point flown by an aircraft's flight
path (aircraft_cable3d.h)."""

ELASTIC3D_DIR = SOURCE_DIR / "elastic3d"
ELASTIC3D_TABLE_PATH = ELASTIC3D_DIR / "variables.toml"
ELASTIC3D_SOURCES = (ELASTIC3D_DIR / "elastic3d.c", ELASTIC3D_DIR / "elastic3d_adapter.c", CABLE3D_DIR / "cable3d.c",
                     SOURCE_DIR / "cable.c", *(SOURCE_DIR / f for f in GLUE_SOURCES))
ELASTIC3D_HEADERS = (ELASTIC3D_DIR / "elastic3d.h",
                     *(ELASTIC_DIR / f for f in ("elastic.h", "elastic_laws.h", "elastic_adapter.inc")),
                     *(CABLE3D_DIR / f for f in ("cable3d.h", "cable3d_equations.inc", "cable3d_loads.h", "dvec3.h")),
                     *(SOURCE_DIR / f for f in C_HEADERS))
"""The elastic line in three dimensions: the planar elastic laws on the 3-D model's loads,
its equilibrium from the rigid 3-D one's (cable3d.c)."""
ELASTIC3D_SETTINGS = ("start_at_equilibrium", "field_n", "field_x", "field_u", "field_v", "field_w")
"""Parameters the 3-D elastic adapter reads itself: its initialization, and the field by reference."""
CABLE3D_SETTINGS = ("start_at_equilibrium", "target_n", "target_x", "target_y", "target_h", "target_m",
                    "target_impulsive", "capture_radius")
"""Parameters the 3-D adapter reads itself: its initialization, and the targets in space."""

ADAPTER_SETTINGS = ("start_at_equilibrium", "target_n", "target_x", "target_h", "target_m", "target_impulsive",
                    "capture_radius")
"""Parameters the cable adapter reads itself rather than as CableParams fields: its
initialization, and the targets it captures at its events."""

__all__ = ["SOURCE_DIR", "TABLE_PATH", "ELASTIC_DIR", "ELASTIC_TABLE_PATH", "ELASTIC_SOURCES", "ELASTIC_HEADERS",
           "CABLE3D_DIR", "CABLE3D_TABLE_PATH", "CABLE3D_SOURCES", "CABLE3D_HEADERS", "CABLE3D_SETTINGS",
           "ELASTIC3D_DIR", "ELASTIC3D_TABLE_PATH", "ELASTIC3D_SOURCES", "ELASTIC3D_HEADERS", "ELASTIC3D_SETTINGS",
           "GLUE_SOURCES", "GLUE_HEADERS", "FMI3_GLUE_SOURCES", "FMI3_GLUE_HEADERS", "SHARED_GLUE_SOURCES", "C_SOURCES", "C_HEADERS",
           "ADAPTER_SETTINGS", "Variable", "VariableTable"]
