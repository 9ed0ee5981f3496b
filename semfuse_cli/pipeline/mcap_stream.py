"""``semantic.mcap`` written while a run goes (``process --mcap``, ``output.mcap``).

The stages hand their results here as they finish them: the cloud path each stored scan
(its labeled points, the pose, the map every ``output.mcap_map_interval_s`` of log time),
the image path each video frame and its detections. Messages are serialized on the thread
the run hands file writes to (the image path's, see ``pipeline.run``), not on the thread
that reads the log; the writer takes a lock, so the order of calls from the two paths does
not matter. The end of the run adds the whole trajectory and the final map.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from semfuse_cli._arrays import F32, U8, Array
from semfuse_cli.export import SemanticMcapWriter
from semfuse_cli.export.map_source import MapView
from semfuse_cli.export.run_contents import best_snapshot
from semfuse_cli.frames import Detections, PoseStamped, Transform
from semfuse_cli.geometry import TfTree, Trajectory
from semfuse_cli.mapping import SemanticVoxelMap, VoxelSnapshot
from semfuse_cli.pipeline.config import CLOUD_FIELDS

#: Where a write runs: at once, or handed to another thread's queue.
Submit = Callable[[Callable[[], object]], None]


def sensor_extrinsics(tf: TfTree, base: str, frames: Sequence[str]) -> list[Transform]:
    """``T_base_frame`` of each sensor frame fixed to the base (static TF edges only), as
    ``/tf_static`` gives them; frames TF does not connect, or connects through a moving
    edge, are left out."""
    edges = []
    for frame in dict.fromkeys(frames):
        if not frame or frame == base or not tf.can_transform(base, frame):
            continue
        if tf.is_static(base, frame):
            edges.append(Transform(0, base, frame, tf.lookup(base, frame), True))
    return edges


class McapStream:
    """What the stages call to fill ``semantic.mcap`` (see the module doc)."""

    def __init__(
        self,
        writer: SemanticMcapWriter,
        *,
        trajectory: Trajectory | None,
        tf: TfTree | None,
        scores: bool,
        map_interval_s: float,
    ) -> None:
        self.writer = writer
        self.trajectory = trajectory
        self.tf = tf
        self.scores = scores
        self.map_interval_ns = int(map_interval_s * 1e9)
        self.submit: Submit | None = None
        self._next_map_ns: int | None = None
        self._frames: set[str] = set()

    def _run(self, job: Callable[[], object]) -> None:
        if self.submit is None:
            job()
        else:
            self.submit(job)

    def _base(self) -> str:
        return self.trajectory.child_frame_id if self.trajectory is not None else ""

    def sensor_frame(self, stamp_ns: int, frame_id: str) -> None:
        """Publish the extrinsics of a sensor frame the first time it appears."""
        if frame_id in self._frames or self.tf is None or self.trajectory is None:
            return
        self._frames.add(frame_id)
        edges = sensor_extrinsics(self.tf, self._base(), [frame_id])
        if edges:
            self._run(lambda: self.writer.static_transforms(stamp_ns, edges))

    def scan(
        self,
        stamp_ns: int,
        frame_id: str,
        *,
        points: F32,
        labels: U8,
        entropy: F32,
        scores: F32,
        extra: Mapping[str, Array],
        sensor_frame: str,
    ) -> None:
        """One stored scan: its cloud and, with odometry, its pose (the arrays are not
        changed after this call)."""
        self.sensor_frame(stamp_ns, sensor_frame)
        fields = {name: extra[name] for name in CLOUD_FIELDS if name in extra}
        kept = scores if self.scores else None
        writer = self.writer

        def job() -> None:
            writer.cloud(stamp_ns, frame_id, points, labels, entropy, scores=kept, fields=fields)

        self._run(job)
        traj = self.trajectory
        if traj is not None:
            pose = PoseStamped(stamp_ns, traj.frame_id, traj.child_frame_id, traj.pose_at(stamp_ns))
            self._run(lambda: writer.pose(pose))

    def map_due(self, stamp_ns: int) -> bool:
        """Whether the map should be written after the scan at ``stamp_ns``."""
        if self.map_interval_ns <= 0:
            return False
        if self._next_map_ns is None:
            self._next_map_ns = stamp_ns + self.map_interval_ns
            return False
        if stamp_ns < self._next_map_ns:
            return False
        self._next_map_ns = stamp_ns + self.map_interval_ns
        return True

    def voxel_map(self, stamp_ns: int, frame_id: str, snapshot: VoxelSnapshot) -> None:
        self._run(lambda: self.writer.voxel_map(stamp_ns, frame_id, snapshot))

    def image(self, video: str, stamp_ns: int, frame_id: str, rgb: U8) -> None:
        """A video frame (called on the image path's thread: written at once)."""
        self.writer.image(video, stamp_ns, frame_id, rgb)

    def detections(self, camera: str, detections: Detections) -> None:
        self.writer.detections(camera, detections)

    def finish(
        self,
        stamps_ns: Sequence[int],
        voxel_map: SemanticVoxelMap | None,
        snapshot: MapView | None,
    ) -> None:
        """The end of the run (every queued write done): the trajectory at the scan stamps
        and the final map (``snapshot``, or taken from ``voxel_map``)."""
        traj = self.trajectory
        if traj is not None and stamps_ns:
            stamps = np.asarray(stamps_ns, dtype=np.int64)
            self.writer.trajectory(traj.frame_id, stamps, traj.poses_at(stamps))
        if voxel_map is not None and voxel_map.num_scans:
            final = snapshot if snapshot is not None else best_snapshot(voxel_map)
            frame = traj.frame_id if traj is not None else "map"
            self.writer.voxel_map(int(voxel_map.scan_stamps_ns[-1]), frame, final)
