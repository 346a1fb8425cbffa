import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from towcable.fmu_build import build_fmu  # noqa: E402
from towcable.model.cable_fmu import CableFMU  # noqa: E402



@pytest.fixture(scope="session")
def fmu_path():
    """Builds (or takes from the cache) the FMU for n links."""
    paths = {}

    def get(n: int = 6) -> Path:
        if n not in paths:
            paths[n] = build_fmu(n)
        return paths[n]

    return get


@pytest.fixture
def cable(fmu_path):
    """A fresh FMU instance for n links with the given parameters; closed after the test."""
    made = []

    def make(n: int = 6, parameters=None, start=None, equilibrium=True) -> CableFMU:
        fmu = CableFMU(fmu_path(n), parameters, start, equilibrium)
        made.append(fmu)
        return fmu

    yield make
    for fmu in made:
        fmu.close()
