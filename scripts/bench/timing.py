"""The timing the benchmark scripts share: the best wall time of repeated calls."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_ms(fn: Callable[[], object], repeats: int = 10, *, warm_up: bool = False) -> float:
    """The fastest of ``repeats`` calls of ``fn``, in ms; ``warm_up``: one untimed call
    first (for what allocates on its first run, such as inference sessions)."""
    if warm_up:
        fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3
