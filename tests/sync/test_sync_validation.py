"""Mis-synchronized input is a clear error or a counted skip, never a wrong projection."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry import TfTree, Trajectory
from semfuse_cli.sync import (
    ImageSynchronizer,
    ScanSynchronizer,
    SensorFrame,
    SyncConfig,
    SyncError,
    SyncGeometry,
)

MS = 1_000_000
T0 = 5 * 10**9
K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])


def scan(t: int, offsets: bool = True) -> LidarScan:
    n = 4
    return LidarScan(
        t,
        "lidar",
        np.zeros((n, 3), np.float32),
        np.zeros(n, np.float32),
        np.ones(n, bool),
        time_offset_ns=np.array([0, 30, 60, 99], np.int64) * MS if offsets else None,
    )


def image(t: int, frame: str = "cam") -> ImageFrame:
    return ImageFrame(t, frame, np.zeros((2, 2, 3), np.uint8), "rgb8", "rgb8")


def geometry() -> SyncGeometry:
    poses = [PoseStamped(T0 + i * 100 * MS, "map", "base_link", np.eye(4)) for i in range(11)]
    tf = TfTree(
        [
            Transform(0, "base_link", "lidar", np.eye(4), True),
            Transform(0, "base_link", "cam", np.eye(4), True),
        ]
    )
    info = CameraInfo(0, "cam", 100, 80, "none", K, np.zeros(0), np.eye(3), np.zeros((3, 4)))
    return SyncGeometry(Trajectory.from_poses(poses), tf, {"cam": info})


def test_scan_outside_odometry_is_skipped_and_counted() -> None:
    sync = ScanSynchronizer(geometry=geometry(), streams=("rgb",))
    frames: list[tuple[str, SensorFrame]] = [
        ("lidar", scan(T0 + 100 * MS)),
        ("rgb", image(T0 + 100 * MS)),
        # the sweep of this scan ends 99 ms after the last pose
        ("lidar", scan(T0 + 1000 * MS)),
        ("rgb", image(T0 + 1000 * MS)),
    ]
    out = list(sync.run(iter(frames)))
    assert [s.scan.stamp_ns for s in out] == [T0 + 100 * MS]
    diag = sync.diagnostics()
    assert diag.skipped == {"no_pose": 1}
    # The RGB frame at the last pose is fine; it just has no scan left to join.
    assert diag.pair("lidar", "rgb").unused_targets == 1


def test_only_the_counted_span_counts_its_skips() -> None:
    # A --workers window reads a warm-up and a tail that the windows beside it count.
    frames: list[tuple[str, SensorFrame]] = [
        ("lidar", scan(T0 - 300 * MS)),  # before the odometry, outside the span
        ("rgb", image(T0 - 300 * MS, "cam_left")),  # no CameraInfo, outside the span
        ("lidar", scan(T0 + 100 * MS)),
        ("rgb", image(T0 + 100 * MS)),
        ("lidar", scan(T0 + 1000 * MS)),  # past the odometry, outside the span
    ]
    lenient = SyncConfig(on_missing_camera_info="skip")
    sync = ScanSynchronizer(lenient, geometry(), streams=("rgb",))
    sync.counted_ns = (T0, T0 + 500 * MS)
    out = list(sync.run(iter(frames)))
    assert [s.scan.stamp_ns for s in out] == [T0 + 100 * MS]  # skipped all the same
    diag = sync.diagnostics()
    assert diag.skipped == {} and diag.invalid_frames == {}
    sync = ScanSynchronizer(lenient, geometry(), streams=("rgb",))
    list(sync.run(iter(frames)))
    assert sync.diagnostics().skipped == {"no_pose": 2}
    assert sync.diagnostics().invalid_frames == {"rgb:no_camera_info": 1}


def test_scan_outside_odometry_can_be_an_error() -> None:
    sync = ScanSynchronizer(SyncConfig(on_missing_pose="error"), geometry(), streams=("rgb",))
    assert sync.push("lidar", scan(T0 + 900 * MS)) == []  # its sweep ends at the last pose
    with pytest.raises(SyncError, match=r"odometry does not cover \[4900000000, 4999000000\]"):
        sync.push("lidar", scan(T0 - 100 * MS))


def test_camera_without_camera_info() -> None:
    sync = ScanSynchronizer(geometry=geometry(), streams=("rgb",))
    with pytest.raises(
        SyncError, match=r"'cam_left' .* has no CameraInfo \(cameras with one: cam\)"
    ):
        sync.push("rgb", image(T0, "cam_left"))
    lenient = ScanSynchronizer(
        SyncConfig(on_missing_camera_info="skip"), geometry(), streams=("rgb",)
    )
    lenient.push("rgb", image(T0, "cam_left"))
    lenient.push("lidar", scan(T0))
    out = lenient.flush()
    assert out[0].rgb is None
    assert lenient.diagnostics().invalid_frames == {"rgb:no_camera_info": 1}


def test_frame_missing_from_tf() -> None:
    geo = geometry()
    sync = ScanSynchronizer(geometry=geo, streams=("rgb",))
    with pytest.raises(SyncError, match=r"no path from 'velodyne' to the base frame 'base_link'"):
        sync.push(
            "lidar",
            LidarScan(
                T0,
                "velodyne",
                np.zeros((1, 3), np.float32),
                np.zeros(1, np.float32),
                np.ones(1, bool),
            ),
        )
    skip = ScanSynchronizer(SyncConfig(on_missing_tf="skip"), geo, streams=())
    skip.push(
        "lidar",
        LidarScan(
            T0, "velodyne", np.zeros((1, 3), np.float32), np.zeros(1, np.float32), np.ones(1, bool)
        ),
    )
    assert skip.flush() == []
    assert skip.diagnostics().skipped == {"no_tf": 1}


def test_image_path_attaches_pose_and_skips_uncovered_frames() -> None:
    geo = geometry()
    sync = ImageSynchronizer(geometry=geo, streams=("lidar",))
    frames: list[tuple[str, SensorFrame]] = [
        ("rgb", image(T0 + 50 * MS)),
        ("lidar", scan(T0)),
        ("rgb", image(T0 - MS)),
    ]
    out = list(sync.run(iter(frames)))
    assert len(out) == 1 and out[0].pose is not None
    np.testing.assert_allclose(out[0].pose, np.eye(4))
    assert out[0].scan is not None and out[0].dt_scan_ns == -50 * MS
    assert sync.diagnostics().skipped == {"no_pose": 1}


def test_base_frame_override_and_no_trajectory() -> None:
    geo = SyncGeometry(tf=geometry().tf, base_frame="lidar")
    assert geo.base == "lidar"
    assert geo.check("rgb", image(T0)) is None
    assert SyncGeometry().base is None
    assert SyncGeometry().check("lidar", scan(T0, offsets=False)) is None


@pytest.mark.parametrize("points", [0, 4])
def test_a_scan_without_valid_points_is_skipped_and_counted(points: int) -> None:
    empty = dataclasses.replace(
        scan(T0 + 100 * MS),
        xyz=np.full((points, 3), np.nan, np.float32),
        intensity=np.zeros(points, np.float32),
        valid=np.zeros(points, bool),
        time_offset_ns=np.zeros(points, np.int64),
    )
    sync = ScanSynchronizer(geometry=geometry(), streams=())
    out = [*sync.push("lidar", empty), *sync.push("lidar", scan(T0 + 200 * MS)), *sync.flush()]
    assert [s.scan.stamp_ns for s in out] == [T0 + 200 * MS]
    assert sync.diagnostics().skipped == {"no_valid_points": 1}
