"""Pass 1 over a log: the trajectory, the TF tree and the camera models.

These are small (a pose per odometry message, a few transforms, a CameraInfo per camera
frame) and every frame of pass 2 needs them, so they are read first, in one pass over just
their topics. Logs as others record them need a few decisions here, each noted:

* every ``CameraInfo`` is read: a camera whose calibration changes applies each one from
  its stamp on (:class:`CalibrationTimeline`); a re-published static transform likewise
  (:class:`TfTree`);
* the platform's base frame, a static rig and the clocks (:mod:`.platform`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry.calibration import CalibrationTimeline
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory
from semfuse_cli.logs import DecodeError, Log, LogMessage, decode_message
from semfuse_cli.logs.inspect import HeaderSample
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.platform import clock_notes, platform_trajectory
from semfuse_cli.pipeline.topics import TopicSelection


@dataclass(frozen=True, slots=True, eq=False)
class LogContext:
    """What pass 1 found.

    Attributes:
        trajectory: ``T_world_base(t)`` from the odometry topic; constant for a static rig
            (a single pose, or no odometry); None only for a log with neither a LiDAR nor
            a camera frame to put a base at.
        tf: static and dynamic transforms (the odometry edge included).
        poses: number of odometry messages read.
        notes: what pass 1 decided or could not use (a default base frame, a static rig,
            calibration changes, header stamps far from the log times).
        static_rig: why the trajectory is constant (``single pose``, ``no odometry``), or
            None for a moving platform.
        clock: header stamp minus log time per topic, seconds (the median of its first
            messages).
        cameras: every camera's calibrations over the log (each from its stamp on), by
            camera name.
        first: the name of the first camera of each kind (``rgb``, ``thermal``) in
            ``cameras``.
        skipped_cameras: cameras left out because their CameraInfo topic has no message.
    """

    trajectory: Trajectory | None
    tf: TfTree
    poses: int
    notes: tuple[str, ...] = ()
    static_rig: str | None = None
    clock: Mapping[str, float] = field(default_factory=dict)
    cameras: Mapping[str, CalibrationTimeline] = field(default_factory=dict)
    first: Mapping[str, str] = field(default_factory=dict)
    skipped_cameras: tuple[str, ...] = ()

    @property
    def rgb_calibration(self) -> CalibrationTimeline | None:
        """The first RGB camera's calibrations, or None."""
        name = self.first.get("rgb")
        return self.cameras[name] if name is not None else None

    @property
    def thermal_calibration(self) -> CalibrationTimeline | None:
        """The first thermal camera's calibrations, or None."""
        name = self.first.get("thermal")
        return self.cameras[name] if name is not None else None

    @property
    def rgb_info(self) -> CameraInfo | None:
        """The first RGB camera's first CameraInfo, or None."""
        timeline = self.rgb_calibration
        return timeline.first if timeline is not None else None

    @property
    def thermal_info(self) -> CameraInfo | None:
        """The first thermal camera's first CameraInfo, or None."""
        timeline = self.thermal_calibration
        return timeline.first if timeline is not None else None

    @property
    def camera_infos(self) -> dict[str, CameraInfo]:
        """CameraInfo by camera frame id (what the synchronizers check frames against)."""
        return {t.first.frame_id: t.first for t in self.cameras.values()}

    @property
    def calibrations(self) -> tuple[CalibrationTimeline, ...]:
        """Every camera's calibrations over the log."""
        return tuple(self.cameras.values())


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
    infos: dict[str, list[CameraInfo]] = field(default_factory=dict)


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
        frame = decode_message(msg)
        if isinstance(frame, tuple):
            found.transforms.extend(frame)
        elif isinstance(frame, PoseStamped):
            found.poses.append(frame)
        elif isinstance(frame, CameraInfo):
            # Every one: a calibration may change during the log (CalibrationTimeline).
            found.infos.setdefault(msg.topic, []).append(frame)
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
    headers: Mapping[str, HeaderSample] | None = None,
) -> LogContext:
    """Read odometry, TF and camera infos of the selected topics (and, with ``sample``,
    a few LiDAR scans: each one on its own where the log indexes the scans' times, else in
    the same pass, so that a log is decompressed once for both).

    ``window``: the log times to read (None: from the start, to the end; without an index
    of the scans' times, on to the sample's last scan). With ``second``,
    another open handle of the same log, the two halves of the window are read on two
    threads at once: decompression releases the GIL, so pass 1 takes about half the time
    on two cores. The sample is then taken from each half alike (half its scans each).
    ``headers``: the sensor topics' first headers (:func:`header_samples`; clock notes).
    """
    wanted = [
        *([selection.odometry] if selection.odometry else []),
        *(c.info for c in selection.cameras),
    ]
    lidar, picked = _sample_plan(log, selection, sample)
    topics = [*wanted, *selection.tf, *([lidar] if lidar else [])]
    if lidar is not None and sample is not None and window[1] is not None:
        # The sample's scans come in this pass: it reads on to the last of them (scans
        # read one by one need no more of the small topics than the window).
        window = (window[0], None if sample.end_ns is None else max(window[1], sample.end_ns))
    count = sample.count if sample is not None and lidar is not None else 0
    results = _read_pass(
        log, second, topics=topics, lidar=lidar, sample=sample, count=count, window=window
    )
    if picked and sample is not None and selection.lidar is not None:
        _read_sample(log, selection.lidar, picked, sample)
    poses, transforms, infos = _merged(results)
    headers = dict(headers or {})
    sensor_frame = _sensor_frame(selection, headers, infos)
    notes: list[str] = []
    trajectory, static_rig, static_world = platform_trajectory(
        poses, transforms, selection, sensor_frame=sensor_frame, config=config, notes=notes
    )
    tf = _tf_tree(transforms, trajectory if not static_world else None, config, notes)
    cameras, skipped = _calibrations(log, selection, infos, notes)
    notes += clock_notes(headers, selection)
    return LogContext(
        trajectory=trajectory,
        tf=tf,
        poses=len(poses),
        notes=tuple(notes),
        static_rig=static_rig,
        clock={t: round(h.offset_ns * 1e-9, 6) for t, h in headers.items()},
        cameras=cameras,
        first=_first_cameras(selection, cameras),
        skipped_cameras=skipped,
    )


def _first_cameras(selection: TopicSelection, cameras: Mapping[str, object]) -> dict[str, str]:
    """The name of the first calibrated camera of each kind (``rgb``, ``thermal``)."""
    first = {}
    for kind in ("rgb", "thermal"):
        name = next((c.name for c in selection.of_kind(kind) if c.name in cameras), None)
        if name is not None:
            first[kind] = name
    return first


def _sample_plan(
    log: Log, selection: TopicSelection, sample: ScanSample | None
) -> tuple[str | None, list[int] | None]:
    """The LiDAR topic the pass reads for the sample, or the times of the scans to read
    one by one afterwards: with an index of the scans' times the pass reads the small
    topics alone (and, on MCAP, only as much of each chunk as holds them)."""
    lidar = selection.lidar if sample is not None and sample.count > 0 else None
    if lidar is None or sample is None:
        return lidar, None
    times = log.index_times(lidar, sample.start_ns, sample.end_ns)
    if times is None:
        return lidar, None
    return None, times[:: sample.step][: sample.count]


def _read_pass(
    log: Log,
    second: Log | None,
    *,
    topics: list[str],
    lidar: str | None,
    sample: ScanSample | None,
    count: int,
    window: tuple[int | None, int | None],
) -> list[_Found]:
    """What the pass's readers found: one reader over the window, or with ``second`` two
    over its halves at once (each with half the sample's quota)."""
    lock = threading.Lock()
    parts = _halves(log, window) if second is not None else [window]
    if second is None or len(parts) == 1:
        return [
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
        return [f.result() for f in futures]


def _tf_tree(
    transforms: list[Transform],
    trajectory: Trajectory | None,
    config: GeometryConfig,
    notes: list[str],
) -> TfTree:
    """The TF tree with the odometry edge (None: a static rig without a world frame of
    its own: nothing to add); a note per static transform that changes."""
    tf = TfTree(
        transforms,
        trajectories=(trajectory,) if trajectory is not None else (),
        config=config.tf,
        trajectory_config=config.trajectory,
    )
    notes += [
        f"TF {c.parent} -> {c.child}: the static transform changes {len(c.stamps_ns) - 1} "
        f"time(s) during the log; each value applies from its stamp on"
        for c in tf.static_changes
    ]
    return tf


def _calibrations(
    log: Log,
    selection: TopicSelection,
    infos: Mapping[str, list[CameraInfo]],
    notes: list[str],
) -> tuple[dict[str, CalibrationTimeline], tuple[str, ...]]:
    """Every camera's calibrations by name, and the cameras skipped: a camera whose
    CameraInfo topic has no message is left out (a note) while another camera of its kind
    remains; the only camera of a kind without one is an error."""
    cameras: dict[str, CalibrationTimeline] = {}
    skipped: list[str] = []
    for cam in selection.cameras:
        found = infos.get(cam.info)
        if not found:
            if len(selection.of_kind(cam.kind)) == 1:
                raise PipelineError(
                    f"{log.name}: the camera info topic {cam.info} ({cam.kind}_info) has no "
                    "message; record it or give the intrinsics in the config"
                )
            notes.append(
                f"camera {cam.name} ({cam.image}) skipped: its CameraInfo topic {cam.info} "
                "has no message"
            )
            skipped.append(cam.name)
            continue
        timeline = CalibrationTimeline.from_infos(found)
        cameras[cam.name] = timeline
        if timeline.changes:
            notes.append(
                f"{cam.kind}_info {cam.info}: the calibration changes {timeline.changes} "
                "time(s) during the log; each frame is projected with the one in effect at "
                "its stamp"
            )
    return cameras, tuple(skipped)


def _merged(
    results: list[_Found],
) -> tuple[list[PoseStamped], list[Transform], dict[str, list[CameraInfo]]]:
    """The poses, transforms and camera infos of the pass's readers (a message at the cut
    between two halves was read by both)."""
    poses = list(results[0].poses)
    transforms = list(results[0].transforms)
    infos = {name: list(found) for name, found in results[0].infos.items()}
    for r in results[1:]:
        seen = {(p.stamp_ns, p.child_frame_id) for p in poses}
        poses += [p for p in r.poses if (p.stamp_ns, p.child_frame_id) not in seen]
        first = {_edge_key(t) for t in transforms}
        transforms += [t for t in r.transforms if _edge_key(t) not in first]
        for name, found in r.infos.items():
            have = {i.stamp_ns for i in infos.get(name, [])}
            infos.setdefault(name, []).extend(i for i in found if i.stamp_ns not in have)
    return poses, transforms, infos


def _sensor_frame(
    selection: TopicSelection,
    headers: Mapping[str, HeaderSample],
    infos: Mapping[str, list[CameraInfo]],
) -> str | None:
    """The frame the platform's base is found from: the LiDAR's, else the RGB camera's."""
    if selection.lidar is not None and selection.lidar in headers:
        return headers[selection.lidar].frame_id
    if selection.rgb_info is not None and infos.get(selection.rgb_info):
        return infos[selection.rgb_info][0].frame_id
    return None


def first_scan(log: Log, topic: str | None) -> LidarScan | None:
    """The first scan of the LiDAR topic that decodes (None: none, or no topic)."""
    if topic is None:
        return None
    for msg in log.messages(topics=[topic]):
        scan = _sample_scan(msg)
        if scan is not None:
            return scan
        break
    return None


def deskew_status(
    scan: LidarScan | None, topic: str | None, enabled: bool
) -> tuple[dict[str, object], str | None]:
    """``run.json``'s ``deskew`` (on or off, the time field, its driver, type, unit and
    reference) and a note when it is off for want of a time field."""
    if scan is None or topic is None:
        return {"status": "off", "reason": "no LiDAR scan"}, None
    reading = scan.time_reading
    if reading is None:
        names = ", ".join(["x", "y", "z", *scan.fields]) if scan.fields else "x, y, z"
        reason = f"{topic} has no per-point time field (fields: {names})"
        return {"status": "off", "reason": reason}, (
            f"deskew off: {reason}; each scan is projected as if taken at its stamp"
        )
    layout = reading.layout
    out: dict[str, object] = {
        "status": "on" if enabled else "off",
        "time_field": "/".join(layout.fields),
        "driver": layout.driver,
        "type": layout.datatype,
        "unit": layout.unit,
        "reference": "absolute" if reading.absolute else "relative",
        "source": layout.source,
    }
    if not enabled:
        out["reason"] = "fusion.cloud.deskew is false"
    return out, None


def _edge_key(t: Transform) -> tuple[int, str, str, bool]:
    return (t.stamp_ns, t.parent_frame_id, t.child_frame_id, t.static)
