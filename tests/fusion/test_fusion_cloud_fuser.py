"""CloudFuser: deskewed projection on a moving platform, synced input, rig errors."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fusion_scenes import (
    BUILDING,
    MS,
    PERSON,
    ROAD,
    T0,
    TAX,
    C,
    camera,
    detections,
    fused_only,
    gradient_scores,
    one_hot,
    static_rig,
)

from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan
from semfuse_cli.fusion import (
    CameraObservation,
    CloudFuser,
    CloudFusionConfig,
    FusionInputError,
    Modality,
    PointView,
)
from semfuse_cli.geometry import MotionChain
from semfuse_cli.sync import SyncedScan

CAM = camera(frame_id="cam")
THERMAL = camera(frame_id="thermal", width=60, height=50, f=60.0)
SCAN_NS = T0 + 200 * MS
CAM_NS = T0 + 250 * MS
# A world point 10 m ahead of the base at T0, 2 m to the left; the base flies +x at 2 m/s.
WORLD = np.array([10.0, 2.0, 0.0])


def scan_of_one_point(offsets_ms: list[int]) -> LidarScan:
    """The same world point measured at several times of the sweep (LiDAR = base frame)."""
    t = np.array(offsets_ms, dtype=np.int64) * MS
    base_x = 2.0 * (SCAN_NS + t - T0) / 1e9
    xyz = np.tile(WORLD, (t.size, 1))
    xyz[:, 0] -= base_x
    return LidarScan(
        SCAN_NS,
        "lidar",
        xyz.astype(np.float32),
        np.ones(t.size, np.float32),
        np.ones(t.size, bool),
        time_offset_ns=t,
    )


def fuser(**cfg: Any) -> CloudFuser:
    traj, tf = static_rig(("cam", "thermal"), (0.0, 0.1))
    return CloudFuser(
        CloudFusionConfig(**cfg), TAX, traj, tf, rgb_camera=CAM, thermal_camera=THERMAL
    )


def test_deskewed_points_land_where_the_camera_saw_them() -> None:
    scan = scan_of_one_point([0, 20, 60, 99])
    lidar = one_hot(PERSON, 4, 0.9)
    out = fuser(w_img=1.0).fuse(scan, lidar, rgb=CameraObservation(CAM_NS, gradient_scores(CAM)))
    depth = WORLD[0] - 2.0 * (CAM_NS - T0) / 1e9  # 9.5 m
    u = 49.5 + 100.0 * (-WORLD[1] / depth)
    np.testing.assert_allclose(out.scores[:, BUILDING], 0.2 + 0.006 * u, atol=2e-6)
    assert out.in_fov.all()
    # Without deskewing, each point is placed with the scan stamp's pose: a 20 ms
    # later measurement is 4 cm nearer, so it lands further off-centre.
    skewed = fuser(w_img=1.0, deskew=False).fuse(
        scan, lidar, rgb=CameraObservation(CAM_NS, gradient_scores(CAM))
    )
    assert np.ptp(skewed.scores[:, BUILDING]) > 1e-3


def test_matches_fuse_points_with_the_direct_chain() -> None:
    rng = np.random.default_rng(3)
    n = 200
    xyz = np.column_stack([rng.uniform(3, 20, n), rng.uniform(-6, 6, n), rng.uniform(-4, 4, n)])
    offsets = rng.integers(0, 100, n) * MS
    scan = LidarScan(
        SCAN_NS,
        "lidar",
        xyz.astype(np.float32),
        np.ones(n, np.float32),
        rng.random(n) > 0.1,
        time_offset_ns=offsets.astype(np.int64),
    )
    lidar = rng.dirichlet(np.ones(C), n).astype(np.float32)
    seg = rng.dirichlet(np.ones(C), (CAM.height, CAM.width)).astype(np.float32)
    dets = detections([[20, 10, 70, 60]], [PERSON], [0.8])
    th_dets = detections([[10, 5, 40, 45]], [PERSON], [0.7])
    f = fuser()
    rgb = CameraObservation(CAM_NS, seg, dets)
    thermal = CameraObservation(CAM_NS + 30 * MS, detections=th_dets)
    got = f.fuse(scan, lidar, rgb, thermal)
    index = np.flatnonzero(scan.valid)
    views = [
        PointView(
            "rgb",
            CAM,
            MotionChain(f.trajectory, f.tf, "lidar", "cam").points_in_camera(
                scan, CAM_NS, index=index
            ),
            rgb,
        ),
        PointView(
            "thermal",
            THERMAL,
            MotionChain(f.trajectory, f.tf, "lidar", "thermal").points_in_camera(
                scan, CAM_NS + 30 * MS, index=index
            ),
            thermal,
        ),
    ]
    # The fuser measures its LiDAR's spacing on the scan; the function takes it.
    spacing = f.spacing(scan)
    want = fused_only(lidar, views, f.config, TAX, valid=scan.valid, spacing=spacing)
    np.testing.assert_allclose(got.scores, want.scores, atol=1e-5)
    np.testing.assert_array_equal(got.in_fov, want.in_fov)
    np.testing.assert_array_equal(got.modalities, want.modalities)
    assert (got.modalities & Modality.THERMAL_DET).any()
    assert (got.stamp_ns, got.frame_id) == (SCAN_NS, "lidar")


def test_fuse_synced_uses_the_frame_stamps() -> None:
    scan = scan_of_one_point([0])
    rgb = ImageFrame(CAM_NS, "cam", np.zeros((80, 100, 3), np.uint8), "rgb8", "rgb8")
    depth = DepthFrame(CAM_NS, "cam", np.full((80, 100), 3.0, np.float32))
    synced = SyncedScan(scan, rgb=rgb, depth=depth)
    out = fuser(occlusion="depth").fuse_synced(
        synced, one_hot(ROAD, 1), rgb_scores=gradient_scores(CAM)
    )
    # The depth image says a surface at 3 m hides the point at 9.5 m: LiDAR scores stay.
    assert out.in_fov.tolist() == [True]
    assert out.modalities.tolist() == [Modality.LIDAR]
    with pytest.raises(FusionInputError, match="without a thermal frame"):
        fuser().fuse_synced(
            synced, one_hot(ROAD, 1), thermal_detections=detections([[0, 0, 5, 5]], [PERSON], [0.5])
        )
    with pytest.raises(FusionInputError, match="without an RGB frame"):
        fuser().fuse_synced(SyncedScan(scan), one_hot(ROAD, 1), rgb_scores=gradient_scores(CAM))


def test_observation_for_a_missing_camera_is_an_error() -> None:
    traj, tf = static_rig()
    only_rgb = CloudFuser(CloudFusionConfig(), TAX, traj, tf, rgb_camera=CAM)
    with pytest.raises(FusionInputError, match="has no thermal camera"):
        only_rgb.fuse(scan_of_one_point([0]), one_hot(ROAD, 1), thermal=CameraObservation(CAM_NS))
    plain = only_rgb.fuse(scan_of_one_point([0]), one_hot(ROAD, 1))
    assert plain.labels.tolist() == [ROAD] and not plain.in_fov.any()
    other = only_rgb.with_config(CloudFusionConfig(w_img=0.2))
    assert other.config.w_img == 0.2 and other.cameras["rgb"] is CAM


@pytest.mark.parametrize("points", [0, 3])
def test_a_scan_without_valid_points_fuses_to_its_lidar_scores(points: int) -> None:
    scan = LidarScan(
        SCAN_NS,
        "lidar",
        np.full((points, 3), np.nan, np.float32),
        np.zeros(points, np.float32),
        np.zeros(points, bool),
        time_offset_ns=np.zeros(points, np.int64),
    )
    lidar = one_hot(ROAD, points)
    out = fuser().fuse(scan, lidar, rgb=CameraObservation(CAM_NS, gradient_scores(CAM)))
    assert out.scores.shape == (points, C) and not out.in_fov.any()
