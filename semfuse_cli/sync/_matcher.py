"""Streaming nearest-stamp matching with memory bounded by a time window.

A reference frame (e.g. a scan) waits until each of its targets is *settled*: either its
stream has delivered a frame newer than ``t + tolerance`` (streams arrive in stamp order,
so nothing closer can come), or the newest stamp on any stream is more than the reorder
window past ``t + tolerance`` (the stream is late or silent), or the input ended. Then the
nearest buffered frame within the tolerance is final. A target can be anchored on another
target instead of the reference (depth on the chosen RGB frame). Buffers drop frames that
no pending or future reference can still match.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass(slots=True)
class Entry:
    """One buffered frame on the common clock."""

    stamp: int
    frame: object
    used: bool = False


class TimeBuffer:
    """The frames of one stream, sorted by stamp."""

    def __init__(self) -> None:
        self._stamps: list[int] = []
        self._entries: list[Entry] = []
        self.newest: int | None = None

    def __len__(self) -> int:
        return len(self._entries)

    def insert(self, entry: Entry) -> bool:
        """Add a frame; returns True when it is older than the newest one (out of order)."""
        late = self.newest is not None and entry.stamp < self.newest
        pos = bisect.bisect_right(self._stamps, entry.stamp)
        self._stamps.insert(pos, entry.stamp)
        self._entries.insert(pos, entry)
        self.newest = entry.stamp if self.newest is None else max(self.newest, entry.stamp)
        return late

    def nearest(self, stamp: int) -> Entry | None:
        """The frame closest in time (ties: the earlier one), or None when empty."""
        if not self._entries:
            return None
        pos = bisect.bisect_left(self._stamps, stamp)
        best: Entry | None = None
        for i in (pos - 1, pos):
            if 0 <= i < len(self._entries):
                cand = self._entries[i]
                if best is None or abs(cand.stamp - stamp) < abs(best.stamp - stamp):
                    best = cand
        return best

    def prune(self, before: int) -> int:
        """Drop frames older than ``before``; returns how many of them were never used."""
        cut = bisect.bisect_left(self._stamps, before)
        unused = sum(1 for e in self._entries[:cut] if not e.used)
        del self._stamps[:cut]
        del self._entries[:cut]
        return unused

    def unused(self) -> int:
        return sum(1 for e in self._entries if not e.used)


@dataclass(frozen=True, slots=True)
class TargetSpec:
    """One stream to match against each reference.

    ``anchor`` is None to match against the reference stamp, or the kind of an earlier
    target whose chosen frame's stamp to match against.
    """

    kind: str
    tolerance_ns: int
    anchor: str | None = None


@dataclass(frozen=True, slots=True)
class Resolution:
    """The outcome of one target for one reference.

    ``attempted`` is False when the anchor had no frame (so this target was not matched).
    ``nearest_dt_ns`` is the time to the closest buffered frame even when outside the
    tolerance (for error messages), or None when the stream had none.
    """

    entry: Entry | None
    attempted: bool
    anchor_stamp: int | None
    nearest_dt_ns: int | None


@dataclass(slots=True)
class Pending:
    """A reference frame waiting for its targets."""

    stamp: int
    frame: object
    resolved: dict[str, Resolution] = field(default_factory=dict)


class NearestMatcher:
    """Matches each reference frame to the nearest frame of every target stream."""

    def __init__(self, targets: Sequence[TargetSpec], reorder_window_ns: int) -> None:
        kinds = [t.kind for t in targets]
        for i, spec in enumerate(targets):
            if spec.anchor is not None and spec.anchor not in kinds[:i]:
                raise ValueError(f"target {spec.kind!r} is anchored on unknown {spec.anchor!r}")
        self.targets = tuple(targets)
        self.window = reorder_window_ns
        self.buffers = {t.kind: TimeBuffer() for t in targets}
        self.pending: list[Pending] = []
        self.watermark: int | None = None
        self.unused_dropped = dict.fromkeys(kinds, 0)
        self._specs = {t.kind: t for t in targets}

    def is_late(self, stamp: int) -> bool:
        """True when ``stamp`` is already behind the reorder window."""
        return self.watermark is not None and stamp < self.watermark - self.window

    def add_target(self, kind: str, stamp: int, frame: object) -> bool:
        """Buffer a target frame; returns True when it arrived out of order."""
        self._see(stamp)
        return self.buffers[kind].insert(Entry(stamp, frame))

    def add_reference(self, stamp: int, frame: object) -> None:
        self._see(stamp)
        keys = [p.stamp for p in self.pending]
        self.pending.insert(bisect.bisect_right(keys, stamp), Pending(stamp, frame))

    def ready(self, final: bool = False) -> list[Pending]:
        """Pop every reference at the head of the queue whose targets are all settled."""
        done: list[Pending] = []
        while self.pending and self._settle(self.pending[0], final):
            done.append(self.pending.pop(0))
        self._prune(final)
        return done

    # ------------------------------------------------------------------------ internals
    def _see(self, stamp: int) -> None:
        self.watermark = stamp if self.watermark is None else max(self.watermark, stamp)

    def _is_settled(self, kind: str, stamp: int, tolerance: int, final: bool) -> bool:
        if final:
            return True
        limit = stamp + tolerance
        newest = self.buffers[kind].newest
        if newest is not None and newest > limit:
            return True
        return self.watermark is not None and self.watermark - self.window > limit

    def _settle(self, item: Pending, final: bool) -> bool:
        for spec in self.targets:
            if spec.kind in item.resolved:
                continue
            if spec.anchor is None:
                anchor_stamp: int | None = item.stamp
            else:
                anchor = item.resolved[spec.anchor].entry
                anchor_stamp = None if anchor is None else anchor.stamp
            if anchor_stamp is None:
                item.resolved[spec.kind] = Resolution(None, False, None, None)
                continue
            if not self._is_settled(spec.kind, anchor_stamp, spec.tolerance_ns, final):
                return False
            near = self.buffers[spec.kind].nearest(anchor_stamp)
            dt = None if near is None else near.stamp - anchor_stamp
            hit = near if dt is not None and abs(dt) <= spec.tolerance_ns else None
            if hit is not None:
                hit.used = True
            item.resolved[spec.kind] = Resolution(hit, True, anchor_stamp, dt)
        return True

    def _prune(self, final: bool) -> None:
        if self.watermark is None:
            return
        horizon = self.watermark - self.window
        if self.pending:
            horizon = min(horizon, self.pending[0].stamp)
        for spec in self.targets:
            reach = spec.tolerance_ns
            if spec.anchor is not None:
                reach += self._specs[spec.anchor].tolerance_ns
            buf = self.buffers[spec.kind]
            if final and not self.pending and buf.newest is not None:
                self.unused_dropped[spec.kind] += buf.prune(buf.newest + 1)
            else:
                self.unused_dropped[spec.kind] += buf.prune(horizon - reach)
