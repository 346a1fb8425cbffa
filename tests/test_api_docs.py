"""The Python API for logs and studies: exported from towcable, and the examples in their
docstrings run as written."""

import doctest

import pytest

import towcable
from towcable.logs import runlog
from towcable.studies import case as study_case, sweep as study


def test_the_api_exports_reading_logs_and_running_studies():
    assert towcable.read_log is runlog.read and towcable.RunLog is runlog.RunLog
    assert towcable.run_study is study.run_study and towcable.custom_cases is study.custom_cases
    assert towcable.paper_cases is study.paper_cases
    assert towcable.Case is study_case.Case and towcable.Outcome is study_case.Outcome
    assert all(getattr(towcable, name) is not None for name in towcable.__all__)
    for name in ("read_log", "run_study"):
        assert f"{name}(" in towcable.__doc__


@pytest.mark.parametrize("function", [runlog.read, study.run_study], ids=["read_log", "run_study"])
def test_the_docstring_example_runs(function):
    (test,) = doctest.DocTestFinder().find(function, globs={})
    assert len(test.examples) >= 3
    runner = doctest.DocTestRunner()
    runner.run(test)
    assert runner.summarize(verbose=False).failed == 0
