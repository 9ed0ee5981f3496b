"""Per-stage latency, throughput and CPU load of a run (the paper's Table III, for a CPU).

Example::

    timer = StageTimer()
    with timer.stage("rgb_segmentation"):
        scores = model.predict(frame)
    timer.summary()   # {"rgb_segmentation": {"count": 1, "mean_ms": ..., "p50_ms": ...}}
"""

from __future__ import annotations

import os
import resource
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")
R = TypeVar("R")


_HELPED = threading.local()


def thread_cpu_s() -> float:
    """CPU seconds of the calling thread, plus those its :func:`helper_map` calls spent on
    other threads."""
    return time.thread_time() + getattr(_HELPED, "cpu_s", 0.0)


def helper_map(executor: Executor, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
    """``[fn(x) for x in items]`` run on ``executor``'s threads, their CPU time counted as
    the calling thread's (:func:`thread_cpu_s`), so a stage that hands work out is timed
    whole."""

    def timed(item: T) -> tuple[R, float]:
        c0 = time.thread_time()
        return fn(item), time.thread_time() - c0

    results = list(executor.map(timed, items))
    _HELPED.cpu_s = getattr(_HELPED, "cpu_s", 0.0) + sum(cpu for _, cpu in results)
    return [value for value, _ in results]


@dataclass(slots=True)
class StageTimer:
    """Wall-clock and thread-CPU milliseconds per call of each named stage, and the run's CPU.

    The wall time of a stage includes waiting for the other threads (the GIL, a busy core);
    its CPU time (``time.thread_time`` of the calling thread) is the work the stage did.
    """

    samples: dict[str, list[float]] = field(default_factory=dict)
    cpu_samples: dict[str, list[float]] = field(default_factory=dict)
    _wall0: float = field(default_factory=time.perf_counter)
    _cpu0: float = field(default_factory=time.process_time)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as one call of ``name`` (its CPU: this thread's, and that of the
        work it handed to helper threads, :func:`helper_map`)."""
        t0, c0 = time.perf_counter(), thread_cpu_s()
        try:
            yield
        finally:
            self.add(name, (time.perf_counter() - t0) * 1e3, (thread_cpu_s() - c0) * 1e3)

    def add(self, name: str, ms: float, cpu_ms: float | None = None) -> None:
        """Record one call of ``name`` that took ``ms`` milliseconds (``cpu_ms`` of CPU)."""
        self.samples.setdefault(name, []).append(ms)
        if cpu_ms is not None:
            self.cpu_samples.setdefault(name, []).append(cpu_ms)

    def wall_s(self) -> float:
        """Seconds since the timer was created."""
        return time.perf_counter() - self._wall0

    def cpu_s(self) -> float:
        """CPU seconds this process used since the timer was created (all threads)."""
        return time.process_time() - self._cpu0

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage: calls, total seconds, mean and p50/p90/p99/max milliseconds (wall).

        Stages timed with :meth:`stage` also report ``cpu_total_s`` and ``cpu_mean_ms``: the
        calling thread's CPU time, which other threads' load does not inflate.
        """
        out: dict[str, dict[str, float]] = {}
        for name, values in self.samples.items():
            a = np.asarray(values, dtype=np.float64)
            p50, p90, p99 = np.percentile(a, [50, 90, 99])
            out[name] = {
                "count": int(a.size),
                "total_s": round(float(a.sum()) / 1e3, 4),
                "mean_ms": round(float(a.mean()), 3),
                "p50_ms": round(float(p50), 3),
                "p90_ms": round(float(p90), 3),
                "p99_ms": round(float(p99), 3),
                "max_ms": round(float(a.max()), 3),
            }
            cpu = self.cpu_samples.get(name)
            if cpu:
                out[name]["cpu_total_s"] = round(sum(cpu) / 1e3, 4)
                out[name]["cpu_mean_ms"] = round(sum(cpu) / len(cpu), 3)
        return out

    def load(self, outputs: dict[str, int]) -> dict[str, Any]:
        """CPU load and output rates, in the style of the paper's Table III.

        ``cpu_load_percent`` is CPU time over wall time (100 % = one core busy), measured
        for the whole run, so it includes decoding, inference, fusion, mapping and writing.
        """
        return load_figures(self.wall_s(), self.cpu_s(), peak_rss_mib(), outputs)


def load_figures(
    wall_s: float, cpu_s: float, peak_mib: float, outputs: Mapping[str, int]
) -> dict[str, Any]:
    """``run.json``'s ``load``: wall and CPU seconds, CPU load (100 % = one core busy), the
    cores, the peak memory and ``<output>_per_s`` for each count in ``outputs``."""
    wall = max(wall_s, 1e-9)
    return {
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu_s, 3),
        "cpu_load_percent": round(100.0 * cpu_s / wall, 1),
        "cores": os.cpu_count() or 1,
        "peak_rss_mib": round(peak_mib, 1),
        **{f"{name}_per_s": round(count / wall, 3) for name, count in outputs.items()},
    }


def peak_rss_mib() -> float:
    """The process's peak resident memory so far, in MiB (Linux and macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if os.uname().sysname != "Darwin" else peak / (1024.0 * 1024.0)
