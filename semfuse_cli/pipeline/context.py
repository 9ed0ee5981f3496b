"""Pass 1 over a log: the trajectory, the TF tree and the camera models.

These are small (a pose per odometry message, a few transforms, one CameraInfo per camera)
and every frame of pass 2 needs them, so they are read first, in one pass over just their
topics.
"""

from __future__ import annotations

from dataclasses import dataclass

from semfuse_cli.frames import CameraInfo, PoseStamped, Transform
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


def read_context(log: Log, selection: TopicSelection, config: GeometryConfig) -> LogContext:
    """Read odometry, TF and camera infos of the selected topics."""
    wanted = [
        t for t in (selection.odometry, selection.rgb_info, selection.thermal_info) if t is not None
    ]
    poses: list[PoseStamped] = []
    transforms: list[Transform] = []
    infos: dict[str, CameraInfo] = {}
    for msg in log.messages(topics=[*wanted, *selection.tf]):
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
