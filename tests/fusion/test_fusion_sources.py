"""`CloudFuser.fuse_sources`: the fused cloud and the image-only cloud from one projection."""

from __future__ import annotations

import dataclasses

import numpy as np
from fusion_scenes import MS, PERSON, T0, TAX, C, camera, detections, static_rig

from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion import CameraObservation, CloudFuser, CloudFusionConfig, Modality

CAM = camera(frame_id="cam")
THERMAL = camera(frame_id="thermal", width=60, height=50, f=60.0)
SCAN_NS = T0 + 200 * MS
CAM_NS = T0 + 250 * MS


def _scene() -> tuple[CloudFuser, LidarScan, np.ndarray, CameraObservation, CameraObservation]:
    rng = np.random.default_rng(5)
    n = 300
    xyz = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(-8, 8, n), rng.uniform(-4, 4, n)])
    scan = LidarScan(
        SCAN_NS,
        "lidar",
        xyz.astype(np.float32),
        np.ones(n, np.float32),
        rng.random(n) > 0.1,
        time_offset_ns=(rng.integers(0, 100, n) * MS).astype(np.int64),
    )
    lidar = rng.dirichlet(np.ones(C), n).astype(np.float32)
    seg = rng.dirichlet(np.ones(C), (CAM.height, CAM.width)).astype(np.float32)
    rgb = CameraObservation(CAM_NS, seg, detections([[20, 10, 70, 60]], [PERSON], [0.8]))
    thermal = CameraObservation(
        CAM_NS + 30 * MS, detections=detections([[10, 5, 40, 45]], [PERSON], [0.7])
    )
    traj, tf = static_rig(("cam", "thermal"), (0.0, 0.1))
    fuser = CloudFuser(CloudFusionConfig(), TAX, traj, tf, rgb_camera=CAM, thermal_camera=THERMAL)
    return fuser, scan, lidar, rgb, thermal


def test_fused_cloud_is_the_one_fuse_gives() -> None:
    fuser, scan, lidar, rgb, thermal = _scene()
    fused, only = fuser.fuse_sources(scan, lidar, {"rgb": rgb, "thermal": thermal})
    expected = fuser.fuse(scan, lidar, rgb, thermal)
    np.testing.assert_array_equal(fused.scores, expected.scores)
    np.testing.assert_array_equal(fused.labels, expected.labels)
    assert only is not None
    assert (
        fuser.fuse_sources(scan, lidar, {"rgb": rgb, "thermal": thermal}, image_only=False)[1]
        is None
    )


def test_image_only_cloud_is_w_img_1_over_uniform_lidar_scores() -> None:
    fuser, scan, lidar, rgb, thermal = _scene()
    _, only = fuser.fuse_sources(scan, lidar, {"rgb": rgb, "thermal": thermal})
    assert only is not None
    uniform = np.full_like(lidar, 1.0 / C)
    camera_only = fuser.with_config(dataclasses.replace(fuser.config, w_img=1.0))
    expected = camera_only.fuse(scan, uniform, rgb, thermal)
    np.testing.assert_allclose(only.scores, expected.scores, atol=1e-7)
    seen = (only.modalities & np.uint8(Modality.RGB_SEG)) != 0
    assert seen.sum() > 10
    # where the RGB segmentation decides, the LiDAR no longer contributes (w_img = 1)
    assert not np.any(only.modalities[seen] & np.uint8(Modality.LIDAR))
    # points no camera saw keep the uniform scores: no information
    unseen = scan.valid & ((only.modalities & np.uint8(0b1110)) == 0)
    np.testing.assert_allclose(only.scores[unseen], 1.0 / C, atol=1e-7)
    # labels: the argmax of the scores, class 0 for the uniform ones
    np.testing.assert_array_equal(only.labels[scan.valid], only.scores[scan.valid].argmax(1))
    assert unseen.any() and np.all(only.labels[unseen] == 0)


def test_image_only_labels_from_detections_alone() -> None:
    """Without a segmentation, the image-only labels are the detections' votes."""
    fuser, scan, lidar, rgb, thermal = _scene()
    boxes_only = CameraObservation(rgb.stamp_ns, detections=rgb.detections)
    _, only = fuser.fuse_sources(scan, lidar, {"rgb": boxes_only, "thermal": thermal})
    assert only is not None
    voted = scan.valid & ((only.modalities & np.uint8(0b1110)) != 0)
    assert voted.sum() > 5
    np.testing.assert_array_equal(only.labels[scan.valid], only.scores[scan.valid].argmax(1))
    assert np.all(only.labels[voted] == PERSON)
