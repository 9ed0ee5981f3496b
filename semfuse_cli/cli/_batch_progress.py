"""The progress bars of ``semfuse batch`` and ``process --workers``: flights (or windows)
finished, and scans stored over all of them."""

from __future__ import annotations

from typing import Any

from tqdm import tqdm

from semfuse_cli.batch.engines import Listener
from semfuse_cli.batch.jobs import FlightJob, FlightResult


class ProgressBars(Listener):
    """Two bars: jobs finished (``unit``: flight or window) and scans stored."""

    def __init__(self, jobs: int, unit: str = "flight") -> None:
        self.job_bar: tqdm[Any] | None = None
        if jobs > 1 or unit == "flight":
            self.job_bar = tqdm(total=jobs, unit=unit, desc=f"{unit}s", position=0)
        self.scan_bar: tqdm[Any] = tqdm(
            total=0, unit="scan", desc="scans", position=1, dynamic_ncols=True
        )
        self._done: dict[int, int] = {}
        self._expected: dict[int, int] = {}

    def started(self, job: FlightJob) -> None:
        pass

    def scans(self, index: int, done: int, expected: int | None) -> None:
        self._done[index] = done
        if expected is not None:
            self._expected[index] = max(expected, done)
        self.scan_bar.total = sum(self._expected.values())
        self.scan_bar.update(sum(self._done.values()) - self.scan_bar.n)

    def finished(self, result: FlightResult) -> None:
        if self.job_bar is not None:
            self.job_bar.update(1)

    def close(self) -> None:
        self.scan_bar.close()
        if self.job_bar is not None:
            self.job_bar.close()
