"""Helpers shared by the benchmarks: timing against a peer in the same run."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_rate(fn: Callable[[], object], items: int, repeats: int = 5) -> float:
    """Items per second of the fastest of ``repeats`` runs of ``fn`` (which
    processes ``items`` items). The best run is the one least disturbed by
    the other jobs of a shared machine."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return items / best


def best_time(fn: Callable[[], object], repeats: int = 3) -> float:
    """Seconds of the fastest of ``repeats`` runs of ``fn``."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best
