import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from towcable.figures.figure_process import FigureError, FigureProcess

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _draw(figures, module, name, *args):
    """A call through the figure process, waited for."""
    figures.start(module, name, *args)
    return figures.result()


def _shapes_arguments(path):
    """A straight two-link cable at three instants, for plots.cable_shapes."""
    t = np.array([0.0, 2.0, 4.0])
    tow = np.column_stack([40.0 * t, np.full(3, 100.0)])
    masses = np.stack([tow + [-50.0, -20.0], tow + [-100.0, -40.0]], axis=1)
    return t, tow, masses, path, "two links"


def test_the_figure_process_yields_the_cpu_to_the_work_beside_it_and_ignores_its_ctrl_c():
    """In this session (the kernel's autogroups would otherwise share the CPU between the
    sessions whatever their nice values), at its own nice value, in a process group of its
    own, which a terminal's Ctrl-C to this one's does not reach."""
    with FigureProcess(nice=7) as figures:
        child = _draw(figures, "os", "getpid")
        assert os.getsid(child) == os.getsid(0)
        assert os.getpgid(child) == child != os.getpgid(0)
        assert os.getpriority(os.PRIO_PROCESS, child) == os.getpriority(os.PRIO_PROCESS, 0) + 7


def test_figures_are_drawn_in_a_process_of_their_own(tmp_path):
    with FigureProcess() as figures:
        assert _draw(figures, "os", "getpid") != os.getpid()
        path = _draw(figures, "towcable.figures.plots", "cable_shapes", *_shapes_arguments(tmp_path / "shapes.png"))
    assert path == tmp_path / "shapes.png"
    assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_a_figure_laid_out_is_drawn_once_per_file_it_is_saved_to(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from towcable.figures import plots
    from towcable.figures.study_figures import _save

    draws = []
    original = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda fig, renderer: draws.append(fig) or original(fig, renderer))
    plots.cable_shapes(*_shapes_arguments(tmp_path / "shapes.png"))
    assert len(draws) == 1
    fig, ax = plots.plt.subplots()
    ax.plot([0.0, 1.0], [1.0, 0.0])
    assert [p.suffix for p in _save(fig, tmp_path, "line")] == [".png", ".svg"] and len(draws) == 3


def test_an_error_in_the_figure_process_is_raised_in_the_caller():
    with FigureProcess() as figures:
        with pytest.raises(ValueError, match="math domain error"):
            _draw(figures, "math", "sqrt", -1.0)
        assert _draw(figures, "math", "sqrt", 4.0) == 2.0  # and the process goes on


def test_an_exception_that_cannot_be_sent_is_raised_as_a_figure_error_with_its_traceback():
    with FigureProcess() as figures:
        with pytest.raises(FigureError, match="holds a function") as raised:
            _draw(figures, "figure_calls", "fail_unpicklably")
    assert "in fail_unpicklably" in str(raised.value.__cause__)


def test_one_call_at_a_time():
    with FigureProcess() as figures:
        figures.start("os", "getpid")
        with pytest.raises(RuntimeError, match="take its result"):
            figures.start("os", "getpid")
        assert figures.started and figures.result() != os.getpid() and not figures.started


def test_arguments_larger_than_the_pipe_do_not_hold_the_caller_while_the_process_warms_up():
    payload = np.arange(2_000_000, dtype=float)  # 16 MB, where a pipe holds 64 kB
    with FigureProcess() as figures:  # still importing matplotlib: it reads its first call after that
        figures.start("figure_calls", "received", payload)
        returned = time.time()
        began, total = figures.result()
    assert total == payload.sum()
    assert began - returned > 0.1  # start() returned before the process took the call in


def test_the_modules_of_the_objects_a_call_will_be_given_are_imported_ahead():
    with FigureProcess(preload=("towcable.problem.scenario",)) as figures:
        assert _draw(figures, "figure_calls", "imported", "towcable.problem.scenario")
    with FigureProcess() as figures:
        assert not _draw(figures, "figure_calls", "imported", "towcable.problem.scenario")


def test_a_module_to_preload_that_cannot_be_imported_leaves_the_process_serving():
    with FigureProcess(preload=("no_such_module",)) as figures:
        assert _draw(figures, "os", "getpid") != os.getpid()
        with pytest.raises(ModuleNotFoundError, match="no_such_module"):
            _draw(figures, "no_such_module", "anything")


def test_a_calls_arguments_leave_no_file_behind():
    with FigureProcess() as figures:
        folder = figures._folder
        assert _draw(figures, "figure_calls", "received", np.ones(3))[1] == 3.0
        assert os.listdir(folder) == []  # taken in and removed
        figures.start("figure_calls", "pid_after", 5.0)  # under way when the work beside it fails
        figures._process.kill()
    assert not os.path.exists(folder)


def test_arguments_that_cannot_be_sent_are_refused_by_start():
    with FigureProcess() as figures:
        with pytest.raises(AttributeError, match="local object"):
            figures.start("os", "getpid", lambda: None)
        assert not figures.started
        assert _draw(figures, "os", "getpid") != os.getpid()


def test_a_call_the_figure_process_dies_in_is_made_in_the_caller():
    with FigureProcess() as figures:
        _draw(figures, "os", "getpid")  # the process has started and serves
        figures.start("figure_calls", "pid_after", 1.0)
        figures._process.kill()
        assert figures.result() == os.getpid()


def test_figures_are_drawn_in_the_caller_when_the_figure_process_is_gone(tmp_path):
    with FigureProcess() as figures:
        figures._process.kill()
        figures._process.wait()
        assert _draw(figures, "os", "getpid") == os.getpid()
        path = _draw(figures, "towcable.figures.plots", "cable_shapes", *_shapes_arguments(tmp_path / "shapes.png"))
    assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_the_solve_command_draws_its_figures_without_matplotlib_in_its_own_process(tmp_path):
    script = textwrap.dedent(f"""
        import sys
        from towcable.cli import main
        code = main(["solve", "--out", {str(tmp_path)!r}, "--no-log", "--max-iterations", "3"])
        print(code, "matplotlib" in sys.modules)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert r.stdout.split()[-2:] == ["1", "False"], r.stderr  # a failed solve, still re-simulated and drawn
    for name in ("controls.png", "tension.png", "cable_shapes.png"):
        assert (tmp_path / name).read_bytes().startswith(PNG_SIGNATURE)


def test_the_figure_process_ends_quietly_when_its_parent_is_killed():
    script = textwrap.dedent("""
        import sys, time
        from towcable.figures.figure_process import FigureProcess
        figures = FigureProcess()
        figures.start("os", "getpid")
        figures.result()
        figures.start("figure_calls", "pid_after", 1.0)
        print(figures._process.pid, figures._folder, flush=True)
        time.sleep(60)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    child, folder = parent.stdout.readline().split()
    child = int(child)
    parent.kill()
    _, err = parent.communicate(timeout=30)
    for _ in range(100):  # it answers its call into the closed connection, then ends
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("the figure process outlived its parent by 10 s")
    assert "Traceback" not in err
    assert not os.path.exists(folder)  # its calls' folder went with it
