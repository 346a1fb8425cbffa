"""Integration of many shooting intervals, in this process or in worker processes.

The intervals come in batches, one per phase (a phase's FMU tunables hold for all of
its intervals). Each worker holds its own FMU instance, initialized exactly as the main
one, and integrates a contiguous block of the intervals an NLP evaluation needs; the
results (end states, signals and, when asked, sensitivities) come back in order. The
compiled kernel runs without Python's lock, so its workers are threads; the Python path's
are processes."""

from __future__ import annotations

import multiprocessing
import multiprocessing.util
import signal
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np

from towcable.fmi import FMUDiscard
from towcable.optimizer.shooting import Interval, IntervalBatch


@dataclass(frozen=True, eq=False)
class Batch:
    """Intervals of one phase: row i starts at x0[i] with controls going from u_a[i] to u_b[i]
    over h[i] seconds."""

    tunables: dict  # FMU tunable parameters of the phase
    x0: np.ndarray  # (n, nx)
    u_a: np.ndarray  # (n, nc)
    u_b: np.ndarray  # (n, nc)
    h: np.ndarray  # (n,) s

    def __len__(self) -> int:
        return len(self.h)

    def rows(self, start: int, stop: int) -> "Batch":
        """Rows start to stop (exclusive) of this batch."""
        return Batch(self.tunables, self.x0[start:stop], self.u_a[start:stop], self.u_b[start:stop],
                     self.h[start:stop])


def _blocks(batches: list[Batch], workers: int) -> list[list[Batch]]:
    """The rows of all batches in `workers` contiguous blocks of about equal size, each a
    list of (parts of) batches."""
    total = sum(len(b) for b in batches)
    size = -(-total // workers)
    blocks, first = [], 0
    while first < total:
        block, offset = [], 0
        for b in batches:
            start, stop = max(first - offset, 0), min(first + size - offset, len(b))
            if start < stop:
                block.append(b.rows(start, stop))
            offset += len(b)
        blocks.append(block)
        first += size
    return blocks


def _integrate(interval: Interval, batches: list[Batch], sensitivities: bool) -> IntervalBatch:
    """The batches' intervals on one interval's FMU instance, each batch with its tunables."""
    parts = []
    for batch in batches:
        interval.fmu.set_tunable(batch.tunables)
        parts.append(interval.integrate_batch(batch.x0, batch.u_a, batch.u_b, batch.h, sensitivities))
    return IntervalBatch.concatenate(parts)


class IntegrationFailed(RuntimeError):
    """The model could not be evaluated along some interval (e.g. l1 <= 0)."""


class SerialIntegrator:
    """The intervals in this thread, on the main FMU instance."""

    def __init__(self, interval: Interval):
        self.interval = interval

    def integrate(self, batches: list[Batch], sensitivities: bool = True) -> IntervalBatch:
        return _integrate(self.interval, batches, sensitivities)

    def close(self) -> None:
        pass


_worker: Interval | None = None


def interval_class(backend: str) -> type[Interval]:
    """The Interval that integrates in the compiled kernel, or in Python."""
    if backend == "compiled":
        from towcable.optimizer.compiled_interval import CompiledInterval

        return CompiledInterval
    return Interval


def _start_worker(factory, backend, controls, signals, steps, inputs) -> None:
    """A worker's start: Ctrl-C is for the parent, which stops IPOPT after the iteration.
    Its FMU instance is closed (its unpacked folder removed) when the worker ends."""
    global _worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker = interval_class(backend)(factory(), controls, signals, steps, inputs)
    multiprocessing.util.Finalize(_worker, _worker.fmu.close, exitpriority=10)


def _integrate_block(block: tuple[list[Batch], bool]):
    """A worker's block of intervals, or the message of the model's failure on it."""
    try:
        return _integrate(_worker, *block)
    except (FMUDiscard, FloatingPointError) as e:  # outside the model's domain
        return str(e)


class ProcessIntegrator:
    """A pool of `workers` processes, each with its own FMU instance."""

    def __init__(self, interval: Interval, workers: int, backend: str):
        fmu = interval.fmu
        context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        self.workers = workers
        self.pool = context.Pool(workers, _start_worker, (fmu.factory("towcable-worker"), backend, interval.controls,
                                                      interval.signals, interval.steps, interval.u.copy()))

    def integrate(self, batches: list[Batch], sensitivities: bool = True) -> IntervalBatch:
        parts = []
        blocks = [(block, sensitivities) for block in _blocks(batches, self.workers)]
        for result in self.pool.map(_integrate_block, blocks):
            if isinstance(result, str):
                raise IntegrationFailed(result)
            parts.append(result)
        return IntervalBatch.concatenate(parts)

    def close(self) -> None:
        """Ends the workers once their tasks are done (an evaluation's, at most), so that
        each closes its FMU instance; terminated, they would leave its folder behind."""
        self.pool.close()
        self.pool.join()


class ThreadIntegrator:
    """`workers` threads, the first on the main interval, each other on an FMU instance of
    its own initialized as the main one: for the compiled kernel, which holds no Python
    lock while it integrates."""

    def __init__(self, interval: Interval, workers: int):
        fmu = interval.fmu
        extra = [fmu.factory("towcable-thread")() for _ in range(workers - 1)]
        self.intervals = [interval] + [type(interval)(instance, interval.controls, interval.signals, interval.steps,
                                                      interval.u.copy()) for instance in extra]
        self.pool = ThreadPoolExecutor(workers, thread_name_prefix="towcable-interval")

    def integrate(self, batches: list[Batch], sensitivities: bool = True) -> IntervalBatch:
        blocks = _blocks(batches, len(self.intervals))
        futures = [self.pool.submit(_integrate, interval, block, sensitivities)
                   for interval, block in zip(self.intervals, blocks)]
        wait(futures)  # a block that fails is raised once every instance is idle: the next call reuses them
        return IntervalBatch.concatenate([f.result() for f in futures])

    def close(self) -> None:
        self.pool.shutdown()
        for interval in self.intervals[1:]:
            interval.fmu.close()
