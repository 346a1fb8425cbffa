"""Where built files go: the tests into a cache of their own, and a cache that cannot be
written says so in a line that names it and the variable that moves it."""

import os
import subprocess
import sys

import pytest

from towcable.fmi import integrator
from towcable.fmi.compiled import CACHE_ENV, CacheError, built, cache_root


def test_the_tests_build_into_a_cache_of_their_own_not_the_users(fmu_path, session_cache, user_cache):
    assert os.environ[CACHE_ENV] == str(session_cache) and cache_root() == session_cache
    assert session_cache.resolve() != user_cache.resolve()
    fmu = fmu_path(6).resolve()
    assert fmu.is_relative_to(session_cache.resolve()) and not fmu.is_relative_to(user_cache.resolve())
    seen = subprocess.run([sys.executable, "-c", "from towcable.fmi.compiled import cache_root; print(cache_root())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    assert seen == str(session_cache)  # and so every command a test runs


def test_an_unwritable_cache_is_named_with_its_variable(monkeypatch):
    monkeypatch.setenv(CACHE_ENV, "/proc/towcable-cache")
    with pytest.raises(CacheError, match=r"the cache /proc/towcable-cache \(\$TOWCABLE_CACHE\) cannot be written"):
        built(*integrator.SOURCES)


def test_the_command_says_in_one_line_that_the_cache_cannot_be_written():
    env = {**os.environ, CACHE_ENV: "/proc/towcable-cache"}
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "build-fmu", "--links", "2"], capture_output=True,
                       text=True, env=env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "the cache /proc/towcable-cache ($TOWCABLE_CACHE) cannot be written" in r.stderr
    assert "set TOWCABLE_CACHE to a writable folder" in r.stderr
