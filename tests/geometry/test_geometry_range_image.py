"""Range images: organized subsampling (128x1024 -> 64x512) and beam-angle projection."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry import RangeImageConfig, RangeImageError, build_range_image, point_ranges


def scan(
    xyz: np.ndarray, shape: tuple[int, int] | None = None, valid: np.ndarray | None = None
) -> LidarScan:
    n = xyz.shape[0]
    return LidarScan(
        stamp_ns=0,
        frame_id="lidar",
        xyz=xyz.astype(np.float32),
        intensity=np.arange(n, dtype=np.float32),
        valid=np.ones(n, bool) if valid is None else valid,
        shape=shape,
    )


def test_organized_takes_every_second_row_and_column() -> None:
    rows, cols = 128, 1024
    n = rows * cols
    xyz = np.zeros((n, 3), np.float32)
    xyz[:, 0] = 1.0 + np.arange(n) / n  # range encodes the point index
    valid = np.ones(n, bool)
    valid[2 * cols + 4] = False  # a missing return at row 2, column 4
    img = build_range_image(scan(xyz, (rows, cols), valid))
    assert img.shape == (64, 512)
    assert img.pixel_point[1, 3] == 2 * cols + 6
    assert img.pixel_point[1, 2] == -1 and not img.mask[1, 2]
    assert img.range[1, 3] == pytest.approx(1.0 + (2 * cols + 6) / n, rel=1e-6)
    assert img.intensity[1, 3] == 2 * cols + 6
    # Every valid point maps to its 2x2 cell; the dropped ones too.
    assert img.point_pixel[3 * cols + 7] == 1 * 512 + 3
    assert img.point_pixel[2 * cols + 4] == -1
    labels = np.arange(64 * 512).reshape(64, 512)
    back = img.to_points(labels, fill=-7)
    assert back[3 * cols + 7] == 515 and back[2 * cols + 4] == -7


def test_unorganized_by_beam_angles_hand_computed() -> None:
    cfg = RangeImageConfig(height=4, width=8, fov_up_deg=10.0, fov_down_deg=-30.0)
    el = np.radians([5.0, -25.0, 5.0])
    az = np.radians([0.0, 90.0, 0.0])
    rng = np.array([10.0, 5.0, 4.0])
    xyz = np.column_stack(
        [rng * np.cos(el) * np.cos(az), rng * np.cos(el) * np.sin(az), rng * np.sin(el)]
    )
    img = build_range_image(scan(xyz), cfg)
    # Row: (10 - 5) / 40 * 4 = 0.5 -> 0; (10 + 25) / 40 * 4 = 3.5 -> 3.
    # Column: 0.5 * (1 - az / pi) * 8: az 0 -> 4, az 90 deg -> 2.
    assert img.point_pixel.tolist() == [0 * 8 + 4, 3 * 8 + 2, 0 * 8 + 4]
    assert img.pixel_point[0, 4] == 2  # the nearer of two points wins the pixel
    assert img.pixel_point[3, 2] == 1
    assert img.mask.sum() == 2
    assert img.range[0, 4] == pytest.approx(4.0, rel=1e-6)


def test_unorganized_fov_from_data_and_invalid_points() -> None:
    xyz = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    img = build_range_image(
        scan(xyz, valid=np.array([True, True, True])), RangeImageConfig(height=2, width=4)
    )
    assert img.point_pixel.tolist() == [2, 4 + 2, -1]
    empty = build_range_image(scan(xyz, valid=np.zeros(3, bool)))
    assert not empty.mask.any() and empty.shape == (64, 512)
    assert math.isclose(float(empty.range.sum()), 0.0)


def test_errors() -> None:
    with pytest.raises(RangeImageError, match="organized 4x4 but has 3 points"):
        build_range_image(scan(np.zeros((3, 3)), (4, 4)))
    img = build_range_image(scan(np.ones((4, 3)), (2, 2)))
    with pytest.raises(RangeImageError, match="do not match"):
        img.to_points(np.zeros((3, 3)))


@pytest.mark.real
def test_real_os0_128_scan_becomes_64x512() -> None:
    path = Path(__file__).resolve().parents[2].parent / "shared" / "real"
    log_path = path / "ouster_os0_128_single.mcap"
    if not log_path.exists():
        pytest.skip(f"real recording {log_path} is absent")
    from semfuse_cli.logs import decode_message, open_log

    with open_log(log_path) as log:
        scans = [decode_message(m) for m in log.messages(topics=["/ouster/points"])]
    lidar = scans[0]
    assert isinstance(lidar, LidarScan) and lidar.shape == (128, 1024)
    img = build_range_image(lidar)
    assert img.shape == (64, 512)
    assert 0.6 < img.mask.mean() < 0.9  # the log's README: 74 % valid returns
    # Row 0 is the top beam: the median elevation falls row by row over the 90 deg FoV.
    safe = np.maximum(img.range, 1e-6)
    elevation = np.degrees(np.arcsin(np.where(img.mask, img.xyz[..., 2] / safe, np.nan)))
    per_row = np.nanmedian(elevation, axis=1)
    assert np.all(np.diff(per_row) < 0)
    assert per_row[0] > 40 and per_row[-1] < -40
    back = img.to_points(img.range, fill=0.0)
    valid = lidar.valid
    ranges = np.linalg.norm(lidar.xyz[valid], axis=1)
    # Every valid point gets its 2x2 cell's range, within the cell's spread.
    assert np.median(np.abs(back[valid] - ranges)) < 0.2


def test_point_ranges_equal_numpy_norms() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(0.0, 20.0, (1000, 3)).astype(np.float32)
    got = point_ranges(points)
    assert got.dtype == np.float32 and got.shape == (1000,)
    np.testing.assert_allclose(got, np.linalg.norm(points, axis=1), rtol=1e-6)
    grid = points.reshape(10, 100, 3).astype(np.float64)
    np.testing.assert_allclose(point_ranges(grid), np.linalg.norm(grid, axis=2), rtol=1e-12)
    assert point_ranges(np.array([[3.0, 4.0, 12.0]]))[0] == 13.0
