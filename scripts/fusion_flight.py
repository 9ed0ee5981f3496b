"""The simulated flight that scripts/measure_fusion.py measures: sensor, odometry and
ground-truth topics of a log, decoded and indexed by stamp."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, U8
from semfuse_cli.frames import CameraInfo, Detections, ImageFrame, LidarScan, PoseStamped
from semfuse_cli.geometry import TfTree, Trajectory
from semfuse_cli.logs import decode_message, depth_from_image, open_log

TOPICS = {
    "scan": "/ouster/points",
    "scan_gt": "/ground_truth/lidar/labels",
    "rgb": "/camera/color/image_raw/compressed",
    "rgb_info": "/camera/color/camera_info",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "rgb_gt": "/ground_truth/camera/labels",
    "rgb_boxes": "/ground_truth/camera/boxes",
    "thermal": "/thermal/image_raw",
    "thermal_info": "/thermal/camera_info",
    "thermal_boxes": "/ground_truth/thermal/boxes",
    "odom": "/odom",
    "tf": "/tf_static",
}


@dataclass(slots=True)
class Flight:
    """Everything the measurement needs from one log, by stamp."""

    trajectory: Trajectory
    tf: TfTree
    rgb_info: CameraInfo
    thermal_info: CameraInfo | None
    scans: dict[int, LidarScan] = field(default_factory=dict)
    scan_gt: dict[int, U8] = field(default_factory=dict)
    rgb: dict[int, ImageFrame] = field(default_factory=dict)
    depth: dict[int, F32] = field(default_factory=dict)
    rgb_gt: dict[int, U8] = field(default_factory=dict)
    rgb_boxes: dict[int, Detections] = field(default_factory=dict)
    thermal: dict[int, ImageFrame] = field(default_factory=dict)
    thermal_boxes: dict[int, Detections] = field(default_factory=dict)


def _stamp(msg: object) -> int:
    header = msg.data.header  # type: ignore[attr-defined]
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def _boxes(text: str) -> Detections:
    d = json.loads(text)
    boxes = np.asarray(d["boxes"], np.float32).reshape(-1, 4)
    ids = np.asarray(d["class_ids"], np.int32)
    return Detections(
        int(d["stamp_ns"]), str(d["frame_id"]), boxes, ids, np.ones(ids.size, np.float32)
    )


def read_flight(path: Path) -> Flight:
    """Decode the sensor, odometry and ground-truth topics of a simulated log."""
    poses: list[PoseStamped] = []
    transforms: list[object] = []
    infos: dict[str, CameraInfo] = {}
    raw: dict[str, dict[int, object]] = {k: {} for k in TOPICS}
    by_topic = {v: k for k, v in TOPICS.items()}
    with open_log(path) as log:
        for msg in log.messages(topics=list(TOPICS.values())):
            key = by_topic[msg.topic]
            if key in ("rgb_boxes", "thermal_boxes"):
                det = _boxes(msg.data.data)
                raw[key][det.stamp_ns] = det
            elif key == "scan_gt":
                data = msg.data
                step = int(data.point_step)
                labels = np.frombuffer(bytes(data.data), np.uint8).reshape(-1, step)[:, 0]
                raw[key][_stamp(msg)] = labels.copy()
            else:
                frame = decode_message(msg)
                if key == "tf":
                    transforms.extend(frame)  # type: ignore[arg-type]
                elif key == "odom":
                    poses.append(frame)  # type: ignore[arg-type]
                elif key in ("rgb_info", "thermal_info"):
                    infos.setdefault(key, frame)  # type: ignore[arg-type]
                else:
                    raw[key][frame.stamp_ns] = frame  # type: ignore[union-attr]
    trajectory = Trajectory.from_poses(poses)
    tf = TfTree(transforms, trajectories=(trajectory,))  # type: ignore[arg-type]
    flight = Flight(trajectory, tf, infos["rgb_info"], infos.get("thermal_info"))
    flight.scans = raw["scan"]  # type: ignore[assignment]
    flight.scan_gt = raw["scan_gt"]  # type: ignore[assignment]
    flight.rgb = raw["rgb"]  # type: ignore[assignment]
    flight.depth = {k: depth_from_image(v).depth for k, v in raw["depth"].items()}  # type: ignore[arg-type]
    flight.rgb_gt = {k: v.pixels for k, v in raw["rgb_gt"].items()}  # type: ignore[attr-defined]
    flight.rgb_boxes = raw["rgb_boxes"]  # type: ignore[assignment]
    flight.thermal = raw["thermal"]  # type: ignore[assignment]
    flight.thermal_boxes = raw["thermal_boxes"]  # type: ignore[assignment]
    return flight


def nearest(stamps: list[int], t: int) -> int | None:
    if not stamps:
        return None
    i = int(np.searchsorted(stamps, t))
    best = min((s for s in stamps[max(i - 1, 0) : i + 1]), key=lambda s: abs(s - t))
    return best
