"""Streaming matching of scans with RGB, depth and thermal frames."""

from __future__ import annotations

import json
from collections.abc import Iterator

import numpy as np
import pytest

from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan
from semfuse_cli.sync import (
    ImageSynchronizer,
    ScanSynchronizer,
    SensorFrame,
    StreamConfig,
    SyncConfig,
    SyncError,
    UnknownStreamError,
)

MS = 1_000_000
T0 = 1_000 * 10**9
PIX = np.zeros((2, 2, 3), np.uint8)


def scan(t: int) -> LidarScan:
    return LidarScan(
        t, "lidar", np.zeros((1, 3), np.float32), np.zeros(1, np.float32), np.ones(1, bool)
    )


def rgb(t: int) -> ImageFrame:
    return ImageFrame(t, "cam", PIX, "rgb8", "rgb8")


def thermal(t: int) -> ImageFrame:
    return ImageFrame(t, "thermal", PIX[:, :, 0], "mono8", "mono8")


def depth(t: int) -> DepthFrame:
    return DepthFrame(t, "cam", np.ones((2, 2), np.float32))


def log_order(frames: list[tuple[str, SensorFrame, int]]) -> Iterator[tuple[str, SensorFrame]]:
    """Sort by arrival time (third element), as a log stores them."""
    for kind, frame, _ in sorted(frames, key=lambda f: f[2]):
        yield kind, frame


def flight(seconds: float = 2.0) -> list[tuple[str, SensorFrame, int]]:
    """LiDAR 10 Hz (arrives 100 ms after its stamp), RGB 30 Hz + depth 1 ms later, thermal 9 Hz."""
    frames: list[tuple[str, SensorFrame, int]] = []
    end = T0 + int(seconds * 1e9)
    for t in range(T0, end, 100 * MS):
        frames.append(("lidar", scan(t), t + 100 * MS))
    for t in range(T0 + 3 * MS, end, 33 * MS):
        frames.append(("rgb", rgb(t), t + 5 * MS))
        frames.append(("depth", depth(t + MS), t + 6 * MS))
    for t in range(T0 + 20 * MS, end, 111 * MS):
        frames.append(("thermal", thermal(t), t + 2 * MS))
    return frames


def nearest(stamps: list[int], t: int) -> int:
    return min(stamps, key=lambda s: (abs(s - t), s))


def test_each_scan_gets_nearest_frames() -> None:
    frames = flight()
    sync = ScanSynchronizer()
    out = list(sync.run(log_order(frames)))
    assert [s.scan.stamp_ns for s in out] == list(range(T0, T0 + 2 * 10**9, 100 * MS))
    rgb_stamps = [f.stamp_ns for k, f, _ in frames if k == "rgb"]
    thermal_stamps = [f.stamp_ns for k, f, _ in frames if k == "thermal"]
    for s in out:
        t = s.scan.stamp_ns
        assert s.rgb is not None and s.rgb.stamp_ns == nearest(rgb_stamps, t)
        assert s.dt_rgb_ns == s.rgb.stamp_ns - t
        assert s.depth is not None and s.depth.stamp_ns == s.rgb.stamp_ns + MS
        assert s.dt_depth_ns == MS
        near_th = nearest(thermal_stamps, t)
        if abs(near_th - t) <= 50 * MS:
            assert s.thermal is not None and s.thermal.stamp_ns == near_th
            assert s.dt_thermal_ns == near_th - t
        else:
            assert s.thermal is None and s.dt_thermal_ns is None
    diag = sync.diagnostics()
    assert diag.emitted == 20 and diag.frames_in["lidar"] == 20
    assert diag.pair("lidar", "rgb").matched == 20
    json.dumps(diag.to_dict())


def test_records_come_out_as_soon_as_settled_and_buffers_stay_bounded() -> None:
    sync = ScanSynchronizer()
    emitted_at: dict[int, int] = {}
    peak = 0
    for arrival, (kind, frame) in enumerate(log_order(flight(seconds=30.0))):
        for rec in sync.push(kind, frame):
            emitted_at[rec.scan.stamp_ns] = arrival
        buffered = sum(len(b) for b in sync._matcher.buffers.values())
        peak = max(peak, buffered + len(sync._matcher.pending))
    sync.flush()
    # 30 s of data, yet only a window of frames is ever held.
    assert peak < 30
    assert len(emitted_at) >= 299  # all but the last one before flush


def test_time_offsets_move_stamps_to_common_clock() -> None:
    # The thermal camera stamps 30 ms late; with its offset it matches exactly.
    cfg = SyncConfig(thermal=StreamConfig(tolerance_ns=5 * MS, offset_ns=-30 * MS))
    frames: list[tuple[str, SensorFrame, int]] = [
        ("lidar", scan(T0), 0),
        ("thermal", thermal(T0 + 30 * MS), 1),
        ("rgb", rgb(T0), 2),
        ("depth", depth(T0), 3),
    ]
    out = list(ScanSynchronizer(cfg).run(log_order(frames)))
    assert out[0].thermal is not None
    assert out[0].thermal.stamp_ns == T0 and out[0].dt_thermal_ns == 0


def test_missing_policies() -> None:
    frames: list[tuple[str, SensorFrame, int]] = [
        ("lidar", scan(T0), 0),
        ("rgb", rgb(T0 + 80 * MS), 1),
        ("lidar", scan(T0 + 200 * MS), 2),
        ("rgb", rgb(T0 + 200 * MS), 3),
    ]
    keep = list(ScanSynchronizer(streams=("rgb",)).run(log_order(frames)))
    assert [s.rgb is None for s in keep] == [True, False]
    skip_cfg = SyncConfig(rgb=StreamConfig(missing="skip"))
    skip_sync = ScanSynchronizer(skip_cfg, streams=("rgb",))
    skipped = list(skip_sync.run(log_order(frames)))
    assert [s.scan.stamp_ns for s in skipped] == [T0 + 200 * MS]
    assert skip_sync.diagnostics().skipped == {"missing_rgb": 1}
    err_cfg = SyncConfig(rgb=StreamConfig(missing="error"))
    with pytest.raises(SyncError, match=r"no rgb frame within 50\.0 ms .* 80\.0 ms away"):
        list(ScanSynchronizer(err_cfg, streams=("rgb",)).run(log_order(frames)))
    with pytest.raises(SyncError, match="no rgb frame was buffered"):
        list(ScanSynchronizer(err_cfg, streams=("rgb",)).run(iter([("lidar", scan(T0))])))


def test_disabled_streams_are_not_waited_for() -> None:
    sync = ScanSynchronizer(streams=())
    assert [s.scan.stamp_ns for s in sync.push("lidar", scan(T0))] == [T0]
    assert sync.push("rgb", rgb(T0)) == []
    assert sync.diagnostics().frames_in == {"lidar": 1, "rgb": 1}
    with pytest.raises(SyncError, match="depth stream is matched through the RGB"):
        ScanSynchronizer(streams=("depth",))


def test_silent_stream_settles_through_the_reorder_window() -> None:
    sync = ScanSynchronizer(streams=("rgb", "thermal"))
    assert sync.push("lidar", scan(T0)) == []
    assert sync.push("rgb", rgb(T0)) == []
    assert sync.push("rgb", rgb(T0 + 60 * MS)) == []  # rgb settled, thermal still open
    # Nothing on thermal, but the rest of the log moved on past the window.
    out = sync.push("rgb", rgb(T0 + 251 * MS))
    assert len(out) == 1 and out[0].thermal is None and out[0].rgb is not None


def test_out_of_order_and_late_frames_are_counted() -> None:
    sync = ScanSynchronizer(streams=("rgb",))
    sync.push("rgb", rgb(T0 + 10 * MS))
    sync.push("rgb", rgb(T0))
    sync.push("rgb", rgb(T0 + 900 * MS))
    sync.push("lidar", scan(T0 + 5 * MS))  # 895 ms behind the newest stamp
    sync.flush()
    diag = sync.diagnostics()
    assert diag.out_of_order == {"rgb": 1}
    assert diag.late == {"lidar": 1}


def test_wrong_kinds_and_types() -> None:
    sync = ScanSynchronizer()
    with pytest.raises(UnknownStreamError, match="unknown stream kind 'imu'"):
        sync.push("imu", scan(T0))
    with pytest.raises(UnknownStreamError, match="must be a LidarScan, got ImageFrame"):
        sync.push("lidar", rgb(T0))
    with pytest.raises(UnknownStreamError, match="unknown stream kind 'radar'"):
        ScanSynchronizer(streams=("radar",))


def test_image_path_pairs_rgb_with_depth_thermal_and_scan() -> None:
    sync = ImageSynchronizer()
    out = list(sync.run(log_order(flight(seconds=1.0))))
    assert len(out) == len(range(T0 + 3 * MS, T0 + 10**9, 33 * MS))
    for rec in out:
        assert rec.depth is not None and rec.dt_depth_ns == MS
        assert rec.scan is not None and rec.dt_scan_ns is not None
        scan_stamps = list(range(T0, T0 + 10**9, 100 * MS))
        assert rec.scan.stamp_ns == nearest(scan_stamps, rec.rgb.stamp_ns)
        assert rec.pose is None  # no trajectory given
    diag = sync.diagnostics()
    assert diag.path == "image"
    assert diag.pair("rgb", "lidar").matched == len(out)
    with pytest.raises(KeyError, match="rgb -> imu"):
        diag.pair("rgb", "imu")


def test_a_second_camera_is_matched_on_its_own_stream_and_clock() -> None:
    """``rgb@back`` frames (and their depth) come with each scan as a SyncedView, with the
    camera's own offset (sync.camera_offsets_ns); a scan without a back frame has none."""
    frames: list[tuple[str, SensorFrame, int]] = []
    for i in range(5):
        t = T0 + i * 100 * MS
        frames.append(("lidar", scan(t), t + 100 * MS))
        frames.append(("rgb", rgb(t + 2 * MS), t + 3 * MS))
        if i != 3:  # the back camera drops a frame
            back = ImageFrame(t + 30 * MS, "back", PIX, "rgb8", "rgb8")
            frames.append(("rgb@back", back, t + 31 * MS))
            frames.append(
                (
                    "depth@back",
                    DepthFrame(t + 31 * MS, "back", np.ones((2, 2), np.float32)),
                    t + 32 * MS,
                )
            )
    cfg = SyncConfig(camera_offsets_ns={"back": -25 * MS})
    sync = ScanSynchronizer(cfg, None, ["rgb", "rgb@back", "depth@back"])
    sync.camera_of.update({"rgb@back": "back", "depth@back": "back"})
    out = list(sync.run(log_order(frames)))
    assert len(out) == 5
    views = [s.others[0] for s in out]
    assert [v.camera for v in views] == ["back"] * 5
    assert {v.key for v in views} == {"rgb@back"}
    assert [v.dt_ns for v in views] == [5 * MS, 5 * MS, 5 * MS, None, 5 * MS]
    assert [v.dt_depth_ns for v in views] == [MS, MS, MS, None, MS]
    assert all(s.dt_rgb_ns == 2 * MS for s in out)  # the first camera keeps rgb.offset_ns
    pairs = {(p.reference, p.target): p for p in sync.diagnostics().pairs}
    assert pairs[("lidar", "rgb@back")].matched == 4
    assert pairs[("rgb@back", "depth@back")].matched == 4
