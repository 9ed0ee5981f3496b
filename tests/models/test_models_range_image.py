"""Range images: 2x subsampling of organized scans, spherical projection of unorganized ones,
and back-projection of pixel scores to every point (the range-image round trip)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from models_testdata import organized_scan, pixel_id_scores

from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.range_image import build_range_image
from semfuse_cli.models import backproject_scores
from semfuse_cli.models.lidar_input import BackProjection

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"


def test_organized_scan_is_subsampled_every_second_row_and_column() -> None:
    scan = organized_scan(np.full((4, 8), 10.0))
    image = build_range_image(scan, 2, 4)
    np.testing.assert_array_equal(image.point_index, [[0, 2, 4, 6], [16, 18, 20, 22]])
    assert image.valid.all()
    np.testing.assert_allclose(image.range, 10.0, rtol=1e-6)
    np.testing.assert_array_equal(image.intensity, image.point_index.astype(np.float32))
    np.testing.assert_allclose(image.xyz[1, 2], scan.xyz[20])
    # scan point (r, c) sits at (r / 2, c / 2)
    assert (image.point_row[11], image.point_col[11]) == (0.5, 1.5)


def test_kept_points_get_their_own_pixel_and_dropped_ones_the_closest_range() -> None:
    ranges = np.full((4, 8), 10.0)
    ranges[2, 2] = 20.0  # shown at pixel (1, 1)
    ranges[1, 1] = 19.0  # dropped; neighbours (0,0) (0,1) (1,0) are 10 m, (1,1) is 20 m
    ranges[1, 7] = 5.0  # dropped, last column: its neighbours wrap to column 0
    ranges[0, 0] = 5.5  # pixel (0, 0), the wrapped neighbour of (1, 7)
    scan = organized_scan(ranges)
    image = build_range_image(scan, 2, 4)
    picked = backproject_scores(pixel_id_scores(2, 4), image).argmax(axis=1)
    kept = image.point_index.ravel()
    np.testing.assert_array_equal(picked[kept], np.arange(8))
    assert picked[1 * 8 + 1] == 1 * 4 + 1  # the 20 m surface, not the 10 m one beside it
    assert picked[1 * 8 + 7] == 0  # across the 360 degree seam


def test_invalid_points_and_points_without_valid_neighbours_are_uniform() -> None:
    valid = np.ones((4, 8), bool)
    valid[0, 0] = False  # a hole in the image at pixel (0, 0)
    valid[3, 7] = False  # an invalid point that is not shown anyway
    scan = organized_scan(np.full((4, 8), 10.0), valid)
    image = build_range_image(scan, 2, 4)
    assert image.point_index[0, 0] == -1 and not image.valid[0, 0]
    assert np.isnan(image.point_row[31])
    out = backproject_scores(pixel_id_scores(2, 4), image)
    np.testing.assert_allclose(out[0], 1 / 8)  # invalid
    np.testing.assert_allclose(out[31], 1 / 8)  # invalid
    # (0, 1) sits at (0, 0.5): neighbours pixel (0, 0) (empty) and (0, 1) (valid)
    assert out[1].argmax() == 1 and out[1].max() == 1.0


def test_unorganized_scan_with_ring_uses_beams_top_to_bottom() -> None:
    # four beams, ring 0 at the bottom (Velodyne style); two points share pixel (0, 1)
    pitch = np.radians([-10.0, 0.0, 10.0, 20.0, 20.0, 20.0])
    azimuth = np.radians([0.0, 0.0, 0.0, 90.0, 90.0, 89.0])
    rng = np.array([10.0, 10.0, 10.0, 8.0, 4.0, 4.1])
    xyz = np.stack(
        [
            rng * np.cos(pitch) * np.cos(azimuth),
            rng * np.cos(pitch) * np.sin(azimuth),
            rng * np.sin(pitch),
        ],
        axis=1,
    ).astype(np.float32)
    ring = np.array([0, 1, 2, 3, 3, 3], np.uint16)
    scan = LidarScan(0, "lidar", xyz, np.zeros(6, np.float32), np.ones(6, bool), ring=ring)
    image = build_range_image(scan, 4, 4)
    # azimuth 0 -> u = 2 (column 2); azimuth 90 -> u = 1 (column 1); ring 3 (top) -> row 0
    assert image.point_index[3, 2] == 0 and image.point_index[1, 2] == 2
    assert image.point_index[0, 1] == 4  # the closest of the three points in that pixel
    picked = backproject_scores(pixel_id_scores(4, 4), image).argmax(axis=1)
    assert picked.tolist() == [14, 10, 6, 1, 1, 1]


def test_unorganized_scan_binned_by_elevation_with_a_given_field_of_view() -> None:
    pitch = np.radians([2.9, -24.9, -11.0])
    xyz = np.stack([10 * np.cos(pitch), np.zeros(3), 10 * np.sin(pitch)], axis=1).astype(np.float32)
    scan = LidarScan(0, "lidar", xyz, np.ones(3, np.float32), np.ones(3, bool))
    image = build_range_image(scan, 4, 8, fov_up_deg=3.0, fov_down_deg=-25.0)
    # v = (3 - pitch) / 28 * 4: 0.014 -> row 0, 3.99 -> row 3, 2.0 -> row 2; azimuth 0 -> column 4
    assert (
        image.point_index[0, 4] == 0
        and image.point_index[3, 4] == 1
        and image.point_index[2, 4] == 2
    )
    assert image.point_row[2] == pytest.approx(1.5, abs=1e-5)


def test_scan_without_valid_points() -> None:
    scan = LidarScan(
        0, "lidar", np.zeros((3, 3), np.float32), np.zeros(3, np.float32), np.zeros(3, bool)
    )
    image = build_range_image(scan, 2, 4)
    assert not image.valid.any()
    np.testing.assert_allclose(backproject_scores(np.full((2, 4, 5), 0.2, np.float32), image), 0.2)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    steps=st.sampled_from([(1, 1), (2, 2), (2, 4), (4, 2)]),
    hole_fraction=st.floats(0.0, 0.6),
)
def test_round_trip_properties(seed: int, steps: tuple[int, int], hole_fraction: float) -> None:
    rng = np.random.default_rng(seed)
    h, w = 4, 8
    ranges = rng.uniform(1.0, 50.0, size=(h * steps[0], w * steps[1]))
    valid = rng.random(ranges.shape) >= hole_fraction
    image = build_range_image(organized_scan(ranges, valid), h, w)
    scores = rng.dirichlet(np.ones(3), size=(h, w)).astype(np.float32)
    out = backproject_scores(scores, image)
    ids = backproject_scores(pixel_id_scores(h, w), image)
    # probability vectors stay probability vectors, for every point
    np.testing.assert_allclose(out.sum(axis=1), 1.0, rtol=1e-5)
    # a point the image shows gets exactly its own pixel
    shown = image.point_index[image.valid]
    np.testing.assert_array_equal(out[shown], scores[image.valid])
    # every other valid point takes a valid pixel at most one cell away (columns wrap)
    found = ids.max(axis=1) == 1.0
    pixel = ids.argmax(axis=1)
    rows, cols = pixel // w, pixel % w
    assert np.all(image.valid.ravel()[pixel[found]])
    pts = np.flatnonzero(found)
    assert np.all(np.abs(rows[pts] - image.point_row[pts]) <= 1.0)
    col_gap = np.abs(cols[pts] - image.point_col[pts])
    assert np.all(np.minimum(col_gap, w - col_gap) <= 1.0)
    # a valid point without any valid pixel around it is uniform; invalid points too
    np.testing.assert_allclose(out[~found], 1 / 3, rtol=1e-6)
    assert not np.any(found & ~valid.ravel())


def test_real_semantickitti_scan_round_trip() -> None:
    folder = REAL / "semantickitti_000000"
    if not (folder / "000000.bin").is_file():
        pytest.skip(f"real SemanticKITTI scan not found in {folder}")
    points = np.fromfile(folder / "000000.bin", dtype=np.float32).reshape(-1, 4)
    labels = np.fromfile(folder / "000000.label", dtype=np.uint32) & 0xFFFF
    scan = LidarScan(
        0, "velodyne", points[:, :3].copy(), points[:, 3].copy(), np.ones(len(points), bool)
    )
    image = build_range_image(scan, 64, 2048, fov_up_deg=3.0, fov_down_deg=-25.0)
    shown = image.point_index[image.valid]
    assert shown.size > 0.6 * len(points)
    # one-hot of the true labels of the shown points, back-projected to every point
    classes, dense = np.unique(labels, return_inverse=True)
    scores = np.zeros((64, 2048, classes.size), np.float32)
    scores[image.valid, dense[shown]] = 1.0
    predicted = backproject_scores(scores, image).argmax(axis=1)
    np.testing.assert_array_equal(predicted[shown], dense[shown])
    assert np.mean(predicted == dense) > 0.9


def _pixel_of(scores_hw3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Back-projected ``(row, col, 1)`` scores -> each point's pixel and whether it has one
    (points without get the uniform 1/3)."""
    found = scores_hw3[:, 2] == 1.0
    return scores_hw3[:, 0].astype(np.int64) * 10_000 + scores_hw3[:, 1].astype(np.int64), found


def _coordinate_scores(h: int, w: int) -> np.ndarray:
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([rows, cols, np.ones_like(rows)], axis=-1)


def _first_scan(name: str) -> LidarScan:
    path = REAL / name
    if not path.is_file():
        pytest.skip(f"real recording {path} not found")
    from semfuse_cli.logs import decode_message, open_log

    with open_log(path) as log:
        for message in log.messages():
            if message.msgtype == "sensor_msgs/msg/PointCloud2":
                frame = decode_message(message)
                assert isinstance(frame, LidarScan)
                return frame
    pytest.fail(f"{path} has no LiDAR scan")


def test_real_ouster_os0_scan_is_subsampled_like_the_paper() -> None:
    scan = _first_scan("ouster_os0_128_single.mcap")
    assert scan.shape == (128, 1024)
    image = build_range_image(scan, 64, 512)
    shown = image.point_index[image.valid]
    np.testing.assert_array_equal(shown // 1024 % 2, 0)  # every second row...
    np.testing.assert_array_equal(shown % 2, 0)  # ...and column
    pixel, found = _pixel_of(backproject_scores(_coordinate_scores(64, 512), image))
    rows, cols = np.nonzero(image.valid)
    np.testing.assert_array_equal(pixel[shown], rows * 10_000 + cols)
    # nearly every valid point, dropped or not, finds a pixel of its own surface
    assert found[scan.valid].mean() > 0.97
    assert not found[~scan.valid].any()


def test_real_nuscenes_scan_rows_follow_beam_elevation() -> None:
    scan = _first_scan("nuscenes_sample.mcap")
    assert scan.shape is None and scan.ring is not None
    image = build_range_image(scan, 64, 512)
    valid = image.valid
    pitch = np.degrees(np.arcsin(image.xyz[..., 2] / np.where(valid, image.range, 1.0)))
    rows = [pitch[r][valid[r]].mean() for r in range(64) if valid[r].any()]
    # 32 beams on 64 rows: every other row, top beam first
    assert len(rows) == 32 and np.all(np.diff(rows) < 0)
    shown = image.point_index[valid]
    pixel, _ = _pixel_of(backproject_scores(_coordinate_scores(64, 512), image))
    r, c = np.nonzero(valid)
    np.testing.assert_array_equal(pixel[shown], r * 10_000 + c)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), keep=st.floats(0.0, 1.0), cut=st.floats(0.0, 1.0))
def test_backprojection_gathers_like_a_per_point_lookup(seed: int, keep: float, cut: float) -> None:
    """Scores and labels of each point are its pixel's, uniform (label 0) without one; the
    same after cutting the scan to a subset of its points."""
    rng = np.random.default_rng(seed)
    n, h, w, c = 200, 3, 5, 4
    points = np.flatnonzero(rng.random(n) < keep).astype(np.intp)
    back = BackProjection(points, rng.integers(0, h * w, points.size).astype(np.intp), n)
    subset = np.flatnonzero(rng.random(n) < cut)
    scores = rng.random((h, w, c), dtype=np.float32)
    labels = rng.integers(0, 255, (h, w)).astype(np.uint8)
    for b in (back, back.subset(subset)):
        pixel = dict(zip(b.points.tolist(), b.pixels.tolist(), strict=True))
        want = np.full((b.num_points, c), np.float32(1 / c), dtype=np.float32)
        want_labels = np.zeros(b.num_points, dtype=np.uint8)
        for i, p in pixel.items():
            want[i] = scores.reshape(-1, c)[p]
            want_labels[i] = labels.reshape(-1)[p]
        np.testing.assert_array_equal(b.apply(scores), want)
        np.testing.assert_array_equal(b.apply_labels(labels), want_labels)


def test_scan_without_points() -> None:
    scan = LidarScan(
        0, "lidar", np.zeros((0, 3), np.float32), np.zeros(0, np.float32), np.zeros(0, bool)
    )
    image = build_range_image(scan, 2, 4)
    assert not image.valid.any() and image.xyz.shape == (2, 4, 3) and image.point_row.size == 0
    assert backproject_scores(np.full((2, 4, 5), 0.2, np.float32), image).shape == (0, 5)
