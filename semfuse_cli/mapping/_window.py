"""The short time horizon: the per-voxel observations of the last ``n`` scans.

Each voxel's deque holds its per-scan observations from the last ``n`` scans of the run. It is
stored sparsely, one record per scan (the rows the scan observed and their normalised
log-probabilities), in a ring of ``n`` records: a scan leaves every voxel's deque at once when
the ``n + 1``-th newer scan arrives, whether or not it observes those voxels again. Memory is
therefore bounded by the window (``n`` scans times their voxels), not by the map.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I32, I64, Bool, Floats


@dataclass(frozen=True, slots=True, eq=False)
class ScanRecord:
    """One scan's observations, as kept in the window.

    Attributes:
        scan_id: index of the scan in the map's scan table.
        rows: ``(U,) int32`` distinct map rows the scan observed.
        obs: ``(U, C)`` normalised per-scan log-probabilities (Eq. 12 with a uniform prior)
            in the deque dtype (``float16`` or ``float32``).
        dynamic: ``(U,) bool`` whether the observation's most likely class is dynamic
            (only under ``dynamic_policy = "short_only"``, else all False).
    """

    scan_id: int
    rows: I32
    obs: Floats
    dynamic: Bool

    @property
    def nbytes(self) -> int:
        return int(self.rows.nbytes + self.obs.nbytes + self.dynamic.nbytes)


@dataclass(frozen=True, slots=True, eq=False)
class WindowEvidence:
    """The window summed per voxel: what the short horizon and the deque part of the long one
    contribute.

    Attributes:
        rows: ``(W,)`` sorted distinct rows observed within the window (``int64``; voxel
            keys, ``uint64``, for a map on disk).
        total: ``(W, C) float32`` sum of their window observations.
        static: ``(W, C) float32`` the same without dynamic observations.
        has_static: ``(W,) bool`` whether any non-dynamic observation is among them.
    """

    rows: NDArray[Any]
    total: F32
    static: F32
    has_static: Bool

    def lookup(self, rows: NDArray[Any]) -> tuple[Bool, I64]:
        """For map ``rows`` (or keys): whether each is in the window, and its position here."""
        pos = np.searchsorted(self.rows, rows)
        inside = pos < self.rows.shape[0]
        inside[inside] = self.rows[pos[inside]] == rows[inside]
        return inside, np.where(inside, pos, 0)


class ScanWindow:
    """A ring of the last ``n`` :class:`ScanRecord`; ``n = 0`` keeps none."""

    def __init__(self, length: int, num_classes: int) -> None:
        self._length = length
        self._num_classes = num_classes
        self._records: deque[ScanRecord] = deque()
        self._evidence: WindowEvidence | None = None

    def __iter__(self) -> Iterator[ScanRecord]:
        return iter(self._records)

    def __len__(self) -> int:
        return len(self._records)

    @property
    def nbytes(self) -> int:
        return sum(r.nbytes for r in self._records)

    def push(self, record: ScanRecord) -> ScanRecord | None:
        """Add the newest scan; return the one that left the window, if any."""
        self._evidence = None
        self._records.append(record)
        if len(self._records) > self._length:
            return self._records.popleft()
        return None

    def replace(self, records: Iterable[ScanRecord]) -> None:
        """Set the window content (oldest first), e.g. after a merge or a file load."""
        self._records = deque(records)
        self._evidence = None
        if len(self._records) > self._length:
            raise ValueError(f"{len(self._records)} records exceed a window of {self._length}")

    def evidence(self) -> WindowEvidence:
        """Per-voxel sums over the window (cached until the window changes)."""
        if self._evidence is None:
            self._evidence = self._sum()
        return self._evidence

    def _sum(self) -> WindowEvidence:
        records = list(self._records)
        return window_evidence(
            [r.rows for r in records],
            [r.obs for r in records],
            [r.dynamic for r in records],
            self._num_classes,
        )


def window_evidence(
    ids: list[NDArray[Any]],
    obs: list[Floats],
    dynamic: list[Bool],
    num_classes: int,
) -> WindowEvidence:
    """Per-voxel sums over the window's records (oldest first); ``ids`` name each record's
    voxels (map rows, or voxel keys for a map on disk) and become ``WindowEvidence.rows``.

    Each voxel's observations are summed in record order, whatever the ids are, so rows and
    keys give bit-identical sums."""
    if not ids:
        empty = np.zeros((0, num_classes), dtype=np.float32)
        return WindowEvidence(np.zeros(0, np.int64), empty, empty, np.zeros(0, np.bool_))
    all_ids = np.concatenate(ids)
    if all_ids.dtype != np.uint64:
        all_ids = all_ids.astype(np.int64)
    order = np.argsort(all_ids, kind="stable")
    all_ids = all_ids[order]
    values = np.concatenate(obs)[order].astype(np.float32)
    flags = np.concatenate(dynamic)[order]
    starts = _run_starts(all_ids)
    total = np.add.reduceat(values, starts, axis=0) if all_ids.size else values
    values[flags] = 0.0  # zero log-likelihood: the observation contributes nothing
    static = np.add.reduceat(values, starts, axis=0) if all_ids.size else values
    has_static = np.add.reduceat((~flags).astype(np.int64), starts) > 0
    return WindowEvidence(all_ids[starts], total, static, has_static)


def _run_starts(sorted_values: NDArray[Any]) -> I64:
    is_start = np.ones(sorted_values.shape[0], dtype=np.bool_)
    is_start[1:] = sorted_values[1:] != sorted_values[:-1]
    return np.flatnonzero(is_start)
