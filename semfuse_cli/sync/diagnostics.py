"""Streaming accumulators behind :class:`~semfuse_cli.sync.records.SyncDiagnostics`.

Memory is constant per pair: a fixed histogram and running sums, never the list of
differences.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from semfuse_cli.sync.records import PairDiagnostics


class PairStats:
    """Accumulates one sensor pair's matches."""

    def __init__(self, reference: str, target: str, tolerance_ns: int, bins: int) -> None:
        self.reference = reference
        self.target = target
        self.tolerance_ns = tolerance_ns
        span = max(tolerance_ns, 1)
        self.edges = np.linspace(-span, span, bins + 1).round().astype(np.int64)
        self.counts = np.zeros(bins, dtype=np.int64)
        self.matched = 0
        self.unmatched = 0
        self.unused_targets = 0
        self._sum = 0
        self._sum_abs = 0
        self._worst: int | None = None

    def add_match(self, dt_ns: int) -> None:
        self.matched += 1
        self._sum += dt_ns
        self._sum_abs += abs(dt_ns)
        self._worst = abs(dt_ns) if self._worst is None else max(self._worst, abs(dt_ns))
        # Matches lie within the tolerance, so the clip only guards the outer edges.
        slot = int(np.searchsorted(self.edges, dt_ns, side="right")) - 1
        self.counts[min(max(slot, 0), self.counts.size - 1)] += 1

    def add_miss(self) -> None:
        self.unmatched += 1

    def snapshot(self) -> PairDiagnostics:
        n = self.matched
        return PairDiagnostics(
            reference=self.reference,
            target=self.target,
            tolerance_ns=self.tolerance_ns,
            matched=n,
            unmatched=self.unmatched,
            unused_targets=self.unused_targets,
            histogram_edges_ns=tuple(int(e) for e in self.edges),
            histogram_counts=tuple(int(c) for c in self.counts),
            worst_skew_ns=self._worst,
            mean_dt_ns=self._sum / n if n else None,
            mean_abs_dt_ns=self._sum_abs / n if n else None,
        )


class Counts:
    """Named counters (frames in, skips by reason, ...), reported as plain dicts."""

    def __init__(self) -> None:
        self._counter: Counter[str] = Counter()

    def add(self, key: str, n: int = 1) -> None:
        self._counter[key] += n

    def get(self, key: str) -> int:
        return self._counter[key]

    def as_dict(self) -> dict[str, int]:
        return dict(sorted(self._counter.items()))
