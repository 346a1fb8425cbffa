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


def fail_unpicklably() -> None:
    raise Unpicklable()
