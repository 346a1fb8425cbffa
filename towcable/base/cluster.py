"""Where studies and Monte Carlo campaigns run their tasks: on Dask, in a LocalCluster
started in this process (one single-threaded worker process per core) by default, or on
an existing cluster given by its scheduler's address (or $TOWCABLE_SCHEDULER).

Workers share no filesystem with the client: the FMUs and the compiled kernel a task
needs travel once to each worker, as it joins, into its own cache (a worker built from
other sources, e.g. by another compiler, builds its own); results, logs included, come
back as data."""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from distributed import Client, LocalCluster, WorkerPlugin

from towcable.fmi import integrator
from towcable.fmi.compiled import built, cache_root
from towcable.optimizer import compiled_interval

SCHEDULER_ENV = "TOWCABLE_SCHEDULER"
CONNECT_TIMEOUT_S = 5.0
PLUGIN_NAME = "towcable-cache"
DASHBOARD_ADDRESS = ":8787"  # Dask's own default (another free port if it is taken)
ANY_PORT = ":0"  # the local scheduler's HTTP server without the dashboard


class ClusterError(ValueError):
    """The cluster cannot be reached or started."""


def local_workers(workers: int | None = None) -> int:
    """The local cluster's worker processes: `workers`, else one per core; refused outside
    [1, 256] (so that a command can check its option before anything starts)."""
    n = (os.cpu_count() or 1) if workers is None else workers
    if not 1 <= n <= 256:
        raise ClusterError(f"workers = {n}: allowed range is [1, 256]")
    return n


def scheduler_address(given: str | None = None) -> str | None:
    """The scheduler asked for: `given`, else $TOWCABLE_SCHEDULER; None: a local cluster."""
    return given or os.environ.get(SCHEDULER_ENV) or None


def where(scheduler: str | None = None, workers: int | None = None) -> str:
    """Where the tasks run, in words: the scheduler's address or the local workers."""
    address = scheduler_address(scheduler)
    return f"on the Dask scheduler {address}" if address else f"{workers or os.cpu_count()} local Dask workers"


@contextmanager
def client(scheduler: str | None = None, workers: int | None = None, dashboard: bool = False) -> Iterator[Client]:
    """A Dask client on the scheduler (see scheduler_address), or on a LocalCluster of
    `workers` single-threaded processes (default: one per core), closed on exit. The local
    cluster serves Dask's dashboard on DASHBOARD_ADDRESS only if `dashboard` asks for it
    (else its HTTP server takes any free port, so that no warning says 8787 is taken)."""
    address = scheduler_address(scheduler)
    if address is not None:
        try:
            c = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as e:
            raise ClusterError(f"cannot reach the Dask scheduler at {address!r} within {CONNECT_TIMEOUT_S:g} s "
                               f"({type(e).__name__}: {e}); give --scheduler tcp://HOST:PORT of a running "
                               "scheduler, or none for a local cluster") from None
        try:
            yield c
        finally:
            c.close()
        return
    n = local_workers(workers)
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                      dashboard_address=DASHBOARD_ADDRESS if dashboard else ANY_PORT,
                      scheduler_kwargs={"dashboard": dashboard}, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as c:
        yield c


class CacheFiles(WorkerPlugin):
    """Puts the client's built files (paths relative to the cache root) into a worker's
    cache as it joins, where an identical build would be; a file already there stays."""

    def __init__(self, files: dict[str, bytes]):
        self.files = files

    def setup(self, worker) -> None:
        root = cache_root()
        for relative, data in self.files.items():
            target = root / relative
            if target.is_file():
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_name(f"{target.name}.{os.getpid()}.partial")
            partial.write_bytes(data)
            os.replace(partial, target)


def ship(c: Client, paths: list[Path]) -> None:
    """Sends these built files (under the cache root) to every worker, now and as it joins."""
    root = cache_root().resolve()
    files = {str(Path(p).resolve().relative_to(root)): Path(p).read_bytes() for p in paths}
    c.register_plugin(CacheFiles(files), name=PLUGIN_NAME)


def native_libraries() -> list[Path]:
    """The compiled helpers' files (the shooting kernel, the verifier's integrator), built
    unless cached."""
    return [built(*compiled_interval.SOURCES), built(*integrator.SOURCES)]
