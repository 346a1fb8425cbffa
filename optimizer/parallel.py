"""Integration of many shooting intervals, in this process or in worker processes.

Each worker holds its own FMU instance, initialized exactly as the main one, and
integrates a contiguous block of the intervals an NLP evaluation needs; the results
(end states, sensitivities, signals) come back in order."""

from __future__ import annotations

import multiprocessing
import signal
from dataclasses import dataclass

import numpy as np

from towcable.fmi import FMUDiscard
from towcable.optimizer.shooting import Interval, IntervalResult


@dataclass
class Task:
    tunables: dict  # FMU tunable parameters of the interval's phase
    x0: np.ndarray
    u_a: np.ndarray  # controls at the interval start
    u_b: np.ndarray  # and at its end
    h: float  # interval length, s


class IntegrationFailed(RuntimeError):
    """The model could not be evaluated along some interval (e.g. l1 <= 0)."""


class SerialIntegrator:
    def __init__(self, interval: Interval):
        self.interval = interval

    def map(self, tasks: list[Task]) -> list[IntervalResult]:
        out = []
        for t in tasks:
            self.interval.fmu.set_tunable(t.tunables)
            out.append(self.interval.integrate(t.x0, t.u_a, t.u_b, t.h))
        return out

    def close(self) -> None:
        pass


_worker: Interval | None = None


def interval_class(backend: str) -> type[Interval]:
    """The Interval that integrates in the compiled kernel, or in Python."""
    if backend == "compiled":
        from towcable.optimizer.native import CompiledInterval

        return CompiledInterval
    return Interval


def _start_worker(factory, backend, controls, signals, steps, inputs) -> None:
    """A worker's start: Ctrl-C is for the parent, which stops IPOPT after the iteration."""
    global _worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker = interval_class(backend)(factory(), controls, signals, steps, 1, inputs)


def _integrate_block(tasks: list[Task]):
    fmu = _worker.fmu
    out = []
    for t in tasks:
        try:
            fmu.set_tunable(t.tunables)
            out.append(_worker.integrate(t.x0, t.u_a, t.u_b, t.h))
        except (FMUDiscard, FloatingPointError) as e:  # outside the model's domain
            return str(e)
    return out


class ProcessIntegrator:
    """A pool of `workers` processes, each with its own FMU instance."""

    def __init__(self, interval: Interval, workers: int, backend: str):
        fmu = interval.fmu
        ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        self.workers = workers
        self.pool = ctx.Pool(workers, _start_worker, (fmu.factory("towcable-worker"), backend, interval.controls,
                                                      interval.signals, interval.steps, interval.u.copy()))

    def map(self, tasks: list[Task]) -> list[IntervalResult]:
        size = -(-len(tasks) // self.workers)
        blocks = [tasks[i:i + size] for i in range(0, len(tasks), size)]
        out = []
        for result in self.pool.map(_integrate_block, blocks):
            if isinstance(result, str):
                raise IntegrationFailed(result)
            out.extend(result)
        return out

    def close(self) -> None:
        self.pool.terminate()
        self.pool.join()
