"""The fuzz of a serialized FMU state both FMI versions' hardening tests run: the state
with every byte flipped and every truncation of it restored into a fresh instance. Each
test's script (its instance and the model's calls) runs it in a subprocess, so that a
crash fails the test naming what was being done rather than killing pytest."""

import json
import os
import subprocess
import sys
from ctypes import byref, c_char, c_size_t, c_void_p
from pathlib import Path

from fmpy import extract, sharedLibraryExtension


def binary(fmu: Path, folder: Path, platform: str) -> Path:
    """The FMU's shared library for `platform`, unzipped into folder."""
    unzipped = Path(extract(str(fmu), unzipdir=str(folder)))
    return next((unzipped / "binaries" / platform).glob(f"*{sharedLibraryExtension}"))


# The FMU-state calls of each FMI version, alike but for their names: get, set, free, size,
# serialize, deserialize, and the instance's free
STATE_CALLS = {
    2: ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2FreeInstance"),
    3: ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
        "fmi3SerializeFMUState", "fmi3DeserializeFMUState", "fmi3FreeInstance"),
}


def fuzz(lib, version: int, c, messages: list[bytes], instance, exercise) -> None:
    """In the script: serializes instance c's state and frees c, then restores the state,
    each byte of it flipped and each truncation of it into a fresh instance(), runs
    exercise(instance) where it is accepted, and prints the counts as JSON (with the fields
    the refusals named first, from the last of `messages`)."""
    get, set_, free, size_of, serialize, deserialize, free_instance = (getattr(lib, f) for f in STATE_CALLS[version])
    state, size = c_void_p(), c_size_t()
    assert get(c, byref(state)) == 0 and size_of(c, state, byref(size)) == 0, messages
    buffer = (c_char * size.value)()
    assert serialize(c, state, buffer, size.value) == 0, messages
    free(c, byref(state))
    free_instance(c)
    good = bytes(buffer)
    fields = set()

    def use(data: bytes, what: str) -> bool:
        print(what, flush=True)  # the last line before a crash says which
        c = instance()
        restored = c_void_p()
        accepted = deserialize(c, data, len(data), byref(restored)) == 0 and set_(c, restored) == 0
        if accepted:
            exercise(c)
        elif messages:
            fields.add(messages[-1].decode().split(": ", 1)[-1].split(" ")[0])
        if restored:
            free(c, byref(restored))
        free_instance(c)
        return accepted

    counts = {"size": len(good), "unchanged": use(good, "unchanged"), "accepted": 0, "refused": 0,
              "truncated_accepted": 0}
    for i in range(len(good)):
        flipped = bytearray(good)
        flipped[i] ^= 0xFF
        counts["accepted" if use(bytes(flipped), f"byte {i} flipped") else "refused"] += 1
    for length in range(len(good)):
        counts["truncated_accepted"] += use(good[:length], f"truncated to {length} bytes")
    print(json.dumps({**counts, "fields": sorted(fields)}))


def run(script: str, args: list[str]) -> dict:
    """The counts the script prints last (it imports this module to call fuzz); a crash
    fails, naming the last thing tried."""
    path = os.pathsep.join([str(Path(__file__).parent), *filter(None, [os.environ.get("PYTHONPATH")])])
    result = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": path})
    lines = result.stdout.strip().splitlines()
    assert result.returncode == 0, (f"the FMU crashed (exit {result.returncode}) at: {lines[-1] if lines else ''}"
                                    f"\n{result.stderr[-2000:]}")
    return json.loads(lines[-1])
