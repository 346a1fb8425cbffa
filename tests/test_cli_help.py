"""The command tells what it is: its version, and for every subcommand a description and
the defaults of its options."""

import argparse
import subprocess
import sys

import pytest

import towcable
from towcable.cli import build_parser


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_version_is_the_packages():
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"towcable {towcable.__version__}"


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_subcommand_describes_itself_and_gives_its_defaults(command):
    parser = _subcommands()[command]
    text = parser.format_help()
    assert parser.description and len(parser.description) > len(command) + 40
    assert " ".join(parser.description.split()[:4]) in " ".join(text.split())
    for action in parser._actions:
        nothing = action.default is None or action.default is False or action.default in ([], argparse.SUPPRESS)
        if action.help and not nothing:
            assert "default" in action.help or f"(default: {action.default})" in " ".join(text.split()), action.dest


def test_the_help_says_where_a_study_puts_its_results_and_that_solved_cases_are_reused():
    text = " ".join(_subcommands()["study"].format_help().split())
    assert "(default: out/study)" in text and "(default: logs)" in text
    assert "Cases already solved" in text and "are reused" in text and "--force solves them again" in text
    assert "(default: the study's name; a custom study's: its scenario's name and the swept keys)" in text
