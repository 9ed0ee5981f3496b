"""What is in a log: per-topic counts, rates, jitter, gaps and sensor roles."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from semfuse_cli.logs._log import Log
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.roles import Role, topic_roles

_ENCODING_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
GAP_FACTOR = 3.0  # a gap is an interval longer than this many nominal periods


@dataclass(frozen=True, slots=True)
class Gap:
    start_ns: int
    end_ns: int

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9


@dataclass(frozen=True, slots=True)
class TopicStats:
    """Timing of one topic. Rates use log times; ``jitter_ms`` is the std of the intervals."""

    topic: str
    type: str
    count: int
    first_ns: int | None
    last_ns: int | None
    rate_hz: float | None
    jitter_ms: float | None
    period_ms: float | None  # nominal period: the median interval
    gaps: tuple[Gap, ...]
    roles: tuple[Role, ...]
    encoding: str | None


@dataclass(frozen=True, slots=True)
class CountMismatch:
    """A topic whose message count in the log's index or metadata is not what was read."""

    topic: str
    declared: int
    read: int


@dataclass(frozen=True, slots=True)
class LogSummary:
    path: str
    start_ns: int | None
    end_ns: int | None
    topics: tuple[TopicStats, ...]
    damage: str | None
    mismatches: tuple[CountMismatch, ...] = ()

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: one entry per topic with ``topic``, ``type``, ``count``, ..."""
        topics = []
        for t in self.topics:
            entry = asdict(t)
            entry["roles"] = [r.value for r in t.roles]
            entry["gaps"] = [
                {"start_ns": g.start_ns, "end_ns": g.end_ns, "duration_s": g.duration_s}
                for g in t.gaps
            ]
            topics.append(entry)
        return {
            "path": self.path,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "message_count": sum(t.count for t in self.topics),
            "damage": self.damage,
            "count_mismatches": [asdict(m) for m in self.mismatches],
            "topics": topics,
        }


def first_encodings(log: Log, topics: Sequence[str]) -> dict[str, str]:
    """Encoding (or compressed format) of each image topic's first message."""
    found: dict[str, str] = {}
    for topic in topics:
        for msg in log.messages(topics=[topic]):
            raw = msg.msgtype == "sensor_msgs/msg/Image"
            found[topic] = str(msg.data.encoding if raw else msg.data.format)
            break
    return found


@dataclass(frozen=True, slots=True)
class HeaderSample:
    """The headers of a topic's first messages: the frame id, and how far the header
    stamps are from the log (recording) times."""

    topic: str
    frame_id: str
    offsets_ns: tuple[int, ...]  # header stamp - log time, per message read

    @property
    def offset_ns(self) -> int:
        """The median offset (a late message or two do not move it)."""
        return int(np.median(np.asarray(self.offsets_ns, dtype=np.int64)))


def _header(data: Any) -> Any:
    header = getattr(data, "header", None)
    if header is None:  # TFMessage: the first transform's header
        transforms = getattr(data, "transforms", None)
        if transforms:
            header = getattr(transforms[0], "header", None)
    return header


def header_samples(log: Log, topics: Sequence[str], count: int = 3) -> dict[str, HeaderSample]:
    """The headers of the first ``count`` messages of each topic (topics without a header,
    or without messages, are left out)."""
    found: dict[str, HeaderSample] = {}
    for topic in topics:
        frame_id, offsets = "", []
        for msg in log.messages(topics=[topic]):
            header = _header(msg.data)
            if header is None:
                break
            stamp = stamp_ns(header.stamp)
            frame_id = str(header.frame_id).lstrip("/")
            offsets.append(stamp - msg.log_time_ns)
            if len(offsets) >= count:
                break
        if offsets:
            found[topic] = HeaderSample(topic, frame_id, tuple(offsets))
    return found


def _stats(topic: str, msgtype: str, stamps: list[int], encoding: str | None) -> TopicStats:
    times = np.asarray(stamps, dtype=np.int64)
    rate = jitter = period = None
    gaps: tuple[Gap, ...] = ()
    if times.size >= 2:
        dt = np.diff(times)
        span = int(times[-1] - times[0])
        rate = (times.size - 1) / (span * 1e-9) if span > 0 else None
        jitter = float(np.std(dt)) * 1e-6
        nominal = float(np.median(dt))
        period = nominal * 1e-6
        if nominal > 0:
            idx = np.flatnonzero(dt > GAP_FACTOR * nominal)
            gaps = tuple(Gap(int(times[i]), int(times[i + 1])) for i in idx)
    return TopicStats(
        topic=topic,
        type=msgtype,
        count=int(times.size),
        first_ns=int(times[0]) if times.size else None,
        last_ns=int(times[-1]) if times.size else None,
        rate_hz=rate,
        jitter_ms=jitter,
        period_ms=period,
        gaps=gaps,
        roles=topic_roles(topic, msgtype, encoding),
        encoding=encoding,
    )


def summarize_log(log: Log) -> LogSummary:
    """Read every message's stamp once (no decoding) and summarize each topic."""
    summaries = log.topics
    stamps: dict[str, list[int]] = {t: [] for t in summaries}
    for topic, stamp in log.stamps():
        stamps[topic].append(stamp)
    images = [t for t, s in summaries.items() if s.msgtype in _ENCODING_TYPES and stamps[t]]
    encodings = first_encodings(log, images)
    topics = tuple(_stats(t, s.msgtype, stamps[t], encodings.get(t)) for t, s in summaries.items())
    firsts = [t.first_ns for t in topics if t.first_ns is not None]
    lasts = [t.last_ns for t in topics if t.last_ns is not None]
    # A bag folder's metadata.yaml (or a file's index) that disagrees with its messages:
    # a stale copy, a bag cut by hand, a recorder that died.
    # (A damaged log read up to the damage says so itself.)
    mismatches = tuple(
        CountMismatch(t, s.count, len(stamps[t]))
        for t, s in summaries.items()
        if s.count != len(stamps[t]) and log.damage is None
    )
    return LogSummary(
        path=log.name,
        start_ns=min(firsts) if firsts else None,
        end_ns=max(lasts) if lasts else None,
        topics=topics,
        damage=log.damage,
        mismatches=mismatches,
    )
