"""Shared fixtures, and a leak check of every test: what a test's body starts
(threads, child processes, sockets, open files) must be gone once its
fixtures are torn down, or the test errors at teardown naming what is left
(``@pytest.mark.leaks_ok`` for a test whose point is something it leaves)."""

from __future__ import annotations

import gc
import os
from collections.abc import Generator

import pytest
from _pytest.logging import caplog_records_key

from .support.leaks import Snapshot, leaked, snapshot

BEFORE = pytest.StashKey[Snapshot]()


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker more than the cores. The cross-process tests
    spend most of their time waiting on real time (slews at the simulated 1
    and 0.5 deg/s, daemons starting): with a worker per core the suite kept
    1.3 of 2 cores busy; docs/benchmarks.md ("CI's time") has the figures."""
    return (os.cpu_count() or 1) + 1


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Generator[None, None, None]:
    # after the fixtures are set up: what a module's fixtures hold is theirs
    item.stash[BEFORE] = snapshot()
    yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(
    item: pytest.Item, nextitem: pytest.Item | None
) -> Generator[None, None, None]:
    yield
    before = item.stash.get(BEFORE, None)
    if before is None or item.get_closest_marker("leaks_ok") is not None:
        return
    funcargs = getattr(item, "funcargs", None)
    if isinstance(funcargs, dict):
        funcargs.clear()  # torn down already; pytest lets go of them only after this hook
    _drop_log_tracebacks(item)
    gc.collect()  # what only a finaliser closes (a Harness dropped by its test)
    left = leaked(before)
    if left:
        raise AssertionError(f"{item.nodeid} left behind: " + "; ".join(left[:10]))


def _drop_log_tracebacks(item: pytest.Item) -> None:
    """The log records pytest keeps for the test's report hold what was logged
    with them (an exception's traceback, its frames, the objects of the test):
    their text is taken already, so they let go of the rest."""
    for records in item.stash.get(caplog_records_key, {}).values():
        for record in records:
            record.exc_info = None
            record.args = ()
