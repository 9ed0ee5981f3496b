"""Logs as other people's drivers record them (issue 17's cases), written by the tests.

Each writer reproduces one case: a ros1-profile MCAP of an Ouster OS1-64 with its img_node
LiDAR images and no camera, a ROS 1 bag from a truck (a Luminar LiDAR, odometry without a
child frame, header stamps months away from the log time), KITTI-like frames whose
calibration changes mid-log, a static rig with a single odometry pose, driver per-point time
layouts, rosbag2 Foxy folders and Git LFS pointers. The LiDAR sees an analytic street (a
ground plane, two house fronts, a box), so every model has something to label.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import Writer as McapWriter
from numpy.typing import NDArray
from rosbags.convert.converter import migrate_message

from semfuse_cli.frames import Transform
from semfuse_cli.logs import encode
from semfuse_cli.logs._typestores import ros1_store, ros2_store

T_LOG = 1_700_000_000_000_000_000  # the recording's clock
OUSTER_POINT_STEP = 48


def street_ranges(
    directions: NDArray[np.float64], height_m: float = 1.8
) -> NDArray[np.float64]:
    """Range along each unit ray ``(N, 3)`` from a sensor ``height_m`` above a flat street
    between two house fronts (y = +-9 m) with a box (a parked car, 6..10 m ahead); NaN
    where a ray hits nothing within 120 m."""
    d = np.asarray(directions, dtype=np.float64)
    out = np.full(d.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        ground = np.where(d[:, 2] < -1e-6, -height_m / d[:, 2], np.inf)
        walls = np.where(np.abs(d[:, 1]) > 1e-6, 9.0 / np.abs(d[:, 1]), np.inf)
        walls = np.where(d[:, 2] * walls + height_m < 12.0, walls, np.inf)  # 12 m high
        out = np.minimum(out, np.minimum(ground, walls))
        # The box: x 6..10, y 1..3, z from the street to 1.5 m, hit on its front face x = 6.
        front = np.where(d[:, 0] > 1e-6, 6.0 / d[:, 0], np.inf)
        y, z = d[:, 1] * front, d[:, 2] * front + height_m
        out = np.where((y > 1) & (y < 3) & (z > 0) & (z < 1.5) & (front < out), front, out)
    return np.where(out < 120.0, out, np.nan)


def beam_directions(
    elevations_deg: NDArray[np.float64], columns: int
) -> NDArray[np.float64]:
    """``(H * W, 3)`` unit rays of a spinning LiDAR, rows top to bottom, columns from +x
    turning clockwise as Ouster's (azimuth ``2 pi (1 - c / W)``)."""
    el = np.radians(np.asarray(elevations_deg, dtype=np.float64))[:, None]
    az = 2 * np.pi * (1.0 - np.arange(columns) / columns)[None, :]
    return np.stack(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el) + 0 * az], axis=-1
    ).reshape(-1, 3)


def ouster_fields(
    rows: int, columns: int, sweep_ns: int = 100_000_000
) -> dict[str, NDArray[Any]]:
    """The ouster-ros ``ouster_ros::Point`` fields of one scan of the street."""
    elevations = np.linspace(16.6, -16.6, rows)
    rays = beam_directions(elevations, columns)
    rng = street_ranges(rays)
    valid = np.isfinite(rng)
    xyz = np.where(valid[:, None], rays * np.nan_to_num(rng)[:, None], 0.0).astype(np.float32)
    col = np.tile(np.arange(columns), rows)
    return {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.where(valid, 100.0, 0.0).astype(np.float32),
        "t": (col * sweep_ns // columns).astype(np.uint32),
        "reflectivity": np.where(valid, 40, 0).astype(np.uint16),
        "ring": np.repeat(np.arange(rows), columns).astype(np.uint16),
        "ambient": np.full(rows * columns, 7, np.uint16),
        "range": (np.nan_to_num(rng) * 1000).astype(np.uint32),
    }


OUSTER_OFFSETS = {
    "x": 0,
    "y": 4,
    "z": 8,
    "intensity": 16,
    "t": 20,
    "reflectivity": 24,
    "ring": 26,
    "ambient": 28,
    "range": 32,
}


class Ros1Mcap:
    """A ros1-profile MCAP (ROS 1 messages, ``ros1msg`` schemas), as the mcap CLI's
    ``convert`` or foxglove's recorder write a ROS 1 system's topics."""

    def __init__(self, path: Path) -> None:
        self._file = path.open("wb")
        self._writer = McapWriter(self._file)
        self._writer.start(profile="ros1", library="a driver of someone else")
        self._channels: dict[str, int] = {}
        self._cache: dict[str, object] = {}

    def write(self, topic: str, msgtype: str, log_time_ns: int, msg: Any) -> None:
        """A ROS 2 Humble message object, migrated to its ROS 1 definition."""
        ros1 = migrate_message(ros2_store(), ros1_store(), msgtype, msgtype, self._cache, msg)
        data = bytes(ros1_store().serialize_ros1(ros1, msgtype))
        text, _ = ros1_store().generate_msgdef(msgtype)
        self.write_raw(topic, msgtype.replace("/msg/", "/"), text, log_time_ns, data)

    def write_raw(
        self, topic: str, ros1_type: str, definition: str, log_time_ns: int, data: bytes
    ) -> None:
        """A message of a type semfuse does not know (a driver's own), already serialized."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = self._writer.register_schema(ros1_type, "ros1msg", definition.encode())
            channel = self._writer.register_channel(topic, "ros1", schema)
            self._channels[topic] = channel
        self._writer.add_message(channel, log_time_ns, data, log_time_ns)

    def close(self) -> None:
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()


def write_ouster_img_node_mcap(path: Path, scans: int = 3) -> Path:
    """An Ouster OS1-64 (512 x 10 mode) recorded by the ROS 1 driver into a ros1 MCAP: the
    organized cloud, the img_node's mono8 LiDAR images (range, intensity, noise), IMU and
    raw packets, the driver's static TF; no camera, no CameraInfo, no odometry."""
    rows, columns = 64, 512
    fields = ouster_fields(rows, columns)
    image = (np.arange(rows * columns) % 251).astype(np.uint8).reshape(rows, columns)
    imu = ros2_store().types["sensor_msgs/msg/Imu"]
    writer = Ros1Mcap(path)
    lidar = np.eye(4)
    lidar[:3, :3] = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]  # os_lidar: 180 deg about z
    lidar[2, 3] = 0.036
    writer.write(
        "/tf_static",
        "tf2_msgs/msg/TFMessage",
        T_LOG,
        encode.tf_message([Transform(T_LOG, "os_sensor", "os_lidar", lidar, True)]),
    )
    for i in range(scans):
        t = T_LOG + i * 100_000_000
        for k in range(10):
            ti = t + k * 10_000_000
            writer.write(
                "/os_cloud_node/imu",
                "sensor_msgs/msg/Imu",
                ti,
                imu(
                    header=encode.header(ti, "os_imu"),
                    orientation=ros2_store().types["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=0.0, w=1.0
                    ),
                    orientation_covariance=np.zeros(9),
                    angular_velocity=ros2_store().types["geometry_msgs/msg/Vector3"](
                        x=0.0, y=0.0, z=0.0
                    ),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=ros2_store().types["geometry_msgs/msg/Vector3"](
                        x=0.0, y=0.0, z=9.81
                    ),
                    linear_acceleration_covariance=np.zeros(9),
                ),
            )
            writer.write_raw(
                "/os_node/lidar_packets",
                "ouster_ros/PacketMsg",
                "uint8[] buf\n",
                ti,
                (12608).to_bytes(4, "little") + bytes(12608),
            )
        cloud = encode.pointcloud2(
            t, "os_lidar", fields, rows, columns, offsets=OUSTER_OFFSETS, point_step=48
        )
        writer.write("/os_cloud_node/points", "sensor_msgs/msg/PointCloud2", t, cloud)
        for name in ("range_image", "intensity_image", "noise_image"):
            writer.write(
                f"/img_node/{name}",
                "sensor_msgs/msg/Image",
                t,
                encode.image(t, "os_lidar", image, "mono8"),
            )
    writer.close()
    return path


def point_counts(fields: Mapping[str, NDArray[Any]]) -> int:
    """Valid returns of a field set (non-zero xyz)."""
    xyz = np.stack([fields["x"], fields["y"], fields["z"]], axis=1)
    return int(np.count_nonzero(np.any(xyz != 0, axis=1)))
