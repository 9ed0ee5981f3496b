"""Turning simulated frames into log messages (through the foundation's ``logs.encode``).

Sensor topics follow the drivers (ouster-ros, realsense2_camera, a FLIR driver); ground
truth goes to the separate ``/ground_truth/...`` topics, which the pipeline never reads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from semfuse_cli.frames import PoseStamped, Transform
from semfuse_cli.logs import LogWriter, encode
from semfuse_cli.sim.boxes import Boxes
from semfuse_cli.sim.config import CameraConfig, LidarConfig, SimConfig
from semfuse_cli.sim.lidar import OUSTER_OFFSETS, OUSTER_POINT_STEP, Sweep
from semfuse_cli.sim.sensors import ColorFrame, ThermalFrame

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"


@dataclass(frozen=True, slots=True)
class GroundTruthTopics:
    """Where the ground truth goes (documented in ``docs/simulator.md``)."""

    lidar_labels: str = "/ground_truth/lidar/labels"
    camera_labels: str = "/ground_truth/camera/labels"
    camera_boxes: str = "/ground_truth/camera/boxes"
    thermal_labels: str = "/ground_truth/thermal/labels"
    thermal_boxes: str = "/ground_truth/thermal/boxes"
    odometry: str = "/ground_truth/odom"

    def camera(self, name: str) -> tuple[str, str]:
        """Labels and boxes topics of the camera ``name`` (``camera``: the two above)."""
        return f"/ground_truth/{name}/labels", f"/ground_truth/{name}/boxes"


GT = GroundTruthTopics()


class Publisher:
    """Writes every kind of simulated message and counts them per topic."""

    def __init__(self, writer: LogWriter, config: SimConfig) -> None:
        self.writer = writer
        self.config = config
        self.counts: dict[str, int] = {}

    def _write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        self.writer.write(topic, msgtype, stamp_ns, msg, latched=latched)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def static(self, transforms: tuple[Transform, ...]) -> None:
        """``/tf_static`` and the LiDAR metadata, latched, at the start."""
        stamp = self.config.start_time_ns
        self._write("/tf_static", TF, stamp, encode.tf_message(transforms), latched=True)
        lidar = self.config.lidar
        if lidar.metadata_topic:
            self._write(
                lidar.metadata_topic,
                STRING,
                stamp,
                encode.string(lidar_metadata(lidar)),
                latched=True,
            )

    def sweep(self, sweep: Sweep) -> None:
        cfg = self.config.lidar
        h, w = sweep.shape
        msg = encode.pointcloud2(
            sweep.stamp_ns,
            cfg.frame_id,
            sweep.fields,
            h,
            w,
            offsets=OUSTER_OFFSETS,
            point_step=OUSTER_POINT_STEP,
            is_dense=True,
        )
        self._write(cfg.topic, POINTCLOUD2, sweep.stamp_ns, msg)
        if self.config.ground_truth.topics:
            labels = encode.pointcloud2(
                sweep.stamp_ns,
                cfg.frame_id,
                {"label": sweep.labels, "instance": sweep.instance},
                h,
                w,
                offsets={"label": 0, "instance": 4},
                point_step=8,
            )
            self._write(GT.lidar_labels, POINTCLOUD2, sweep.stamp_ns, labels)

    def color(self, frame: ColorFrame, cam: CameraConfig) -> None:
        """Colour (JPEG), its CameraInfo, aligned depth and its CameraInfo, ground truth."""
        stamp, fid = frame.stamp_ns, cam.frame_id
        jpeg = encode.compressed_image(stamp, fid, frame.rgb, "jpeg", cam.jpeg_quality)
        self._write(cam.color_topic, COMPRESSED, stamp, jpeg)
        self._write(cam.info_topic, CAMERA_INFO, stamp, encode.camera_info(frame.info))
        if frame.depth_mm is not None:
            depth = encode.image(stamp, fid, frame.depth_mm, "16UC1")
            self._write(cam.depth_topic, IMAGE, stamp, depth)
            self._write(cam.depth_info_topic, CAMERA_INFO, stamp, encode.camera_info(frame.info))
        if self.config.ground_truth.topics:
            labels_topic, boxes_topic = GT.camera(cam.name)
            labels = encode.image(stamp, fid, frame.labels, "mono8")
            self._write(labels_topic, IMAGE, stamp, labels)
            self._write(boxes_topic, STRING, stamp, encode.string(boxes_json(frame.boxes)))

    def thermal(self, frame: ThermalFrame) -> None:
        """Raw mono16 counts, the thermal CameraInfo, ground truth."""
        th = self.config.thermal
        stamp, fid = frame.stamp_ns, th.frame_id
        self._write(th.topic, IMAGE, stamp, encode.image(stamp, fid, frame.counts, "mono16"))
        self._write(th.info_topic, CAMERA_INFO, stamp, encode.camera_info(frame.info))
        if self.config.ground_truth.topics:
            labels = encode.image(stamp, fid, frame.labels, "mono8")
            self._write(GT.thermal_labels, IMAGE, stamp, labels)
            self._write(GT.thermal_boxes, STRING, stamp, encode.string(boxes_json(frame.boxes)))

    def odometry(self, published: PoseStamped, true: PoseStamped) -> None:
        self._write(
            self.config.odometry.topic, ODOMETRY, published.stamp_ns, encode.odometry(published)
        )
        if self.config.ground_truth.topics:
            self._write(GT.odometry, ODOMETRY, true.stamp_ns, encode.odometry(true))


def boxes_json(boxes: Boxes) -> str:
    """The JSON of one image's ground-truth boxes (see ``docs/simulator.md``)."""
    det = boxes.detections
    return json.dumps(
        {
            "stamp_ns": det.stamp_ns,
            "frame_id": det.frame_id,
            "label_set": "fused",
            "box_format": "x_min,y_min,x_max,y_max pixel edges",
            "boxes": np.round(det.boxes.astype(np.float64), 1).tolist(),
            "class_ids": det.class_ids.tolist(),
            "instance_ids": boxes.instance_ids.tolist(),
            "visible_pixels": boxes.pixels.tolist(),
        },
        separators=(",", ":"),
    )


def lidar_metadata(lidar: LidarConfig) -> str:
    """Driver-style metadata JSON (beam angles, mode, column layout) of the LiDAR."""
    last = lidar.extrinsics[-1]
    yaw = np.radians(last.rpy_deg[2])
    c, s = round(float(np.cos(yaw)), 12) + 0.0, round(float(np.sin(yaw)), 12) + 0.0
    x, y, z = (1000.0 * v for v in last.xyz)
    rate = round(lidar.rate_hz)
    return json.dumps(
        {
            "prod_line": lidar.model,
            "lidar_mode": f"{lidar.columns}x{rate}",
            "beam_altitude_angles": list(lidar.beam_altitudes_deg),
            "beam_azimuth_angles": [0.0] * lidar.beams,
            "lidar_origin_to_beam_origin_mm": 0.0,
            "lidar_to_sensor_transform": [c, -s, 0, x, s, c, 0, y, 0, 0, 1, z, 0, 0, 0, 1],
            "data_format": {
                "pixels_per_column": lidar.beams,
                "columns_per_frame": lidar.columns,
                "column_window": [0, lidar.columns - 1],
                "pixel_shift_by_row": [0] * lidar.beams,
                "udp_profile_lidar": "LEGACY",
            },
            "simulated": True,
        }
    )
