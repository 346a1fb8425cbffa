"""Builds an FMI 2.0 or 3.0 FMU (Model Exchange and Co-Simulation) for any model behind
the generic FMI glue: generate, compile, probe, package, validate.

A model is a folder with its variables.toml and its C sources: a header <name>.h with
the parameter and output structs and the layout macros (see c_tables.py), the model
itself and an adapter implementing model_adapter.h. The glue (model/glue.h, behind its
FMI 2.0 or 3.0 front) and the generated headers are added here. A 3.0 FMU is probed as
its 2.0 build is (the same model and arithmetic), so both declare the same structure.
The result is cached under a key of everything that goes into it (sources, table,
generators, compiler and flags), so a build with nothing changed is skipped; the derived
data probed are cached beside the 2.0 build, so that the other version's build of the
same model reuses them."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import uuid
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterator

import fmpy
from fmpy.model_description import ValidationError

from towcable import fmi, model
from towcable.fmi.compiled import (CFLAGS, DOPRI5_HEADER, FMI_HEADER_DIR, VECTOR_CLONES_HEADER, cache_folder, cache_root,
                                 compiler, compiler_version)
from towcable.fmu_build.arrays import array_variables
from towcable.fmu_build.c_header import c_header, c_sizes
from towcable.fmu_build.c_tables import c_tables
from towcable.fmu_build.model_description import initial_unknowns, model_description
from towcable.fmu_build.model_description3 import build_description, model_description3
from towcable.fmu_build.structure import Probe, continuous_dependencies, initial_dependencies
from towcable.model import VariableTable

# the FMU's: it exports its fmi2 functions only (fmi2Functions.h declares them FMI2_Export), so that
# FMUs of different sizes loaded into one process, even with RTLD_GLOBAL, never bind to each other's
# model functions; and it asks for the oldest versions of glibc's math functions (glibc_versions.h), which
# needs the math library linked, as _compile does
FMU_CFLAGS = [*CFLAGS, "-fvisibility=hidden", "-DPIN_GLIBC_VERSIONS"]
# the FMU probed for its derived data: at -O1 and without the clones for AVX2 its Jacobian's
# file compiles in a fraction of the time (docs/benchmarks.md, "The FMU"), with the same
# arithmetic (ISO C: no contraction, no reassociation), so the same derived data
PROBE_CFLAGS = ["-O1" if flag == "-O3" else flag for flag in FMU_CFLAGS] + ["-DVECTOR_CLONES="]
FMI_HEADER_FILES = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}  # by FMI version, from fmpy
FMI_VERSIONS = (2, 3)
VARIABLES_HEADER = "towcable_variables.h"
SIZES_HEADER = "towcable_sizes.h"
DERIVED_DATA = "derived_data.json"  # beside the FMI 2.0 build probed: its start values and dependencies
# shared with the compiled helpers: the Co-Simulation glue's embedded solver steps as the compiled integrator,
# and the Jacobian is vectorised as the shooting kernel
SHARED_HEADERS = (DOPRI5_HEADER, VECTOR_CLONES_HEADER)
# included by the glue's adapter interface and the cable's header, for every model: the C library's
# symbol versions the binary needs
GLIBC_VERSIONS_HEADER = model.SOURCE_DIR / "glibc_versions.h"


class BuildError(RuntimeError):
    """The FMU could not be built or did not validate."""


@dataclass(frozen=True)
class ModelSources:
    """What goes into one model's FMU."""

    c_name: str  # "cable": cable.h, CableParams, CableOutputs, CABLE_* layout macros
    table_path: Path  # its variables.toml
    c_files: tuple[Path, ...]  # compiled, the glue's among them
    h_files: tuple[Path, ...]  # included: headers and templates (.inc)
    n: int = 1  # length of the table's arrays of size "n"
    settings: tuple[str, ...] = ()  # parameters the adapter reads itself, not through its struct
    description: str = ""  # of the model in modelDescription.xml; "" for the table's
    directional_derivatives: bool = True  # False: an FMU that refuses them, to test importers' fallbacks
    fmi_version: int = 2  # 2 or 3: the FMI front compiled in, and the model description's version

    @classmethod
    def from_folder(cls, folder: str | Path, n: int = 1, settings: tuple[str, ...] = ()) -> "ModelSources":
        """A model folder's variables.toml and C files (compiled: *.c; included: *.h and the
        templates *.inc), with the glue; its C name is the folder's."""
        folder = Path(folder)
        included = sorted([*folder.glob("*.h"), *folder.glob("*.inc")])
        return cls(
            c_name=folder.name, table_path=folder / "variables.toml",
            c_files=(*sorted(folder.glob("*.c")), *(model.SOURCE_DIR / f for f in model.GLUE_SOURCES)),
            h_files=(*included, *(model.SOURCE_DIR / f for f in model.GLUE_HEADERS)),
            n=n, settings=tuple(settings),
        )

    def table(self) -> VariableTable:
        return VariableTable(self.n, self.table_path)

    def for_fmi(self, version: int) -> "ModelSources":
        """The same model behind the glue's front for FMI `version` (2 or 3); itself, with
        the files it was given, for its own version."""
        if version not in FMI_VERSIONS:
            raise ValueError(f"fmi_version = {version}: must be one of {FMI_VERSIONS}")
        if version == self.fmi_version:
            return self
        glue = {2: (model.GLUE_SOURCES, model.GLUE_HEADERS), 3: (model.FMI3_GLUE_SOURCES, model.FMI3_GLUE_HEADERS)}
        every_glue_file = {*model.GLUE_SOURCES, *model.GLUE_HEADERS, *model.FMI3_GLUE_SOURCES, *model.FMI3_GLUE_HEADERS}
        sources, headers = glue[version]
        own_c = tuple(f for f in self.c_files if f.name not in every_glue_file)
        own_h = tuple(f for f in self.h_files if f.name not in every_glue_file)
        return replace(self, fmi_version=version, c_files=(*own_c, *(model.SOURCE_DIR / f for f in sources)),
                       h_files=(*own_h, *(model.SOURCE_DIR / f for f in headers)))


@dataclass(frozen=True)
class Initialization:
    """How the first (probing) build's initialization gives start values to the final one:
    `guesses` are start values of the probing build, and `computed` reads start values
    off its initialized instance (e.g. the states the model solves for)."""

    guesses: dict = field(default_factory=dict)
    computed: Callable[[fmi.FMUInstance], dict] = lambda fmu: {}


def cache_dir() -> Path:
    """Where built FMUs are kept: $TOWCABLE_CACHE, else the user's cache folder."""
    return cache_root() / "fmus"


def source_key(sources: ModelSources, identifier: str) -> str:
    """Hash of everything the FMU is made from."""
    h = hashlib.sha256()
    h.update(f"id={identifier};c={sources.c_name};n={sources.n};settings={','.join(sources.settings)};"
             f"description={sources.description};directional={sources.directional_derivatives};"
             f"fmi={sources.fmi_version};"
             f"flags={' '.join(FMU_CFLAGS)};probe={' '.join(PROBE_CFLAGS)};fmpy={fmpy.__version__}".encode())
    try:
        h.update(compiler_version())
    except (OSError, subprocess.CalledProcessError) as e:
        raise BuildError(f"no working C compiler ({' '.join(compiler())}): {e}") from e
    probed = sources.for_fmi(2) if sources.fmi_version != 2 else None  # the build the derived data come from
    files = [*sources.c_files, *sources.h_files, *(probed.c_files + probed.h_files if probed else ()),
             *SHARED_HEADERS, GLIBC_VERSIONS_HEADER,
             *sources.table().source_paths, model.SOURCE_DIR / "variables.py"]
    files += sorted(Path(__file__).parent.glob("*.py"))
    files += sorted(Path(fmi.__file__).parent.glob("*.py"))  # the probing runtime shapes the derived data
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _compile(staging: Path, sources: ModelSources, ident: str, flags: list[str]) -> None:
    """The C files compiled side by side (the model's Jacobian, vectorised twice, takes
    longest), then linked into the FMU's shared library."""
    platform = fmpy.platform_tuple if sources.fmi_version == 3 else fmpy.platform  # x86_64-linux, linux64
    out = staging / "binaries" / platform / f"{ident}{fmpy.sharedLibraryExtension}"
    out.parent.mkdir(parents=True, exist_ok=True)
    src, objects = staging / "sources", staging.with_name(f"{staging.name}-objects")  # not in the FMU
    objects.mkdir()
    commands = [compiler() + flags + ["-I", str(src), "-c", str(src / f.name), "-o", str(objects / f"{f.stem}.o")]
                for f in sources.c_files]
    running = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for cmd in commands]
    outputs = [p.communicate()[0] for p in running]  # every compiler done before any error is raised
    for cmd, p, output in zip(commands, running, outputs):
        if p.returncode != 0:
            raise BuildError(f"compiling the model failed:\n{' '.join(cmd)}\n{output}")
    link = compiler() + flags + ["-o", str(out), *(str(objects / f"{f.stem}.o") for f in sources.c_files), "-lm"]
    result = subprocess.run(link, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"linking the model failed:\n{' '.join(link)}\n{result.stderr}")


def _zip(staging: Path, target: Path) -> None:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(staging.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(staging).as_posix())


def _stage(staging: Path, sources: ModelSources, table: VariableTable, guid: str, ident: str, starts: dict,
           deps: dict, init_deps: dict, flags: list[str] = FMU_CFLAGS) -> Path:
    """Writes and compiles the FMU's tree in staging; returns the zipped FMU."""
    src = staging / "sources"
    src.mkdir(parents=True, exist_ok=True)
    for f in (*sources.c_files, *sources.h_files, *SHARED_HEADERS, GLIBC_VERSIONS_HEADER):
        shutil.copy(f, src / f.name)
    for name in FMI_HEADER_FILES[sources.fmi_version]:
        shutil.copy(FMI_HEADER_DIR / name, src / name)
    arrays = array_variables(table) if sources.fmi_version == 3 else None
    (src / VARIABLES_HEADER).write_text(c_header(table, guid, starts, sources.directional_derivatives, arrays))
    (src / SIZES_HEADER).write_text(c_sizes(table))
    try:
        (src / f"{sources.c_name}_tables.h").write_text(
            c_tables(table, sources.table_path, sources.c_name, sources.settings))
        description = sources.description or table.model["description"]
        c_names = [f.name for f in sources.c_files]
        if arrays is None:
            md = model_description(table, guid, ident, description, c_names, starts, deps, init_deps,
                                   sources.directional_derivatives)
        else:
            md = model_description3(table, arrays, guid, ident, description, starts, deps, init_deps)
            (src / "buildDescription.xml").write_bytes(build_description(ident, c_names))
        (staging / "modelDescription.xml").write_bytes(md)
    except ValueError as e:
        raise BuildError(f"{sources.table_path}: {e}") from e
    _compile(staging, sources, ident, flags)
    fmu = staging.with_suffix(".fmu")
    _zip(staging, fmu)
    return fmu


def _probe(fmu_path: Path, table: VariableTable, probe: Probe,
           initialization: Initialization) -> tuple[dict, dict, dict]:
    """Start values computed at initialization, and the continuous-time and initial dependencies."""
    with fmi.FMUInstance(fmu_path, "towcable-probe") as fmu:
        fmu.initialize()
        starts = initialization.computed(fmu)
        deps = continuous_dependencies(fmu, table, probe)
        init_deps = initial_dependencies(fmu, table, probe)
    return starts, deps, init_deps


def _deliver(target: Path, out: str | Path | None) -> Path:
    if out is None:
        return target
    out = Path(out)
    if out.is_dir():
        out = out / target.name
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(target, out)
    return out


def derived_data(staging: Path, sources: ModelSources, identifier: str, guid: str, probe: Probe,
                 initialization: Initialization, flags: list[str] = PROBE_CFLAGS) -> tuple[dict, dict, dict]:
    """The start values, continuous-time and initial dependencies of the model, from a
    first FMI 2.0 FMU without them (always with directional derivatives, which the probe
    uses) built in staging with `flags`."""
    table = sources.table()
    empty = {v.name: [] for v in table.outputs + table.derivatives}
    no_init = {v.name: [] for v in initial_unknowns(table)}
    unsolved = {v.name: 0.0 for v in table.states if v.start == "equilibrium"}
    guesses = {**unsolved, **initialization.guesses}
    probing = replace(sources.for_fmi(2), directional_derivatives=True)
    first = _stage(staging, probing, table, guid, identifier, guesses, empty, no_init, flags)
    try:
        computed, deps, init_deps = _probe(first, table, probe, initialization)
    except fmi.FMUError as e:
        raise BuildError(f"probing the model failed: {e}") from e
    return {**guesses, **computed}, deps, init_deps


# FMI 2.0's structured variable names (its section 2.2.9) without quoted names, which no
# variable table writes
_IDENT = r"[A-Za-z_][A-Za-z0-9_]*(?:\[[0-9]+(?:,[0-9]+)*\])?"
_IDENTIFIER = rf"{_IDENT}(?:\.{_IDENT})*"
STRUCTURED_NAME = re.compile(rf"{_IDENTIFIER}|der\({_IDENTIFIER}(?:,[0-9]+)?\)")


def validation_problems(fmu: Path) -> list[str]:
    """fmpy's validation of the model description (schema, unique names, model structure,
    start values, causalities, units), the names' syntax checked against STRUCTURED_NAME:
    the rule of fmpy's own name check, which parses each name with a general grammar parser
    at a cost that dominates a build. The tests run fmpy's full validation on the FMUs."""
    try:
        md = fmpy.read_model_description(str(fmu), validate=True, validate_model_structure=True)
    except ValidationError as e:
        return list(e.problems)
    return [f'"{v.name}" is not a legal variable name for naming convention "structured"'
            for v in md.modelVariables if not STRUCTURED_NAME.fullmatch(v.name)]


def _folder(sources: ModelSources, identifier: str) -> tuple[str, Path]:
    """The build's key, and the cache folder its FMU is kept in."""
    key = source_key(sources, identifier)
    return key, cache_dir() / f"{identifier}-{key[:16]}"


def build(sources: ModelSources, identifier: str, probe: Probe = Probe(),
          initialization: Initialization = Initialization(), out: str | Path | None = None,
          force: bool = False) -> Path:
    """Path of the model's FMU, building it unless an identical build is cached; with
    `out`, a copy is also placed there. Built twice: a first FMU without the derived data
    is probed for it (derived_data), then the final one is made; the derived data of a
    cached build of the same model, of either FMI version, are reused unless `force`."""
    table = sources.table()
    key, folder = _folder(sources, identifier)
    target = folder / f"{identifier}.fmu"
    if force or not target.is_file():  # a cached FMU needs no lock: a cache may be read-only
        with _building(target):  # another thread or process asking for the same FMU waits for this build
            if force or not target.is_file():
                _build(sources, identifier, probe, initialization, table, key, target, force)
    return _deliver(target, out)


_LOCKS: dict[Path, threading.Lock] = {}
_LOCKS_LOCK = threading.Lock()


@contextmanager
def _building(target: Path) -> Iterator[None]:
    """Held while one FMU is built: a lock against this process's other threads, and an
    advisory lock on a file beside the FMU against other processes (Dask workers, a second
    command, test workers), so that one builds and the others take its result."""
    with _LOCKS_LOCK:
        lock = _LOCKS.setdefault(target, threading.Lock())
    with lock, open(cache_folder(target.parent) / f"{target.name}.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def _cached_derived_data(staging: Path, sources: ModelSources, identifier: str, guid: str, probe: Probe,
                         initialization: Initialization, force: bool) -> tuple[dict, dict, dict]:
    """derived_data, kept in the cache folder of the FMI 2.0 build probed (DERIVED_DATA,
    under that build's key): probed once for a model's 2.0 and 3.0 builds alike."""
    _, folder = _folder(replace(sources.for_fmi(2), directional_derivatives=True), identifier)
    path = folder / DERIVED_DATA
    if not force and path.is_file():
        starts, deps, init_deps = json.loads(path.read_text())
        return starts, deps, init_deps
    derived = derived_data(staging, sources, identifier, guid, probe, initialization)
    partial = cache_folder(folder) / f"{DERIVED_DATA}.{uuid.uuid4().hex}.partial"
    partial.write_text(json.dumps(derived))  # floats as repr writes them: read back to the bit
    os.replace(partial, path)
    return derived


def _build(sources: ModelSources, identifier: str, probe: Probe, initialization: Initialization,
           table: VariableTable, key: str, target: Path, force: bool) -> None:
    """Builds, validates and caches the FMU at target."""
    cache_folder(target.parent)  # before the build, which takes a while
    guid = "{" + str(uuid.UUID(key[:32])) + "}"
    with tempfile.TemporaryDirectory(prefix="towcable-build-") as tmp:
        tmp = Path(tmp)
        starts, deps, init_deps = _cached_derived_data(tmp / "probe", sources, identifier, guid, probe,
                                                       initialization, force)
        final = _stage(tmp / identifier, sources, table, guid, identifier, starts, deps, init_deps)
        problems = validation_problems(final)
        if problems:
            raise BuildError("the FMU does not validate:\n" + "\n".join(problems))
        handle, partial = tempfile.mkstemp(prefix=f"{target.stem}-", suffix=".partial", dir=target.parent)
        os.close(handle)
        shutil.copy(final, partial)  # a file of this process's own: builds in other processes may race it
        os.replace(partial, target)


def build_model_fmu(source_dir: str | Path, identifier: str, out: str | Path | None = None, *, n: int = 1,
                    settings: tuple[str, ...] = (), force: bool = False,
                    directional_derivatives: bool = True, fmi_version: int = 2) -> Path:
    """The FMU of the model in source_dir (its variables.toml and C files, C name the
    folder's name) with this modelIdentifier; see ModelSources for n, settings,
    directional_derivatives and fmi_version."""
    sources = ModelSources.from_folder(source_dir, n, settings).for_fmi(fmi_version)
    return build(replace(sources, directional_derivatives=directional_derivatives), identifier, out=out, force=force)
