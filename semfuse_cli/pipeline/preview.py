"""What ``semfuse process`` will do with a log, for ``semfuse info``.

The topic of every role and why (the same :func:`select_topics` a run calls), or the error
a run would stop with; each PointCloud2 topic's fields and the per-point time field found
(deskewing); how far each topic's header stamps are from the log times; how much of the
scans the odometry covers; and the calibrations and static transforms that change during
the log. Reading it costs one scan per PointCloud2 topic, the first headers of every
topic, and the small topics (odometry, camera infos, static TF) whole.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry.calibration import CalibrationTimeline
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.logs import DecodeError, Log, decode_message
from semfuse_cli.logs.inspect import HeaderSample, LogSummary, header_samples
from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.logs.roles import TF_TYPES
from semfuse_cli.pipeline.context import first_scan
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.platform import CLOCK_NOTE_NS, duration
from semfuse_cli.pipeline.topics import TopicConfig, TopicSelection, select_topics

_CLOUD = "sensor_msgs/msg/PointCloud2"
_INFO = "sensor_msgs/msg/CameraInfo"


@dataclass(frozen=True, slots=True)
class CloudLayout:
    """A PointCloud2 topic's first scan: its fields, shape and per-point time."""

    topic: str
    frame_id: str
    fields: tuple[str, ...]  # name:type, in message order
    organized: tuple[int, int] | None
    time: str | None  # the time reading, or None: no deskewing
    sweep_ns: int  # the span of the first scan's point times (0 without them)

    @property
    def deskew(self) -> str:
        return f"on: {self.time}" if self.time else "off: no per-point time field"


@dataclass(frozen=True, slots=True)
class Coverage:
    """How many of the LiDAR's scans (their stamps and sweeps) the odometry covers."""

    scans: int
    covered: int
    odometry_ns: tuple[int, int]
    gaps: int


@dataclass(frozen=True, slots=True)
class ProcessPreview:
    """What a run would do (see the module doc); ``selection`` is None when it would stop
    with ``problem``."""

    selection: TopicSelection | None
    problem: str | None
    clouds: tuple[CloudLayout, ...] = ()
    clocks: Mapping[str, HeaderSample] | None = None
    coverage: Coverage | None = None
    calibration_changes: Mapping[str, int] | None = None
    tf_changes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "topics": self.selection.as_dict() if self.selection is not None else None,
            "problem": self.problem,
            "point_clouds": [asdict(c) | {"deskew": c.deskew} for c in self.clouds],
            "header_minus_log_time_s": {
                t: round(h.offset_ns * 1e-9, 6) for t, h in (self.clocks or {}).items()
            },
            "odometry_coverage": asdict(self.coverage) if self.coverage else None,
            "calibration_changes": dict(self.calibration_changes or {}),
            "tf_static_changes": list(self.tf_changes),
        }


def preview_process(
    log: Log, summary: LogSummary, config: TopicConfig | None = None
) -> ProcessPreview:
    """Choose the topics of the log as ``semfuse process`` would, and read what decides
    how it goes (see the module doc)."""
    topics = {t.topic: TopicSummary(t.topic, t.type, t.count) for t in summary.topics}
    encodings = {t.topic: t.encoding for t in summary.topics if t.encoding}
    clouds = tuple(_cloud_layout(log, t) for t, s in topics.items() if s.msgtype == _CLOUD)
    clocks = header_samples(log, [t for t, s in topics.items() if s.count])
    try:
        selection = select_topics(topics, encodings, config)
    except TopicSelectionError as err:
        return ProcessPreview(None, str(err), tuple(c for c in clouds if c), clocks)
    infos = _infos(log, [c.info for c in selection.cameras])
    changes = {
        t: CalibrationTimeline.from_infos(found).changes for t, found in infos.items() if found
    }
    return ProcessPreview(
        selection,
        None,
        tuple(c for c in clouds if c),
        clocks,
        _coverage(log, selection, clocks, {c.topic: c.sweep_ns for c in clouds if c}),
        changes,
        _tf_changes(log, [t for t, s in topics.items() if s.msgtype in TF_TYPES]),
    )


def _cloud_layout(log: Log, topic: str) -> CloudLayout | None:
    scan = first_scan(log, topic)
    if scan is None:
        return None
    offsets = scan.time_offset_ns
    sweep = int(offsets.max() - offsets.min()) if offsets is not None and offsets.size else 0
    return CloudLayout(
        topic,
        scan.frame_id,
        _field_names(scan),
        scan.shape,
        scan.time_reading.describe() if scan.time_reading is not None else None,
        sweep,
    )


def _field_names(scan: LidarScan) -> tuple[str, ...]:
    names = ["x:float32", "y:float32", "z:float32"]
    names += [f"{n}:{a.dtype.name}" for n, a in scan.fields.items()]
    return tuple(names)


def _infos(log: Log, topics: list[str]) -> dict[str, list[CameraInfo]]:
    """Each CameraInfo topic's messages, in one pass over the log for all cameras."""
    found: dict[str, list[CameraInfo]] = {t: [] for t in topics}
    if not found:
        return found
    for msg in log.messages(topics=list(found)):
        try:
            info = decode_message(msg)
        except DecodeError:
            continue
        if isinstance(info, CameraInfo):
            found[msg.topic].append(info)
    return found


def _tf_changes(log: Log, topics: list[str]) -> tuple[str, ...]:
    transforms: list[Transform] = []
    for msg in log.messages(topics=topics):
        try:
            frame = decode_message(msg)
        except DecodeError:
            continue
        if isinstance(frame, tuple):
            transforms.extend(t for t in frame if t.static)
    try:
        tree = TfTree(transforms, config=GeometryConfig().tf)
    except Exception:  # a broken tree is process's to report, with its own message
        return ()
    return tuple(f"{c.parent} -> {c.child}: {len(c.stamps_ns)} values" for c in tree.static_changes)


def _coverage(
    log: Log,
    selection: TopicSelection,
    clocks: Mapping[str, HeaderSample],
    sweeps: Mapping[str, int],
) -> Coverage | None:
    """The scans whose header stamp (log time plus the LiDAR's header offset) and sweep
    (as long as the first scan's) the odometry's poses cover, with no pose gap over 1 s
    inside: the check ``process`` makes, estimated without reading every scan."""
    lidar, odometry = selection.lidar, selection.odometry
    if lidar is None or odometry is None:
        return None
    poses = []
    for msg in log.messages(topics=[odometry]):
        try:
            pose = decode_message(msg)
        except DecodeError:
            continue
        if isinstance(pose, PoseStamped):
            poses.append(pose.stamp_ns)
    if not poses:
        return None
    knots = np.unique(np.asarray(poses, dtype=np.int64))
    offset = clocks[lidar].offset_ns if lidar in clocks else 0
    scans = _scan_stamps(log, lidar) + offset
    sweep = sweeps.get(lidar, 0)
    gaps = np.flatnonzero(np.diff(knots) > GeometryConfig().trajectory.max_gap_ns)
    inside = (scans >= knots[0]) & (scans + sweep <= knots[-1])
    for g in gaps:
        inside &= ~((scans + sweep > knots[g]) & (scans < knots[g + 1]))
    return Coverage(int(scans.size), int(inside.sum()), (int(knots[0]), int(knots[-1])), len(gaps))


def _scan_stamps(log: Log, topic: str) -> np.ndarray[Any, np.dtype[np.int64]]:
    return np.asarray([t for _, t in log.stamps(topics=[topic])], dtype=np.int64)


def format_preview(preview: ProcessPreview, *, verbose: bool = False) -> str:
    """The part of ``semfuse info`` that says what ``process`` will do; ``verbose``: with
    every topic's header offset from its log times, not only the far ones."""
    lines: list[str] = []
    for cloud in preview.clouds:
        shape = f"{cloud.organized[0]}x{cloud.organized[1]}" if cloud.organized else "unorganized"
        lines += [
            "",
            f"PointCloud2 {cloud.topic} (frame {cloud.frame_id}, {shape}): "
            + ", ".join(cloud.fields),
            f"  deskew {cloud.deskew}",
        ]
    clocks = preview.clocks or {}
    if verbose and clocks:
        lines += ["", "header stamp - log time (median of the first messages):"]
        lines += [f"  {t}: {h.offset_ns * 1e-9:+.6f} s" for t, h in clocks.items()]
    far = {t: h for t, h in clocks.items() if abs(h.offset_ns) > CLOCK_NOTE_NS}
    if far:
        lines += ["", "header stamps far from the log times (semfuse uses the header stamps):"]
        lines += [
            f"  {t}: {duration(h.offset_ns)} {'after' if h.offset_ns > 0 else 'before'}"
            for t, h in far.items()
        ]
    lines += ["", "semfuse process would use:"]
    if preview.selection is None:
        lines.append(f"  nothing: it would stop with: {preview.problem}")
        return "\n".join(lines)
    width = max(len(c.key) for c in preview.selection.choices)
    for choice in preview.selection.choices:
        lines.append(f"  {choice.key.ljust(width)}  {choice.topic or '-'}  ({choice.reason})")
    if preview.selection.tf:
        lines.append(f"  {'tf'.ljust(width)}  {', '.join(preview.selection.tf)}")
    cameras = preview.selection.cameras
    if len(cameras) > 1:
        lines.append(f"  cameras ({len(cameras)}; pick some with -t cameras=NAME,NAME):")
        name_width = max(len(c.name) for c in cameras)
        for cam in cameras:
            depth = f" + {cam.depth}" if cam.depth else ""
            lines.append(f"    {cam.name.ljust(name_width)}  {cam.kind:<7}  {cam.image}{depth}")
    left = [s for s in preview.selection.skipped if "no topic in the log" not in s]
    if left:
        lines.append("  not used:")
        lines += [f"    {s}" for s in left]
    lines += _context_lines(preview)
    return "\n".join(lines)


def _context_lines(preview: ProcessPreview) -> list[str]:
    lines = []
    cov = preview.coverage
    if cov is not None:
        lines.append(
            f"  odometry covers {cov.covered} of {cov.scans} scans ({cov.gaps} gaps over 1 s)"
        )
    elif preview.selection is not None and preview.selection.lidar is not None:
        lines.append("  no odometry: a static rig (fusion and the map in the LiDAR's TF root)")
    for topic, changes in (preview.calibration_changes or {}).items():
        if changes:
            lines.append(f"  {topic}: the calibration changes {changes} time(s)")
    lines += [f"  TF {c} (changes during the log)" for c in preview.tf_changes]
    return lines
