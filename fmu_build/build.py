"""Builds the cable FMU for n links: generate, compile, probe, package, validate.

The result is cached under a key of everything that goes into it (sources, table,
generators, n, compiler and flags), so a build with nothing changed is skipped."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from towcable import model
from towcable import fmi
from towcable.fmu_build.c_header import c_header
from towcable.fmu_build.model_description import initial_unknowns, model_description
from towcable.model import VariableTable

CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra"]
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
HEADER_NAME = "towcable_variables.h"
FIRST_GUESS_THETA = 0.5  # rad: a trailing cable, Newton's start for the equilibrium start values


class BuildError(RuntimeError):
    """The FMU could not be built or did not validate."""


def model_identifier(n_links: int) -> str:
    return f"TowCable_n{n_links}"


def cache_dir() -> Path:
    root = os.environ.get("TOWCABLE_CACHE") or os.path.join(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "towcable")
    return Path(root) / "fmus"


def _compiler() -> list[str]:
    return [os.environ.get("CC", "cc")]


def build_key(n_links: int) -> str:
    """Hash of everything the FMU is made from."""
    h = hashlib.sha256()
    h.update(f"n={n_links};flags={' '.join(CFLAGS)};fmpy={fmpy.__version__}".encode())
    try:
        h.update(subprocess.run(_compiler() + ["--version"], capture_output=True, check=True).stdout)
    except (OSError, subprocess.CalledProcessError) as e:
        raise BuildError(f"no working C compiler ({' '.join(_compiler())}): {e}") from e
    files = [model.SOURCE_DIR / f for f in (*model.C_SOURCES, *model.C_HEADERS, "variables.toml", "variables.py")]
    files += sorted(Path(__file__).parent.glob("*.py"))
    files += sorted(Path(fmi.__file__).parent.glob("*.py"))  # the probing runtime shapes the derived data
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _compile(staging: Path, ident: str) -> None:
    out = staging / "binaries" / fmpy.platform / f"{ident}{fmpy.sharedLibraryExtension}"
    out.parent.mkdir(parents=True, exist_ok=True)
    sources = [str(staging / "sources" / s) for s in model.C_SOURCES]
    cmd = _compiler() + CFLAGS + ["-I", str(staging / "sources"), "-o", str(out), *sources, "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling the model failed:\n{' '.join(cmd)}\n{result.stderr}")


def _zip(staging: Path, target: Path) -> None:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(staging.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(staging).as_posix())


def _stage(staging: Path, table: VariableTable, guid: str, ident: str, starts: dict,
           deps: dict, init_deps: dict) -> None:
    src = staging / "sources"
    src.mkdir(parents=True, exist_ok=True)
    for name in (*model.C_SOURCES, *model.C_HEADERS):
        shutil.copy(model.SOURCE_DIR / name, src / name)
    fmi_headers = Path(fmpy.__file__).parent / "c-code"
    for name in FMI_HEADERS:
        shutil.copy(fmi_headers / name, src / name)
    (src / HEADER_NAME).write_text(c_header(table, guid, starts))
    (staging / "modelDescription.xml").write_bytes(
        model_description(table, guid, ident, list(model.C_SOURCES), starts, deps, init_deps))
    _compile(staging, ident)


def build_fmu(n_links: int = 6, out: str | Path | None = None, force: bool = False) -> Path:
    """Path of the FMU for n_links links, building it unless an identical build is cached;
    with `out`, a copy is also placed there."""
    from towcable.fmu_build.structure import continuous_dependencies, initial_dependencies

    table = VariableTable(n_links)
    key = build_key(n_links)
    ident = model_identifier(n_links)
    target = cache_dir() / f"{ident}-{key[:16]}" / f"{ident}.fmu"
    if force or not target.is_file():
        guid = "{" + str(uuid.UUID(key[:32])) + "}"
        with tempfile.TemporaryDirectory(prefix="towcable-build-") as tmp:
            tmp = Path(tmp)
            # Pass 1: an FMU without the derived data, to probe the equilibrium and structure.
            probe = tmp / "probe"
            empty = {v.name: [] for v in table.outputs + table.derivatives}
            guess = {v.name: FIRST_GUESS_THETA for v in table.array("theta")}
            _stage(probe, table, guid, ident, guess, empty, {v.name: [] for v in initial_unknowns(table)})
            _zip(probe, tmp / "probe.fmu")
            with fmi.FMUInstance(tmp / "probe.fmu", "towcable-probe") as fmu:
                fmu.initialize()
                theta = {name: float(x) for name, x in zip(table.state_names, fmu.x0) if name.startswith("theta[")}
                deps = continuous_dependencies(fmu, table)
                init_deps = initial_dependencies(fmu, table)
            final = tmp / "final"
            _stage(final, table, guid, ident, theta, deps, init_deps)
            _zip(final, tmp / f"{ident}.fmu")
            problems = validate_fmu(str(tmp / f"{ident}.fmu"))
            if problems:
                raise BuildError("the FMU does not validate:\n" + "\n".join(problems))
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_suffix(".partial")
            shutil.copy(tmp / f"{ident}.fmu", partial)
            os.replace(partial, target)
    if out is not None:
        out = Path(out)
        if out.is_dir():
            out = out / target.name
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(target, out)
        return out
    return target
