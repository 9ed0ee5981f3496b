"""The real recordings in ../shared/real read and decode with their known counts and shapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan, PoseStamped
from semfuse_cli.logs import decode_message, open_log


def test_ouster_os1_three_organized_scans_with_time(real_data: Path) -> None:
    with open_log(real_data / "ouster_os1_128_urban.mcap") as log:
        assert log.topics["/ouster/points"].count == 3
        scans = [decode_message(m) for m in log.messages(topics=["/ouster/points"])]
    for scan in scans:
        assert isinstance(scan, LidarScan)
        assert scan.shape == (128, 1024) and scan.num_points == 131072
        assert scan.frame_id == "os_lidar"
        assert 0.81 < scan.num_valid / scan.num_points < 0.83  # README: 82 % valid
        assert scan.time_offset_ns is not None
        # One sweep at 10 Hz: per-point times span just under 100 ms.
        assert scan.time_offset_ns.min() >= 0
        assert 99_000_000 < scan.time_offset_ns.max() < 100_000_000
        assert scan.ring is not None and scan.ring.reshape(128, 1024)[5, 0] == 5
        # Low-bandwidth profile: intensity is zero, reflectivity is used instead.
        assert scan.intensity.max() > 0
        # Invalid returns sit at the origin and have zero range.
        assert np.all(scan.fields["range"][~scan.valid] == 0)


def test_nuscenes_six_cameras_with_infos(real_data: Path) -> None:
    with open_log(real_data / "nuscenes_sample.mcap") as log:
        frames = [(m.topic, decode_message(m)) for m in log.messages()]
    images = [(t, f) for t, f in frames if isinstance(f, ImageFrame)]
    infos = [(t, f) for t, f in frames if isinstance(f, CameraInfo)]
    assert len(images) == 6 and len(infos) == 6
    for _, img in images:
        assert img.pixels.shape == (900, 1600, 3) and img.encoding == "rgb8"
    for _, info in infos:
        assert (info.width, info.height) == (1600, 900) and info.k[2, 2] == 1.0
    (scan,) = [f for _, f in frames if isinstance(f, LidarScan)]
    assert scan.num_points == 34688 and scan.shape is None and scan.ring is not None
    assert len([f for _, f in frames if isinstance(f, PoseStamped)]) == 7
    front = dict(images)["/CAM_FRONT/image_rect_compressed"]
    assert front.stamp_ns == 1532402927612460000 and front.frame_id == "CAM_FRONT"


def test_semantickitti_scan(real_data: Path) -> None:
    path = real_data / "semantickitti_000000" / "semantickitti_000000.mcap"
    with open_log(path) as log:
        (scan,) = [decode_message(m) for m in log.messages(topics=["/velodyne_points"])]
    assert isinstance(scan, LidarScan) and scan.num_points == 123389
    raw = np.fromfile(path.parent / "000000.bin", dtype=np.float32).reshape(-1, 4)
    np.testing.assert_array_equal(scan.xyz, raw[:, :3])
    np.testing.assert_array_equal(scan.intensity, raw[:, 3])
