"""Messages with known content, written into logs of every format by the tests."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import CameraInfo, PoseStamped, Transform
from semfuse_cli.logs import encode, open_writer

T0 = 1_700_000_000_000_000_000
H, W = 4, 8


@dataclass(frozen=True)
class Expected:
    xyz: NDArray[np.float32]
    t_ns: NDArray[np.uint32]
    rgb: NDArray[np.uint8]
    depth_mm: NDArray[np.uint16]
    pose: NDArray[np.float64]
    k: NDArray[np.float64]


def rotation_z(angle: float) -> NDArray[np.float64]:
    c, s = np.cos(angle), np.sin(angle)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def cloud_fields() -> tuple[dict[str, NDArray[Any]], NDArray[np.float32]]:
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-10, 10, size=(H * W, 3)).astype(np.float32)
    xyz[3] = 0.0  # one missing return
    fields: dict[str, NDArray[Any]] = {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.arange(H * W, dtype=np.float32),
        "t": (np.arange(H * W) % W * 1000).astype(np.uint32),
        "ring": np.repeat(np.arange(H), W).astype(np.uint16),
    }
    return fields, xyz


def camera_info(stamp: int) -> CameraInfo:
    k = np.array([[400.0, 0, 320], [0, 410, 240], [0, 0, 1]])
    return CameraInfo(
        stamp_ns=stamp,
        frame_id="cam",
        width=640,
        height=480,
        distortion_model="plumb_bob",
        k=k,
        d=np.array([0.1, -0.05, 0.001, 0.002, 0.0]),
        r=np.eye(3),
        p=np.hstack([k, np.zeros((3, 1))]),
    )


def write_sample_log(path: Path, fmt: str, scans: int = 3) -> Expected:
    """A log with every decoded message type: scans at 10 Hz, images, odometry, static TF."""
    fields, xyz = cloud_fields()
    rgb = np.zeros((6, 10, 3), np.uint8)
    rgb[..., 0] = 200
    rgb[:, :5, 2] = 50
    depth = (np.arange(60, dtype=np.uint16).reshape(6, 10) * 100).astype(np.uint16)
    pose = rotation_z(0.3)
    pose[:3, 3] = (1.0, 2.0, 3.0)
    info = camera_info(T0)
    with open_writer(path, fmt) as w:  # type: ignore[arg-type]
        w.write(
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            T0,
            encode.tf_message([Transform(T0, "base_link", "lidar", pose, True)]),
            latched=True,
        )
        for i in range(scans):
            t = T0 + i * 100_000_000
            w.write(
                "/odom",
                "nav_msgs/msg/Odometry",
                t,
                encode.odometry(PoseStamped(t, "map", "base_link", pose)),
            )
            w.write(
                "/points",
                "sensor_msgs/msg/PointCloud2",
                t + 1,
                encode.pointcloud2(t + 1, "lidar", fields, H, W),
            )
            w.write(
                "/camera/color/image_raw",
                "sensor_msgs/msg/Image",
                t + 2,
                encode.image(t + 2, "cam", rgb, "rgb8"),
            )
            w.write(
                "/camera/depth/image_raw",
                "sensor_msgs/msg/Image",
                t + 3,
                encode.image(t + 3, "cam", depth, "16UC1"),
            )
            w.write(
                "/camera/color/image_raw/compressed",
                "sensor_msgs/msg/CompressedImage",
                t + 4,
                encode.compressed_image(t + 4, "cam", rgb, "png"),
            )
            w.write(
                "/camera/color/camera_info",
                "sensor_msgs/msg/CameraInfo",
                t + 5,
                encode.camera_info(info),
            )
    return Expected(xyz, fields["t"], rgb, depth, pose, info.k)


def write_noise_log(path: Path, fmt: str, count: int = 200) -> None:
    """Incompressible 64x64 RGB images, so the log spans several chunks (about 2.5 MB)."""
    rng = np.random.default_rng(7)
    with open_writer(path, fmt) as w:  # type: ignore[arg-type]
        for i in range(count):
            t = T0 + i * 10_000_000
            pixels = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
            w.write(
                "/camera/image", "sensor_msgs/msg/Image", t, encode.image(t, "cam", pixels, "rgb8")
            )
