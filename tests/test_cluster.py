"""Studies on a real Dask cluster: a scheduler and worker processes started here on
127.0.0.1, each worker in a folder and a cache of its own (no shared files); a worker
killed mid-study; a scheduler that is not there."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from distributed import Client

from towcable.base import cluster
from towcable.studies import sweep as study
from towcable.fmi.compiled import cache_root
from towcable.fmu_build import build_fmu



def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_command() -> list[str]:
    """The `dask` command of this Python's environment."""
    return [str(Path(sys.executable).parent / "dask")]


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two single-threaded workers without nannies (a killed one stays
    dead), each worker in its own working folder and TOWCABLE_CACHE; yields the address,
    the workers' pids by address and their cache folders."""
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([*dask_command(), "scheduler", "--host", "127.0.0.1", "--port", str(free_port()),
                               "--no-dashboard", "--scheduler-file", str(file)], cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    caches = []
    try:
        for k in range(2):
            home = tmp_path / f"worker{k}"
            (home / "cwd").mkdir(parents=True)
            caches.append(home / "cache")
            env = {**os.environ, "TOWCABLE_CACHE": str(home / "cache")}
            deadline = time.monotonic() + 60.0
            while not file.is_file():
                assert time.monotonic() < deadline, "the scheduler did not start within 60 s"
                time.sleep(0.1)
            procs.append(subprocess.Popen([*dask_command(), "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard", "--local-directory", str(home / "cwd")],
                                          cwd=home / "cwd", env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        address = json.loads(file.read_text())["address"]
        with Client(address, timeout="20s") as c:
            c.wait_for_workers(2, timeout=60)
            pids = c.run(os.getpid)
        yield address, pids, caches
    finally:
        for p in procs:
            p.kill()
            p.wait()


def two_chains() -> list[study.Case]:
    return [study.Case("up0", {"terrain.height": 0.0}, (0.0,), "up"),
            study.Case("up10", {"terrain.height": 10.0}, (10.0,), "up"),
            study.Case("down30", {"terrain.height": 30.0}, (30.0,), "down"),
            study.Case("down20", {"terrain.height": 20.0}, (20.0,), "down")]


def test_a_study_on_a_remote_cluster_sends_its_logs_back_and_the_fmu_once_to_each_worker(coarse, tmp_path,
                                                                                          dask_cluster):
    address, pids, caches = dask_cluster
    cmd = [sys.executable, "-m", "towcable.cli", "study", "custom", str(coarse), "--sweep", "terrain.height=0,10",
           "--scheduler", address, "--out", str(tmp_path / "out"), "--log-dir", str(tmp_path / "logs")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "[2/2] height10: verified" in r.stdout and "2/2 verified" in r.stdout
    logs = sorted((tmp_path / "logs" / "coarse_terrain.height").glob("*.mcap"))
    assert [log.name.split("_", 1)[1] for log in logs] == ["coarse_height0.mcap", "coarse_height10.mcap"]
    fmu = build_fmu(6)
    shipped = fmu.resolve().relative_to(cache_root().resolve())
    assert all((cache / shipped).read_bytes() == fmu.read_bytes() for cache in caches)  # not built there
    assert not [f for cache in caches for f in cache.rglob("*.partial")]


@pytest.mark.slow
def test_a_worker_killed_mid_study_loses_only_its_task(coarse, tmp_path, dask_cluster):
    address, pids, _ = dask_cluster
    killed = []

    def kill_one_busy_worker(line: str) -> None:
        if killed or "verified J" not in line:
            return
        with Client(address, timeout="10s") as c:
            busy = [w for w, keys in c.processing().items() if keys]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])

    outcomes = study.run_study(two_chains(), tmp_path / "out", coarse, say=kill_one_busy_worker,
                               log_dir=tmp_path / "logs", scheduler=address)
    assert killed, "no worker was busy when the first case ended"
    assert all(o.verified for o in outcomes)
    for case in two_chains():
        assert len(list((tmp_path / "logs").glob(f"*_{case.label}.mcap"))) == 1
    assert not list((tmp_path / "logs").glob("*.partial"))


@pytest.mark.slow
def test_a_scheduler_that_is_not_there_is_named_within_seconds(coarse, tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    started = time.perf_counter()
    with pytest.raises(cluster.ClusterError, match=f"cannot reach the Dask scheduler at '{address}' within 5 s"):
        study.run_study(two_chains()[:1], tmp_path / "out", coarse, say=lambda m: None, scheduler=address)
    assert time.perf_counter() - started < 15.0
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "study", "custom", str(coarse), "--sweep",
                        "terrain.height=0", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "o"),
                        "--log-dir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "towcable study: error: cannot reach the Dask scheduler" in r.stderr
