"""Pass 1 over a log: the trajectory, the TF tree and the camera models.

These are small (a pose per odometry message, a few transforms, one CameraInfo per camera)
and every frame of pass 2 needs them, so they are read first, in one pass over just their
topics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory
from semfuse_cli.logs import Log, decode_message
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


def read_context(
    log: Log,
    selection: TopicSelection,
    config: GeometryConfig,
    sample: ScanSample | None = None,
) -> LogContext:
    """Read odometry, TF and camera infos of the selected topics (and, with ``sample``,
    a few LiDAR scans in the same pass: a log is decompressed once for both)."""
    wanted = [
        t for t in (selection.odometry, selection.rgb_info, selection.thermal_info) if t is not None
    ]
    lidar = selection.lidar if sample is not None and sample.count > 0 else None
    poses: list[PoseStamped] = []
    transforms: list[Transform] = []
    infos: dict[str, CameraInfo] = {}
    seen = taken = 0
    topics = [*wanted, *selection.tf, *([lidar] if lidar else [])]
    for msg in log.messages(topics=topics):
        if msg.topic == lidar:
            assert sample is not None
            inside = (sample.start_ns is None or msg.log_time_ns >= sample.start_ns) and (
                sample.end_ns is None or msg.log_time_ns <= sample.end_ns
            )
            if inside:
                if taken < sample.count and seen % sample.step == 0:
                    scan = decode_message(msg)
                    if isinstance(scan, LidarScan):
                        sample.on_scan(scan)
                        taken += 1
                seen += 1
            continue
        frame = decode_message(msg)
        if isinstance(frame, tuple):
            transforms.extend(frame)
        elif isinstance(frame, PoseStamped):
            poses.append(frame)
        elif isinstance(frame, CameraInfo) and msg.topic not in infos:
            infos[msg.topic] = frame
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
