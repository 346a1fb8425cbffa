"""Functions the figure-process tests have called in a figure process (found there on the
test's own path)."""

import os
import time


def pid_after(seconds: float) -> int:
    time.sleep(seconds)
    return os.getpid()


class Unpicklable(Exception):
    def __init__(self):
        super().__init__("holds a function")
        self.callback = lambda: None


def received(payload) -> tuple[float, float]:
    """When the call began here (time.time()), and the sum of what it was sent."""
    return time.time(), float(payload.sum())


def fail_unpicklably() -> None:
    raise Unpicklable()


def imported(module: str) -> bool:
    """Whether the module was imported here before this call."""
    import sys

    return module in sys.modules
