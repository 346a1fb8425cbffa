"""Figures drawn in a process of their own, started before the work whose results they
show: matplotlib's import (about half a second) and its first draw then run on the second
core beside that work. If that process is gone (it failed to start, or was killed), the
figures are drawn here instead."""

from __future__ import annotations

import io
import multiprocessing
import os
import signal
import subprocess
import sys
from importlib import import_module
from multiprocessing.connection import Connection
from typing import Any


def _warm_up() -> None:
    """matplotlib imported and a small figure drawn with what the real ones use (axes,
    ticks, mathtext, a legend, the tight layout, PNG), so that its fonts, parsers and
    renderer are loaded before the first real figure."""
    from towcable import plots

    fig, ax = plots.plt.subplots(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], "-o", label="l1")
    ax.fill_between([0.0, 1.0], [0.0, 1.0], -1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("$l_1$ (m/s$^2$)")
    ax.set_title("warm-up")
    ax.legend()
    fig.tight_layout()
    fig.savefig(io.BytesIO(), format="png", dpi=120)
    plots.plt.close(fig)


def _call(module: str, name: str, args: tuple) -> Any:
    return getattr(import_module(module), name)(*args)


def _serve(conn: Connection, nice: int) -> None:
    """The figure process: (module, name, args) in, ("ok", result) or ("error", exception)
    out, until the parent closes the connection. Ctrl-C is for the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(nice)
    _warm_up()
    while True:
        try:
            call = conn.recv()
        except EOFError:
            return
        try:
            reply = ("ok", _call(*call))
        except Exception as e:  # the parent raises it
            reply = ("error", e)
        conn.send(reply)


class FigureProcess:
    """One process that draws figures; use as a context manager. start(module, name,
    *args) has module.name(*args) called there (args picklable), and result() waits for
    the earliest started call's result; the parent need not import the module, nor so
    matplotlib. draw() is the two in one. nice: the process's niceness (added to this one's),
    for it to take a core only when the work beside it leaves one idle."""

    def __init__(self, nice: int = 0) -> None:
        self._conn, child = multiprocessing.Pipe()
        self._process = subprocess.Popen([sys.executable, "-m", __name__, str(child.fileno()), str(nice)],
                                         pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL)
        child.close()
        self._pending: list[tuple] = []  # calls started, their results not yet taken
        self._gone = False

    def start(self, module: str, name: str, *args: Any) -> None:
        call = (module, name, args)
        self._pending.append(call)
        if not self._gone:
            try:
                self._conn.send(call)
            except OSError:  # the figure process is gone
                self._gone = True

    def result(self) -> Any:
        call = self._pending.pop(0)
        if not self._gone:
            try:
                status, value = self._conn.recv()
            except (EOFError, OSError):
                self._gone = True
        if self._gone:
            return _call(*call)
        if status == "error":
            raise value
        return value

    def draw(self, module: str, name: str, *args: Any) -> Any:
        self.start(module, name, *args)
        return self.result()

    def close(self) -> None:
        """Closes the connection and stops the process, which has nothing left to do:
        not waiting for its interpreter to wind down (matplotlib's included)."""
        self._conn.close()
        self._process.terminate()
        self._process.wait()

    def __enter__(self) -> FigureProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[1])), int(sys.argv[2]))
