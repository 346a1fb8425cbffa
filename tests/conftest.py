import os
import platform
import shutil
import sys
import tempfile
import uuid
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from towcable.fmi.compiled import CACHE_ENV, cache_root  # noqa: E402

# The tests build their FMUs and compiled helpers into a cache of their own, set before
# anything builds and inherited by the subprocesses and Dask workers they start: the
# user's cache never sees the test models. A run's parallel workers (pytest -n) share one,
# named by the run, and the controller removes it at the end.
USER_CACHE_ENV = "TOWCABLE_TESTS_USER_CACHE"  # the user's cache, as the first process of the run saw it
os.environ.setdefault(USER_CACHE_ENV, str(cache_root()))
USER_CACHE = Path(os.environ[USER_CACHE_ENV])
XDIST_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID")


def _run_cache(run: str) -> Path:
    """The cache shared by the workers of the run named `run`."""
    return Path(tempfile.gettempdir()) / f"towcable-test-cache-{run}"


TEST_CACHE = Path(tempfile.mkdtemp(prefix="towcable-test-cache-")) if XDIST_RUN is None else _run_cache(XDIST_RUN)
TEST_CACHE.mkdir(exist_ok=True)
os.environ[CACHE_ENV] = str(TEST_CACHE)


def pytest_configure(config):
    """The controller of parallel workers names their run, so that it knows their cache."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        config.option.testrunuid = config.option.testrunuid or uuid.uuid4().hex


def pytest_unconfigure(config):
    """The controller of parallel workers removes their cache and its own."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        shutil.rmtree(_run_cache(config.option.testrunuid), ignore_errors=True)
        shutil.rmtree(TEST_CACHE, ignore_errors=True)

import towcable  # noqa: E402
from towcable.fmu_build import build_cable3d_fmu, build_elastic_fmu, build_fmu, build_model_fmu  # noqa: E402
from towcable.model.cable_fmu import CableFMU  # noqa: E402
from towcable.model.elastic_fmu import ElasticFMU  # noqa: E402

VECTOR_CLONES = platform.machine() == "x86_64" and platform.libc_ver()[0] == "glibc"


def pytest_runtest_setup(item):
    """A test marked vector_clones needs the hot functions' AVX2 clones, which are compiled
    on x86-64 glibc only (vector_clones.h)."""
    if item.get_closest_marker("vector_clones") and not VECTOR_CLONES:
        pytest.skip("clones for AVX2 on x86-64 glibc only")


@pytest.fixture(scope="session")
def user_cache() -> Path:
    """The user's cache, where the tests never build."""
    return USER_CACHE


# The FMUs most tests share, built in a thread of their own while a run of many tests starts
# (the tests keep one core busy; a test that needs one of them waits for its build).
SPRING_MASS = Path(__file__).parent / "models" / "spring_mass"
SHARED_FMUS = [partial(build_fmu, 6), partial(build_fmu, 1), partial(build_fmu, 2), partial(build_elastic_fmu, 6),
               partial(build_elastic_fmu, 2),
               partial(build_fmu, 6, directional_derivatives=False), partial(build_model_fmu, SPRING_MASS, "SpringMass"),
               partial(build_cable3d_fmu, 6)]
PREBUILD_FROM_TESTS = 100


@pytest.fixture(scope="session", autouse=True)
def session_cache(request):
    """The session's own cache (TEST_CACHE), the shared FMUs building into it for a run of
    many tests; removed at the end of the session (by the controller, for parallel workers)."""
    with ThreadPoolExecutor(1) as pool:
        if request.session.testscollected >= PREBUILD_FROM_TESTS:
            for build in SHARED_FMUS:
                pool.submit(build)
        yield TEST_CACHE
    if XDIST_RUN is None:
        shutil.rmtree(TEST_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def fmu_path():
    """Builds (or takes from the cache) the FMU for n links."""
    paths = {}

    def get(n: int = 6) -> Path:
        if n not in paths:
            paths[n] = build_fmu(n)
        return paths[n]

    return get


def _instances(facade, fmu_for):
    """Makes instances of a facade (CableFMU, ElasticFMU) for n links, closed after the test."""
    made = []

    def make(n: int = 6, parameters=None, start=None, equilibrium=True):
        fmu = facade(fmu_for(n), parameters, start, equilibrium)
        made.append(fmu)
        return fmu

    yield make
    for fmu in made:
        fmu.close()


@pytest.fixture
def cable(fmu_path):
    """A fresh FMU instance for n links with the given parameters; closed after the test."""
    yield from _instances(CableFMU, fmu_path)


@pytest.fixture
def elastic():
    """A fresh instance of the elastic cable FMU for n links; closed after the test."""
    yield from _instances(ElasticFMU, build_elastic_fmu)


@pytest.fixture(scope="session")
def native_cores(tmp_path_factory):
    """The 3-D and planar cores (rigid and elastic) compiled on their own, once a session:
    (cable3d_core.Cable3d, cable3d_core.Planar)."""
    import cable3d_core

    return cable3d_core.build(tmp_path_factory.mktemp("native_cores"))


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory):
    """The paper's case at hill height h_t (m), solved and logged once per test session,
    for the tests that only read it."""
    runs = {}

    def get(height: float = 40.0) -> towcable.RunResult:
        if height not in runs:
            s = towcable.load_scenario("paper", {"terrain.height": height})
            runs[height] = towcable.solve(s, log_dir=tmp_path_factory.mktemp(f"paper_ht{height:g}"))
        return runs[height]

    return get


@pytest.fixture(scope="session")
def impulsive_run(paper_run):
    """The paper's case at h_t = 0 m with impulsive captures, solved once per test session
    from the paper's plan, for the tests that only read it."""
    s = towcable.load_scenario("paper", {"terrain.height": 0.0, "pickup.capture": "impulsive"})
    return towcable.solve(s, warm_start=paper_run(0.0).plan)


COARSE_STUDY = """
name = "coarse"
[[pickup]]
x = 400.0
payload_mass = 50.0
[[pickup]]
x = 1000.0
[terrain]
kind = "hill"
[solver]
intervals_per_phase = 6
"""


@pytest.fixture
def coarse(tmp_path):
    """A scenario file of the paper's case on a coarse mesh, for quick studies."""
    path = tmp_path / "coarse.toml"
    path.write_text(COARSE_STUDY)
    return path


@pytest.fixture(scope="session")
def fmi_pair():
    """The FMI 2.0 and 3.0 FMUs of one model ("rigid" or "elastic") for n links, built once
    a session: (path 2.0, path 3.0)."""
    pairs = {}

    def get(which: str = "rigid", n: int = 2) -> tuple[Path, Path]:
        if (which, n) not in pairs:
            build = build_fmu if which == "rigid" else build_elastic_fmu
            pairs[which, n] = (build(n), build(n, fmi_version=3))
        return pairs[which, n]

    return get
