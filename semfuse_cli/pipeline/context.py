"""Pass 1 over a log: the trajectory, the TF tree and the camera models.

These are small (a pose per odometry message, a few transforms, one CameraInfo per camera)
and every frame of pass 2 needs them, so they are read first, in one pass over just their
topics.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory
from semfuse_cli.logs import DecodeError, Log, LogMessage, decode_message
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.topics import TopicSelection


@dataclass(frozen=True, slots=True, eq=False)
class LogContext:
    """What pass 1 found.

    Attributes:
        trajectory: ``T_world_base(t)`` from the odometry topic, or None without one.
        tf: static and dynamic transforms (the odometry edge included).
        rgb_info, thermal_info: the first CameraInfo of each selected camera, or None.
        poses: number of odometry messages read.
        notes: what pass 1 could not use (e.g. too few poses for a trajectory).
    """

    trajectory: Trajectory | None
    tf: TfTree
    rgb_info: CameraInfo | None
    thermal_info: CameraInfo | None
    poses: int
    notes: tuple[str, ...] = ()

    @property
    def camera_infos(self) -> dict[str, CameraInfo]:
        """CameraInfo by camera frame id (what the synchronizers check frames against)."""
        return {i.frame_id: i for i in (self.rgb_info, self.thermal_info) if i is not None}


@dataclass(frozen=True, slots=True)
class ScanSample:
    """Scans to hand out during pass 1 (for the LiDAR adaptation statistics): every
    ``step``-th message of the LiDAR topic inside ``[start_ns, end_ns]``, at most ``count``."""

    count: int
    step: int
    on_scan: Callable[[LidarScan], None]
    start_ns: int | None = None
    end_ns: int | None = None


@dataclass(slots=True)
class _Found:
    """What one reader of pass 1 collected."""

    poses: list[PoseStamped] = field(default_factory=list)
    transforms: list[Transform] = field(default_factory=list)
    infos: dict[str, CameraInfo] = field(default_factory=dict)


def _collect(
    log: Log,
    *,
    topics: list[str],
    lidar: str | None,
    sample: ScanSample | None,
    quota: int,
    window: tuple[int | None, int | None],
    lock: threading.Lock,
) -> _Found:
    """Read ``topics`` of ``log`` in ``window``; hand at most ``quota`` sampled scans out."""
    found = _Found()
    seen = taken = 0
    for msg in log.messages(topics=topics, start_ns=window[0], end_ns=window[1]):
        if msg.topic == lidar:
            assert sample is not None
            inside = (sample.start_ns is None or msg.log_time_ns >= sample.start_ns) and (
                sample.end_ns is None or msg.log_time_ns <= sample.end_ns
            )
            if inside:
                if taken < quota and seen % sample.step == 0:
                    scan = _sample_scan(msg)
                    if scan is not None:
                        with lock:
                            sample.on_scan(scan)
                        taken += 1
                seen += 1
            continue
        if msg.topic in found.infos:  # a camera model is read once (the first message)
            continue
        frame = decode_message(msg)
        if isinstance(frame, tuple):
            found.transforms.extend(frame)
        elif isinstance(frame, PoseStamped):
            found.poses.append(frame)
        elif isinstance(frame, CameraInfo):
            found.infos[msg.topic] = frame
    return found


def _read_sample(log: Log, topic: str, times: list[int], sample: ScanSample) -> None:
    """Hand the scans of ``topic`` logged at ``times`` to ``sample.on_scan``, one read each."""
    for t in times:
        for msg in log.messages(topics=[topic], start_ns=t, end_ns=t):
            scan = _sample_scan(msg)
            if scan is not None:
                sample.on_scan(scan)
            break


def _sample_scan(msg: LogMessage) -> LidarScan | None:
    """The scan of a sampled LiDAR message; None when it does not decode (pass 2 counts
    such a scan as undecodable; the adaptation does without it)."""
    try:
        scan = decode_message(msg)
    except DecodeError:
        return None
    return scan if isinstance(scan, LidarScan) else None


def _halves(log: Log, window: tuple[int | None, int | None]) -> list[tuple[int | None, int | None]]:
    """``window`` split at its middle (inclusive ends: a message at the cut is read twice;
    duplicates are dropped when merging)."""
    start = window[0] if window[0] is not None else log.start_ns
    end = window[1] if window[1] is not None else log.end_ns
    if start is None or end is None or end - start < 2:
        return [window]
    middle = start + (end - start) // 2
    return [(window[0], middle), (middle, window[1])]


def read_context(
    log: Log,
    selection: TopicSelection,
    config: GeometryConfig,
    sample: ScanSample | None = None,
    *,
    window: tuple[int | None, int | None] = (None, None),
    second: Log | None = None,
) -> LogContext:
    """Read odometry, TF and camera infos of the selected topics (and, with ``sample``,
    a few LiDAR scans: each one on its own where the log indexes the scans' times, else in
    the same pass, so that a log is decompressed once for both).

    ``window``: the log times to read (None: from the start, to the end). With ``second``,
    another open handle of the same log, the two halves of the window are read on two
    threads at once: decompression releases the GIL, so pass 1 takes about half the time
    on two cores. The sample is then taken from each half alike (half its scans each).
    """
    wanted = [
        t for t in (selection.odometry, selection.rgb_info, selection.thermal_info) if t is not None
    ]
    lidar = selection.lidar if sample is not None and sample.count > 0 else None
    picked = None
    if lidar is not None and sample is not None:
        # With an index of the scans' times the sample is read scan by scan afterwards, so
        # the pass reads the small topics alone (and, on MCAP, only as much of each chunk
        # as holds them).
        times = log.index_times(lidar, sample.start_ns, sample.end_ns)
        if times is not None:
            picked = times[:: sample.step][: sample.count]
            lidar = None
    topics = [*wanted, *selection.tf, *([lidar] if lidar else [])]
    lock = threading.Lock()
    count = sample.count if sample is not None and lidar is not None else 0
    parts = _halves(log, window) if second is not None else [window]
    if second is None or len(parts) == 1:
        results = [
            _collect(
                log,
                topics=topics,
                lidar=lidar,
                sample=sample,
                quota=count,
                window=window,
                lock=lock,
            )
        ]
    else:
        quotas = [(count + 1) // 2, count // 2]
        with ThreadPoolExecutor(max_workers=2, thread_name_prefix="pass1") as pool:
            futures = [
                pool.submit(
                    _collect,
                    handle,
                    topics=topics,
                    lidar=lidar,
                    sample=sample,
                    quota=quota,
                    window=part,
                    lock=lock,
                )
                for handle, quota, part in zip((log, second), quotas, parts, strict=True)
            ]
            results = [f.result() for f in futures]
    if picked and sample is not None and selection.lidar is not None:
        _read_sample(log, selection.lidar, picked, sample)
    poses = list(results[0].poses)
    if len(results) > 1:
        seen = {(p.stamp_ns, p.child_frame_id) for p in poses}
        poses += [p for p in results[1].poses if (p.stamp_ns, p.child_frame_id) not in seen]
    transforms = list(results[0].transforms)
    if len(results) > 1:  # a message at the cut was read by both halves
        first = {_edge_key(t) for t in transforms}
        transforms += [t for t in results[1].transforms if _edge_key(t) not in first]
    infos: dict[str, CameraInfo] = {}
    for r in results:
        for name, info in r.infos.items():
            infos.setdefault(name, info)
    notes: list[str] = []
    trajectory = None
    if len(poses) >= 2:
        trajectory = Trajectory.from_poses(poses, config.trajectory)
    elif selection.odometry is not None:
        notes.append(
            f"odometry {selection.odometry}: {len(poses)} pose(s), a trajectory needs at "
            "least 2; running without motion compensation or map"
        )
    tf = TfTree(
        transforms,
        trajectories=(trajectory,) if trajectory is not None else (),
        config=config.tf,
        trajectory_config=config.trajectory,
    )
    for key, topic in (("rgb_info", selection.rgb_info), ("thermal_info", selection.thermal_info)):
        if topic is not None and topic not in infos:
            raise PipelineError(
                f"{log.name}: the camera info topic {topic} ({key}) has no message; "
                "record it or give the intrinsics in the config"
            )
    return LogContext(
        trajectory=trajectory,
        tf=tf,
        rgb_info=infos.get(selection.rgb_info) if selection.rgb_info else None,
        thermal_info=infos.get(selection.thermal_info) if selection.thermal_info else None,
        poses=len(poses),
        notes=tuple(notes),
    )


def _edge_key(t: Transform) -> tuple[int, str, str, bool]:
    return (t.stamp_ns, t.parent_frame_id, t.child_frame_id, t.static)
