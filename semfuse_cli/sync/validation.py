"""Reject frames that cannot be projected correctly, before they are matched.

A frame whose time the odometry does not cover, a camera frame without ``CameraInfo`` or
a frame id that TF does not connect to the base would give a silently wrong projection
downstream; here it becomes a clear error or a counted skip (``sync.on_missing_*``). A scan
without a single valid point has nothing to label: it is always a counted skip.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from semfuse_cli.frames import CameraInfo, DepthFrame, ImageFrame, LidarScan
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory

NO_POSE = "no_pose"
NO_TF = "no_tf"
NO_CAMERA_INFO = "no_camera_info"
#: A scan without one valid return (every point NaN, zero or missing): always skipped.
NO_VALID_POINTS = "no_valid_points"

SensorFrame = LidarScan | ImageFrame | DepthFrame


@dataclass(frozen=True, slots=True)
class Problem:
    """Why a frame cannot be used: a reason code and a complete sentence."""

    reason: str
    message: str


@dataclass(frozen=True, slots=True, eq=False)
class SyncGeometry:
    """What pass 1 collected, used to check every frame of pass 2.

    Attributes:
        trajectory: ``T_world_base(t)`` from odometry, or None to skip the pose check.
        tf: the TF tree, or None to skip the frame-id check.
        camera_infos: ``CameraInfo`` by camera ``frame_id``, or None to skip that check.
        base_frame: the frame TF must connect every sensor to; defaults to the
            trajectory's child frame.
    """

    trajectory: Trajectory | None = None
    tf: TfTree | None = None
    camera_infos: Mapping[str, CameraInfo] | None = None
    base_frame: str | None = None

    @property
    def base(self) -> str | None:
        if self.base_frame:
            return self.base_frame
        return self.trajectory.child_frame_id if self.trajectory is not None else None

    def check(self, kind: str, frame: SensorFrame) -> Problem | None:
        """The first problem of ``frame`` (stamp already on the common clock), or None."""
        what = f"{kind} frame {frame.frame_id!r} at {frame.stamp_ns} ns"
        if isinstance(frame, LidarScan) and not frame.valid.any():
            return Problem(
                NO_VALID_POINTS,
                f"{what} has no valid point ({frame.num_points} points, none finite and "
                "non-zero); the scan is skipped",
            )
        infos = self.camera_infos
        if not isinstance(frame, LidarScan) and infos is not None and frame.frame_id not in infos:
            known = ", ".join(sorted(infos)) or "none"
            return Problem(
                NO_CAMERA_INFO,
                f"{what} has no CameraInfo (cameras with one: {known}). Record the "
                "camera_info topic, fix the image frame_id, or set "
                "sync.on_missing_camera_info: skip to drop these frames.",
            )
        base = self.base
        if (
            self.tf is not None
            and base is not None
            and not self.tf.can_transform(base, frame.frame_id)
        ):
            known = ", ".join(self.tf.frames) or "none"
            return Problem(
                NO_TF,
                f"{what}: TF has no path from {frame.frame_id!r} to the base frame {base!r} "
                f"(TF frames: {known}). Add the extrinsic to geometry.tf.extrinsics, or set "
                "sync.on_missing_tf: skip to drop these frames.",
            )
        if self.trajectory is not None:
            start = end = frame.stamp_ns
            offsets = frame.time_offset_ns if isinstance(frame, LidarScan) else None
            if offsets is not None and offsets.size:
                start += int(np.min(offsets))
                end += int(np.max(offsets))
            if not self.trajectory.covers_interval(start, end):
                traj = self.trajectory
                return Problem(
                    NO_POSE,
                    f"{what}: odometry does not cover [{start}, {end}] ns (it covers "
                    f"[{traj.start_ns}, {traj.end_ns}] ns with {len(traj)} poses, "
                    f"{len(traj.gaps())} gaps). Check the sensor offsets in sync.*.offset_ns "
                    "and the odometry topic, or set sync.on_missing_pose: skip.",
                )
        return None
