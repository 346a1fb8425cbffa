"""Builds the cable FMUs for n links on the generic build (package.py), with what only
the cable needs: a probe with every wind profile active, and the towed equilibrium as
the start values (the angles theta of the rigid-link model, theta and phi of its
three-dimensional variant; the positions and velocities of the elastic one's masses)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from towcable import model
from towcable.fmi import FMUInstance
from towcable.fmu_build.package import BuildError, Initialization, ModelSources, build, source_key
from towcable.fmu_build.structure import Probe
from towcable.model import VariableTable

__all__ = ["BuildError", "build_cable3d_fmu", "build_elastic3d_fmu", "build_elastic_fmu", "build_fmu", "build_key", "model_identifier"]

DEFAULT_CABLE_M = 600.0  # the elastic FMU's longest default cable (the paper's): see default_link_length
FIRST_GUESS_THETA = 0.5  # rad: a trailing cable, Newton's start for the equilibrium start values

# Every wind profile active over the whole cable, so that x-dependence shows, and a
# capture mass, so that the capture outputs' dependencies show.
PROBE_PARAMETERS = {
    "m_capture": 50.0,
    "wind_speed": 2.0, "wind_pulse_A": 4.0, "wind_pulse_x0": -3000.0, "wind_pulse_x1": 5000.0,
    "wind_table_n": 5,
    **{f"wind_table_x[{i + 1}]": x for i, x in enumerate([-3000.0, -1000.0, 0.0, 1000.0, 3000.0])},
    **{f"wind_table_v[{i + 1}]": v for i, v in enumerate([1.0, -2.0, 3.0, -1.0, 2.0])},
}


def _cable_point(rng: np.random.Generator, fmu: FMUInstance) -> tuple[np.ndarray, np.ndarray]:
    """A moving, swinging, reeling cable somewhere along the wind profiles."""
    n = (fmu.nx - 6) // 2
    x = fmu.x0.copy()
    x[0] += rng.uniform(-500.0, 500.0)
    x[2:4] += rng.uniform(-5.0, 5.0, 2)
    x[4:4 + n] += rng.uniform(-0.3, 0.3, n)
    x[4 + n:4 + 2 * n] = rng.uniform(-0.1, 0.1, n)
    x[4 + 2 * n] = rng.uniform(50.0, 150.0)
    x[5 + 2 * n] = rng.uniform(-3.0, 3.0)
    return x, rng.uniform(-1.0, 1.0, fmu.nu)


# A reeling cable (l1_dot != 0) at initialization, so that no reel-rate term hides.
CABLE_PROBE = Probe(parameters=PROBE_PARAMETERS, starts={"l1_dot": 0.5}, sample=_cable_point)


def model_identifier(n_links: int) -> str:
    return f"TowCable_n{n_links}"


def cable_sources(n_links: int, directional_derivatives: bool = True) -> ModelSources:
    table = VariableTable(n_links)  # checks n_links
    return ModelSources(
        c_name="cable", table_path=model.TABLE_PATH,
        c_files=tuple(model.SOURCE_DIR / f for f in model.C_SOURCES),
        h_files=tuple(model.SOURCE_DIR / f for f in model.C_HEADERS),
        n=n_links, settings=model.ADAPTER_SETTINGS,
        description=f"{table.model['description']}; {n_links} links",
        directional_derivatives=directional_derivatives,
    )


def cable_initialization(n_links: int) -> Initialization:
    """Newton starts from a trailing cable; the solved angles become theta's start values."""
    theta = [v.name for v in VariableTable(n_links).array("theta")]

    def solved(fmu: FMUInstance) -> dict:
        return {name: float(x) for name, x in zip(fmu.state_names, fmu.x0) if name in theta}

    return Initialization(guesses={name: FIRST_GUESS_THETA for name in theta}, computed=solved)


def build_key(n_links: int, directional_derivatives: bool = True, fmi_version: int = 2) -> str:
    """Hash of everything the cable FMU for n_links is made from."""
    return source_key(cable_sources(n_links, directional_derivatives).for_fmi(fmi_version), model_identifier(n_links))


def build_fmu(n_links: int = 6, out: str | Path | None = None, force: bool = False, *,
              directional_derivatives: bool = True, fmi_version: int = 2) -> Path:
    """Path of the FMU for n_links links, building it unless an identical build is cached;
    with `out`, a copy is also placed there. With directional_derivatives=False the FMU
    declares providesDirectionalDerivative="false" and refuses them, so that importers'
    finite-difference fallbacks can be tested; it is cached apart from the other. With
    fmi_version=3, an FMI 3.0 FMU of the same model (arrays, adjoint derivatives)."""
    if fmi_version != 2 and not directional_derivatives:
        raise ValueError("an FMU without directional derivatives is built for FMI 2.0 only")
    return build(cable_sources(n_links, directional_derivatives).for_fmi(fmi_version), model_identifier(n_links),
                 CABLE_PROBE, cable_initialization(n_links), out, force)


ELASTIC_SETTINGS = ("start_at_equilibrium", "field_n", "field_x", "field_u", "field_w")


def default_link_length(n_links: int) -> float:
    """The elastic FMU's default length of links 2..n, m: the table's, or for more links
    than the default cable of DEFAULT_CABLE_M holds at that length, its share of it (a
    cable longer than the tow altitude has no towed equilibrium to start from)."""
    table = VariableTable(n_links, model.ELASTIC_TABLE_PATH)
    if n_links == 1:
        return table["l"].start
    return min(table["l"].start, (DEFAULT_CABLE_M - table["l1"].start) / (n_links - 1))


def _elastic_probe(n_links: int) -> Probe:
    return Probe(parameters={**{k: v for k, v in PROBE_PARAMETERS.items() if k != "m_capture"},
                             "l": default_link_length(n_links), "shear_law": 1, "shear_u_ref": 3.0},
                 starts={"l1_dot": 0.5})  # the shear on, so that its altitude dependence shows


def elastic_sources(n_links: int) -> ModelSources:
    table = VariableTable(n_links, model.ELASTIC_TABLE_PATH)
    return ModelSources(c_name="elastic", table_path=model.ELASTIC_TABLE_PATH, c_files=model.ELASTIC_SOURCES,
                        h_files=model.ELASTIC_HEADERS, n=n_links, settings=ELASTIC_SETTINGS,
                        description=f"{table.model['description']}; {n_links} links")


def _elastic_equilibrium(n_links: int) -> Initialization:
    """Newton starts from the unstretched cable trailing straight at FIRST_GUESS_THETA from
    the default tow point; the solved positions and velocities become the start values."""
    table = VariableTable(n_links, model.ELASTIC_TABLE_PATH)
    start = {v.name: v.start for v in table.states}
    link = default_link_length(n_links)
    lengths = np.full(n_links, link)
    lengths[0] = start["l1"]
    reach = np.cumsum(lengths)
    guesses = {"l": float(link)}
    for j in range(n_links):
        guesses[f"x[{j + 1}]"] = start["x_a"] - reach[j] * np.sin(FIRST_GUESS_THETA)
        guesses[f"h[{j + 1}]"] = start["h_a"] - reach[j] * np.cos(FIRST_GUESS_THETA)
        guesses[f"vx[{j + 1}]"] = start["vx_a"]
        guesses[f"vh[{j + 1}]"] = start["vh_a"]
    solved_names = set(guesses)

    def solved(fmu: FMUInstance) -> dict:
        return {name: float(x) for name, x in zip(fmu.state_names, fmu.x0) if name in solved_names}

    return Initialization(guesses=guesses, computed=solved)


def elastic_model_identifier(n_links: int) -> str:
    return f"TowCableElastic_n{n_links}"


def build_elastic_fmu(n_links: int = 6, out: str | Path | None = None, force: bool = False, *,
                      fmi_version: int = 2) -> Path:
    """Path of the elastic cable FMU for n_links links, built unless cached (see build_fmu)."""
    return build(elastic_sources(n_links).for_fmi(fmi_version), elastic_model_identifier(n_links),
                 _elastic_probe(n_links), _elastic_equilibrium(n_links), out, force)


def _cable3d_point(rng: np.random.Generator, fmu: FMUInstance) -> tuple[np.ndarray, np.ndarray]:
    """A cable moving in space, swinging both ways and reeling, somewhere along the wind
    profiles; the aircraft off the track's direction, climbing or sinking, and turning."""
    n = (fmu.nx - 8) // 4
    x = fmu.x0.copy()
    x[0:2] += rng.uniform(-500.0, 500.0, 2)
    x[3] += rng.uniform(-5.0, 5.0)  # V_a, m/s
    x[4] = rng.uniform(-0.5, 0.5)  # psi_a, rad
    x[5] += rng.uniform(-5.0, 5.0)  # vh_a, m/s
    x[6:6 + 2 * n] += rng.uniform(-0.3, 0.3, 2 * n)
    x[6 + 2 * n:6 + 4 * n] = rng.uniform(-0.1, 0.1, 2 * n)
    x[6 + 4 * n] = rng.uniform(50.0, 150.0)
    x[7 + 4 * n] = rng.uniform(-3.0, 3.0)
    return x, rng.uniform(-1.0, 1.0, fmu.nu)


# The planar probe's winds and capture mass with the cross-track and vertical winds on too,
# constant and tabulated over the same points.
CABLE3D_PROBE = Probe(parameters={
    **PROBE_PARAMETERS, "wind_cross": 1.5, "wind_vertical": -0.5,
    **{f"wind_table_cross[{i + 1}]": v for i, v in enumerate([0.5, -1.0, 2.0, 1.0, -0.5])},
    **{f"wind_table_vertical[{i + 1}]": v for i, v in enumerate([-0.3, 0.2, 0.4, -0.1, 0.3])},
}, starts={"l1_dot": 0.5}, sample=_cable3d_point)


def cable3d_model_identifier(n_links: int) -> str:
    return f"TowCable3D_n{n_links}"


def cable3d_sources(n_links: int) -> ModelSources:
    table = VariableTable(n_links, model.CABLE3D_TABLE_PATH)  # checks n_links
    return ModelSources(c_name="aircraft_cable3d", table_path=model.CABLE3D_TABLE_PATH, c_files=model.CABLE3D_SOURCES,
                        h_files=model.CABLE3D_HEADERS, n=n_links, settings=model.CABLE3D_SETTINGS,
                        description=f"{table.model['description']}; {n_links} links")


def cable3d_initialization(n_links: int) -> Initialization:
    """Newton starts from a trailing cable in the vertical plane (theta FIRST_GUESS_THETA,
    phi 0); the solved angles become the start values of theta and phi."""
    table = VariableTable(n_links, model.CABLE3D_TABLE_PATH)
    theta = [v.name for v in table.array("theta")]
    angles = {*theta, *(v.name for v in table.array("phi"))}

    def solved(fmu: FMUInstance) -> dict:
        return {name: float(x) for name, x in zip(fmu.state_names, fmu.x0) if name in angles}

    return Initialization(guesses={name: FIRST_GUESS_THETA for name in theta}, computed=solved)


def build_cable3d_fmu(n_links: int = 6, out: str | Path | None = None, force: bool = False, *,
                      fmi_version: int = 2) -> Path:
    """Path of the three-dimensional cable FMU for n_links links, built unless cached (see build_fmu)."""
    return build(cable3d_sources(n_links).for_fmi(fmi_version), cable3d_model_identifier(n_links), CABLE3D_PROBE,
                 cable3d_initialization(n_links), out, force)


def elastic3d_model_identifier(n_links: int) -> str:
    return f"TowCableElastic3D_n{n_links}"


def elastic3d_sources(n_links: int) -> ModelSources:
    table = VariableTable(n_links, model.ELASTIC3D_TABLE_PATH)  # checks n_links
    return ModelSources(c_name="elastic3d", table_path=model.ELASTIC3D_TABLE_PATH, c_files=model.ELASTIC3D_SOURCES,
                        h_files=model.ELASTIC3D_HEADERS, n=n_links, settings=model.ELASTIC3D_SETTINGS,
                        description=f"{table.model['description']}; {n_links} links")


# The 3-D probe's winds without its capture, the shear on (as the planar elastic probe's).
ELASTIC3D_PROBE_PARAMETERS = {**{k: v for k, v in CABLE3D_PROBE.parameters.items() if k != "m_capture"},
                              "shear_law": 1, "shear_u_ref": 3.0}


def _elastic3d_equilibrium(n_links: int) -> Initialization:
    """Newton starts from the unstretched cable trailing straight at FIRST_GUESS_THETA from
    the default tow point in its vertical plane; the solved positions and velocities become
    the start values."""
    start = {v.name: v.start for v in VariableTable(n_links, model.ELASTIC3D_TABLE_PATH).states}
    link = default_link_length(n_links)
    reach = np.cumsum(np.concatenate([[start["l1"]], np.full(n_links - 1, link)]))
    guesses = {"l": float(link)}
    for j in range(n_links):
        guesses.update({f"x[{j + 1}]": start["x_a"] - reach[j] * np.sin(FIRST_GUESS_THETA), f"y[{j + 1}]": start["y_a"],
                        f"h[{j + 1}]": start["h_a"] - reach[j] * np.cos(FIRST_GUESS_THETA),
                        f"vx[{j + 1}]": start["vx_a"], f"vy[{j + 1}]": start["vy_a"], f"vh[{j + 1}]": start["vh_a"]})
    solved_names = set(guesses)

    def solved(fmu: FMUInstance) -> dict:
        return {name: float(x) for name, x in zip(fmu.state_names, fmu.x0) if name in solved_names}

    return Initialization(guesses=guesses, computed=solved)


def build_elastic3d_fmu(n_links: int = 6, out: str | Path | None = None, force: bool = False, *,
                        fmi_version: int = 2) -> Path:
    """Path of the three-dimensional elastic cable FMU for n_links links, built unless
    cached (see build_fmu)."""
    probe = Probe(parameters={**ELASTIC3D_PROBE_PARAMETERS, "l": default_link_length(n_links)},
                  starts={"l1_dot": 0.5})
    return build(elastic3d_sources(n_links).for_fmi(fmi_version), elastic3d_model_identifier(n_links), probe,
                 _elastic3d_equilibrium(n_links), out, force)
