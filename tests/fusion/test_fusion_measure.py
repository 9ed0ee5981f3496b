"""Measurement helpers (IoU, Table II layout, flicker) and the flight drivers on small
hand-made sequences. The figures of simulated flights come from the same drivers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fusion_scenes import (
    BUILDING,
    MS,
    PERSON,
    ROAD,
    T0,
    TAX,
    VEGETATION,
    C,
    camera,
    detections,
    one_hot,
    static_rig,
)

from semfuse_cli.evaluation import EvaluationError
from semfuse_cli.evaluation.confusion import confusion_matrix, iou_from_counts
from semfuse_cli.evaluation.fusion_measure import (
    CloudSample,
    ImageSample,
    behind_persons,
    flicker_counts,
    measure_cloud_fusion,
    measure_image_fusion,
)
from semfuse_cli.evaluation.tables import table_ii
from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion import (
    CameraObservation,
    CloudFuser,
    CloudFusionConfig,
    ImageFusionConfig,
    ImageObservation,
    PixelWarper,
)

CAM = camera(width=160, height=120, f=120.0)


def test_confusion_and_iou_by_hand() -> None:
    truth = np.array([0, 0, 0, 2, 2, 9, 255], dtype=np.uint8)
    pred = np.array([0, 0, 2, 2, 255, 9, 0], dtype=np.uint8)
    conf = confusion_matrix(pred, truth, C)
    assert conf.shape == (C, C + 1) and conf.sum() == 6  # the unlabeled truth is ignored
    iou = iou_from_counts(conf)
    assert iou[0] == pytest.approx(2 / 3)  # TP 2, FN 1
    assert iou[2] == pytest.approx(1 / 3)  # TP 1, FP 1, FN 1 (predicted unlabeled)
    assert iou[9] == 1.0 and math.isnan(iou[5])
    masked = confusion_matrix(pred, truth, C, truth == 0)
    assert masked.sum() == 3
    with pytest.raises(EvaluationError, match="differ in size"):
        confusion_matrix(pred[:3], truth, C)
    with pytest.raises(EvaluationError, match="the mask has 2 entries"):
        confusion_matrix(pred, truth, C, np.ones(2, bool))


def test_table_ii_layout() -> None:
    iou = np.full(C, np.nan)
    iou[[BUILDING, ROAD, VEGETATION, PERSON]] = [0.815, 0.738, 0.059, 0.001]
    text = table_ii([("point cloud segmentation", iou)], TAX)
    lines = text.splitlines()
    assert lines[0] == (
        "| Segmentation Method | Build. | Road | Veg. | Pers. | Bike | Car | Obj. | Mean |"
    )
    assert lines[2] == "| point cloud segmentation | 81.5 | 73.8 | 5.9 | 0.1 | – | – | – | 40.3 |"


def test_flicker_counts_by_hand() -> None:
    w = PixelWarper(camera(width=4, height=2, f=4.0))
    depth = np.full((2, 4), 5.0, np.float32)
    corr = w.correspondence(depth, np.eye(4), depth)
    prev = np.array([[1, 1, 2, 2], [3, 3, 3, 3]], np.uint8)
    now = np.array([[1, 2, 2, 2], [3, 3, 0, 3]], np.uint8)
    select = np.array([[True, True, True, True], [True, True, False, True]])
    assert flicker_counts(prev, now, corr, select) == (1, 7)


# ------------------------------------------------------------------ a tiny cloud flight
def grid(x: float, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    yy, zz = np.meshgrid(ys, zs)
    return np.column_stack([np.full(yy.size, x), yy.ravel(), zz.ravel()])


def cloud_flight(scans: int = 3) -> tuple[CloudFuser, list[CloudSample]]:
    """A person 8 m ahead before a building wall at 12 m, vegetation behind the platform.

    The LiDAR segmentation mistakes the person for vegetation (as in the paper) and 30 % of
    the wall; the RGB CNN finds only the upper half of the person; the detector the whole.
    """
    traj, tf = static_rig()
    fuser = CloudFuser(CloudFusionConfig(), TAX, traj, tf, rgb_camera=CAM)
    person = grid(8.0, np.linspace(-0.3, 0.3, 7), np.linspace(-1.7, 0.1, 19))
    wall = grid(12.0, np.linspace(-6, 6, 61), np.linspace(-3, 3, 31))
    behind = grid(-10.0, np.linspace(-6, 6, 13), np.linspace(-2, 2, 5))
    world = np.vstack([person, wall, behind])
    truth = np.concatenate(
        [
            np.full(len(person), PERSON),
            np.full(len(wall), BUILDING),
            np.full(len(behind), VEGETATION),
        ]
    ).astype(np.uint8)
    rng = np.random.default_rng(0)
    samples = []
    for i in range(scans):
        stamp = T0 + (200 + 100 * i) * MS
        base_x = 2.0 * (stamp - T0) / 1e9
        xyz = world - [base_x, 0.0, 0.0]
        scan = LidarScan(
            stamp,
            "lidar",
            xyz.astype(np.float32),
            np.ones(len(xyz), np.float32),
            np.ones(len(xyz), bool),
        )
        lidar_labels = np.where(truth == PERSON, VEGETATION, truth)
        wrong = (truth == BUILDING) & (rng.random(len(truth)) < 0.3)
        lidar_labels[wrong] = VEGETATION
        lidar = one_hot(0, len(truth), 0.0)
        lidar[:] = 0.4 / (C - 1)
        lidar[np.arange(len(truth)), lidar_labels] = 0.6
        # The person's image box (optical frame: x = -y_base, y = -z_base, z = x_base).
        cam_pts = np.column_stack([-xyz[:, 1], -xyz[:, 2], xyz[:, 0]])
        uv, _ = CAM.project(cam_pts[: len(person)])
        x0, y0 = uv.min(axis=0) - 8  # a loose box, as detectors give
        x1, y1 = uv.max(axis=0) + 8
        seg = np.zeros((CAM.height, CAM.width, C), np.float32)
        seg[:] = one_hot(BUILDING, 1, 0.8)[0]
        top, left, right = int(uv[:, 1].min()), int(uv[:, 0].min()), int(uv[:, 0].max())
        seg[top : int(uv[:, 1].mean()), left : right + 1] = one_hot(PERSON, 1, 0.7)[0]
        dets = detections([[x0, y0, x1, y1]], [PERSON], [0.9])
        samples.append(CloudSample(scan, lidar, truth, CameraObservation(stamp, seg, dets)))
    return fuser, samples


def test_cloud_measurement_on_a_hand_made_flight() -> None:
    fuser, samples = cloud_flight()
    report = measure_cloud_fusion(samples, fuser)
    iou = report.iou
    assert report.scans == 3 and report.person_points == 3 * 133
    lidar, fused = iou["point cloud segmentation"], iou["fused semantic cloud"]
    assert lidar[PERSON] == 0.0 and fused[PERSON] > 0.9
    assert np.nanmean(fused[[BUILDING, VEGETATION, PERSON]]) > np.nanmean(
        lidar[[BUILDING, VEGETATION, PERSON]]
    )
    assert iou["fused semantic cloud (camera FoV)"][PERSON] > 0.9
    # Painting the whole box puts person labels on the wall around the person.
    assert report.person_false_positives["fused"] == 0
    assert report.person_false_positives["no_clustering"] > 30
    table = report.table(TAX)
    assert "| fused semantic cloud (camera FoV) |" in table and "Pers." in table


# ------------------------------------------------------------------ a tiny image sequence
def image_sequence(frames: int = 8) -> list[ImageSample]:
    """A static wall (building left, vegetation right) at 10 m behind a person walking
    right at 8 px per frame, 3 m away. The CNN is right at 0.55 on the wall but 30 % of its
    wall pixels flip each frame; it sees the person at 0.9."""
    rng = np.random.default_rng(1)
    h, w = CAM.height, CAM.width
    out = []
    for i in range(frames):
        truth = np.full((h, w), BUILDING, np.uint8)
        truth[:, w // 2 :] = VEGETATION
        depth = np.full((h, w), 10.0, np.float32)
        cols = slice(20 + 8 * i, 40 + 8 * i)
        truth[40:100, cols] = PERSON
        depth[40:100, cols] = 3.0
        flip = rng.random((h, w)) < 0.3
        other = np.where(truth == BUILDING, VEGETATION, BUILDING)
        shown = np.where(flip & (truth != PERSON), other, truth)
        runner_up = np.where(shown == BUILDING, VEGETATION, BUILDING)
        scores = np.full((h, w, C), 0.0, np.float32)
        rows, cols_ = np.indices((h, w))
        strength = np.where(truth == PERSON, 0.9, 0.55).astype(np.float32)
        scores[rows, cols_, shown] = strength
        scores[rows, cols_, runner_up] += 1.0 - strength
        obs = ImageObservation(T0 + 33 * i * MS, scores, depth, np.eye(4))
        out.append(ImageSample(obs, truth))
    return out


def test_image_measurement_smoothing_reduces_static_flicker() -> None:
    report = measure_image_fusion(image_sequence(), ImageFusionConfig(), TAX, CAM)
    flicker = report.static_flicker
    assert report.frames == 8 and report.compared_pixels > 7 * 10_000
    assert flicker["image segmentation (CNN)"] == pytest.approx(0.42, abs=0.03)  # 2 * 0.3 * 0.7
    assert flicker["fused, no smoothing"] == flicker["image segmentation (CNN)"]
    assert flicker["fused with smoothing"] < 0.5 * flicker["fused, no smoothing"]
    # ... without lagging behind the moving person.
    smooth, raw = report.iou["fused with smoothing"], report.iou["fused, no smoothing"]
    assert smooth[PERSON] >= raw[PERSON] - 1e-9 and smooth[PERSON] > 0.99
    assert smooth[BUILDING] > raw[BUILDING]
    assert "| fused with smoothing |" in report.table(TAX)


def test_behind_persons_counts_only_points_hidden_behind_a_person() -> None:
    xyz = np.array(
        [
            [10.0, 0.0, 0.0],  # person
            [13.0, 0.7, 0.0],  # 3 m behind, 3.1 deg off: behind
            [10.2, 0.0, 0.0],  # 0.2 m behind: within the margin, not behind
            [13.0, 1.5, 0.0],  # 6.6 deg off: beside
            [8.0, 0.0, 0.0],  # in front of the person
        ]
    )
    persons = np.array([True, False, False, False, False])
    wrong = ~persons
    assert behind_persons(xyz, wrong, persons) == 1
    assert behind_persons(xyz, wrong, np.zeros(5, bool)) == 0


def test_cloud_measurement_counts_false_positives_behind_persons() -> None:
    fuser, samples = cloud_flight()
    report = measure_cloud_fusion(samples, fuser)
    behind = report.person_false_positives_behind
    assert set(behind) == {"fused", "no_clustering", "no_occlusion"}
    for key, count in behind.items():
        assert 0 <= count <= report.person_false_positives[key]
    # The wall right behind the person is what an unclustered box paints.
    assert behind["no_clustering"] > 30 and behind["fused"] == 0
