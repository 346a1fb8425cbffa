"""Figures drawn in a process of their own, started before the work whose results they
show: matplotlib's import (about half a second) and its first draw then run beside that
work, on a core it leaves idle, and the drawing beside what follows it (the log). If the
figure process is gone (it failed to start, or was killed), its figures are drawn here.

A call's arguments (a trajectory is about 1 MB) go through a file, and only its name
through the pipe: written into the pipe, which holds 64 kB, they would either hold the
caller until the process reads them or, from a thread, take the caller's lock at every
64 kB while the caller computes."""

from __future__ import annotations

import io
import multiprocessing
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import traceback
from importlib import import_module
from multiprocessing.connection import Connection
from typing import Any

NICE = 10  # a figure process takes a core only when the work beside it leaves one idle
CLOSE_WAIT_S = 30.0  # a drawing under way when the work beside it fails: the time it has to finish its files


class FigureError(RuntimeError):
    """A figure call failed in the figure process with an exception that could not be sent."""


def _warm_up() -> None:
    """matplotlib imported and a small figure drawn with what the real ones use (axes,
    ticks, mathtext, a legend, the tight layout, PNG), so that its fonts, parsers and
    renderer are loaded before the first real figure."""
    from towcable.figures import plots

    fig, ax = plots.plt.subplots(figsize=(2, 2))
    ax.plot([0.0, 1.0], [0.0, 1.0], "-o", label="l1")
    ax.fill_between([0.0, 1.0], [0.0, 1.0], -1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("$l_1$ (m/s$^2$)")
    ax.set_title("warm-up")
    ax.legend()
    plots.laid_out(fig).savefig(io.BytesIO(), format="png", dpi=120)
    plots.plt.close(fig)


def _call(module: str, name: str, args: tuple, kwargs: dict) -> Any:
    return getattr(import_module(module), name)(*args, **kwargs)


def _error_reply(e: Exception) -> tuple:
    """("error", the exception, its traceback), the exception as a FigureError if it cannot
    be pickled."""
    trace = traceback.format_exc()
    try:
        pickle.loads(pickle.dumps(e))
    except Exception:
        e = FigureError(repr(e))
    return "error", e, trace


def _taken(path: str) -> tuple:
    """The call pickled in the file at path, which is removed."""
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    finally:
        os.remove(path)


def _serve(conn: Connection, nice: int, folder: str, preload: list[str]) -> None:
    """The figure process: the name of a file holding (module, name, args, kwargs) in,
    ("ok", result) or ("error", exception, traceback) out, until the parent closes the
    connection or is gone; then its folder of calls goes too."""
    os.nice(nice)
    _warm_up()
    for module in preload:
        try:
            import_module(module)
        except ImportError:  # left to the call that needs it, whose error goes to the parent
            pass
    try:
        _answer(conn)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _answer(conn: Connection) -> None:
    """The calls answered, until the parent closes the connection or is gone."""
    while True:
        try:
            path = conn.recv_bytes().decode()
        except (EOFError, OSError):
            return
        try:
            reply = ("ok", _call(*_taken(path)))
        except Exception as e:  # raised in the parent
            reply = _error_reply(e)
        try:
            conn.send(reply)
        except OSError:  # the parent is gone: nobody to answer
            return


class FigureProcess:
    """One process that draws figures; use as a context manager. start(module, name, *args,
    **kwargs) has module.name(*args, **kwargs) called there (its arguments picklable), one
    call at a time; result() waits for it. The parent need not import the module, nor so
    matplotlib."""

    def __init__(self, nice: int = NICE, preload: tuple[str, ...] = ()) -> None:
        """preload: modules the process imports after its warm-up, those of the objects its
        first call will be given (so that taking the call in does not import them)."""
        self._conn, child = multiprocessing.Pipe()
        self._folder = tempfile.mkdtemp(prefix="towcable-figures-")  # the calls' arguments
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}  # the modules this one sees
        self._process = subprocess.Popen([sys.executable, "-P", "-m", __name__, str(child.fileno()), str(nice),
                                          self._folder, *preload], pass_fds=(child.fileno(),),
                                         stdin=subprocess.DEVNULL, env=env,
                                         # Ctrl-C is for this process, not for it; in this session still, where
                                         # its nice value counts (the kernel's autogroups share the CPU between
                                         # sessions whatever their nice values: in a session of its own it took as
                                         # much of the CPU as the whole command beside it)
                                         process_group=0)
        child.close()
        self._call: tuple | None = None  # the call started, its result not yet taken
        self._gone = False

    @property
    def started(self) -> bool:
        """Whether a call is started and its result not yet taken."""
        return self._call is not None

    def start(self, module: str, name: str, *args: Any, **kwargs: Any) -> None:
        if self._call is not None:
            raise RuntimeError("a figure call is under way: take its result() before starting another")
        call = (module, name, args, kwargs)
        message = pickle.dumps(call)  # arguments that cannot be sent fail here
        self._call = call
        if not self._gone:
            fd, path = tempfile.mkstemp(suffix=".pickle", dir=self._folder)
            with os.fdopen(fd, "wb") as f:
                f.write(message)
            try:
                self._conn.send_bytes(path.encode())
            except OSError:  # the figure process is gone
                self._gone = True

    def result(self) -> Any:
        """The started call's result; its exception raised here if it failed."""
        if self._call is None:
            raise RuntimeError("no figure call started")
        call, self._call = self._call, None
        if not self._gone:
            try:
                reply = self._conn.recv()
            except (EOFError, OSError):
                self._gone = True
        if self._gone:  # drawn here: what a dead process could not finish
            return _call(*call)
        if reply[0] == "error":
            raise reply[1] from FigureError(f"in the figure process:\n{reply[2]}")
        return reply[1]

    def close(self) -> None:
        """Stops the process, once a call still under way (the work beside it failed) has
        finished its files or CLOSE_WAIT_S has passed."""
        if self._call is not None and not self._gone:
            self._conn.poll(CLOSE_WAIT_S)
        self._conn.close()
        self._process.terminate()
        self._process.wait()
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> FigureProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


if __name__ == "__main__":  # the module's own names, not __main__'s, in what the process sends
    import_module("towcable.figures.figure_process")._serve(Connection(int(sys.argv[1])), int(sys.argv[2]), sys.argv[3],
                                                    sys.argv[4:])
