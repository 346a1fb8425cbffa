"""Compiled helpers that call an FMU through its own fmi2 function pointers: each is one
C file, built with the machine's C compiler against FMI 2.0's headers on first use and
cached under a key of its sources, the compiler and the flags."""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from ctypes import CDLL, POINTER, c_double
from functools import lru_cache
from pathlib import Path

import fmpy
import numpy as np

CFLAGS = ["-std=c11", "-O3", "-fPIC", "-shared", "-Wall", "-Wextra"]
FMI_HEADER_DIR = Path(fmpy.__file__).parent / "c-code"
"""FMI 2.0's C headers, as fmpy ships them."""
NATIVE_DIR = Path(__file__).parent / "native"
DOPRI5_HEADER = NATIVE_DIR / "dopri5.h"
"""The Dormand-Prince stepper, shared by the compiled integrator and the FMUs' embedded solver."""
VECTOR_CLONES_HEADER = NATIVE_DIR / "vector_clones.h"
"""VECTOR_CLONES: a hot function compiled for AVX2 and for any CPU, shared by the kernels and the FMUs."""


class NativeBuildError(RuntimeError):
    """A compiled helper could not be built."""


def compiler() -> list[str]:
    """The C compiler: $CC, else cc."""
    return [os.environ.get("CC", "cc")]


def compiler_version() -> bytes:
    """What the C compiler says of its version (for cache keys); raises OSError or
    CalledProcessError if there is no working one. Asked once per compiler and process."""
    return _version(tuple(compiler()))


@lru_cache(maxsize=None)
def _version(command: tuple[str, ...]) -> bytes:
    return subprocess.run([*command, "--version"], capture_output=True, check=True).stdout


def pointer(a: np.ndarray, kind):
    """A ctypes pointer to a contiguous array's data, for compiled code."""
    return a.ctypes.data_as(POINTER(kind))


def doubles(a: np.ndarray):
    """pointer(a, c_double)."""
    return pointer(a, c_double)


CACHE_ENV = "TOWCABLE_CACHE"


class CacheError(ValueError):
    """The cache cannot be written; the message names it and the variable that moves it."""


def cache_root() -> Path:
    """$TOWCABLE_CACHE, else the user's cache folder ($XDG_CACHE_HOME, else ~/.cache)/towcable."""
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(os.environ.get(CACHE_ENV) or Path(cache) / "towcable")


def cache_folder(folder: Path) -> Path:
    """`folder` of the cache, made if need be and writable; else a CacheError in one line that
    says it is the cache, where it is and how to move it (a build would otherwise fail on a
    bare OSError about some path)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise PermissionError(f"{folder} is not writable")
    except OSError as e:
        chosen_by = next((f"${name}" for name in (CACHE_ENV, "XDG_CACHE_HOME") if os.environ.get(name)), "default")
        raise CacheError(f"the cache {cache_root()} ({chosen_by}) cannot be written: {e.strerror or e}; "
                         f"set {CACHE_ENV} to a writable folder") from None
    return folder


def _key(sources: tuple[Path, ...]) -> str:
    h = hashlib.sha256(" ".join(compiler() + CFLAGS).encode())
    try:
        h.update(compiler_version())
    except (OSError, subprocess.CalledProcessError) as e:
        raise NativeBuildError(f"no working C compiler ({' '.join(compiler())}): {e}") from e
    for path in (*sources, FMI_HEADER_DIR / "fmi2FunctionTypes.h"):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@lru_cache(maxsize=None)
def load(source: Path, headers: tuple[Path, ...] = ()) -> CDLL:
    """The shared library of one C source (with the headers it includes, for the cache key)."""
    return CDLL(str(built(source, headers)))


def built(source: Path, headers: tuple[Path, ...] = ()) -> Path:
    """The file of that shared library, compiled unless an identical build is cached."""
    target = cache_root() / "native" / f"{source.stem}-{_key((source, *headers))}.so"
    if not target.is_file():
        cache_folder(target.parent)
        with tempfile.TemporaryDirectory(prefix="towcable-native-", dir=target.parent) as tmp:  # os.replace: one filesystem
            out = Path(tmp) / target.name
            includes = ["-I", str(FMI_HEADER_DIR), "-I", str(NATIVE_DIR), "-I", str(source.parent)]
            cmd = compiler() + CFLAGS + includes + ["-o", str(out), str(source), "-lm"]
            result = subprocess.run(cmd, capture_output=True, text=True)
            if result.returncode != 0:
                raise NativeBuildError(f"compiling {source.name} failed:\n{' '.join(cmd)}\n{result.stderr}")
            os.replace(out, target)
    return target
