"""SemanticKITTI scan 000000 against the annotated map built from it (../shared/real).

The map holds the majority SemanticKITTI id of the scan's points in each 0.25 m voxel, so
the per-point labels agree with it almost everywhere: IoU is high but not perfect. Every
expected count here is derived independently of the evaluation code: the map is read with
a fixed-layout ``np.frombuffer``, points are matched to voxels with ``np.unique`` over
integer voxel rows (no packed keys, no ``searchsorted``), and IoU is counted per class.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from evaluation_testdata import write_cloud
from numpy.typing import NDArray

from semfuse_cli.evaluation import EvaluationReport, evaluate_run
from semfuse_cli.taxonomy import load_taxonomy

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "semantickitti_000000"
MAP = REAL / "annotated_map_25cm.ply"

pytestmark = [pytest.mark.real, pytest.mark.slow]

TAX = load_taxonomy()
KITTI = TAX.label_map("semantickitti")
C = TAX.num_classes


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"real SemanticKITTI scan not available: {path} is missing")
    return path


@pytest.fixture(scope="module")
def scan() -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    points = np.fromfile(_need(REAL / "000000.bin"), dtype="<f4").reshape(-1, 4)[:, :3]
    semantic = (np.fromfile(_need(REAL / "000000.label"), dtype="<u4") & 0xFFFF).astype(np.int64)
    return points, semantic


def _map_label_of(points: NDArray[np.float32]) -> NDArray[np.int64]:
    """The SemanticKITTI id of each point's map voxel (-1: outside), by ``np.unique``."""
    raw = _need(MAP).read_bytes()
    body = raw[raw.index(b"end_header\n") + len(b"end_header\n") :]
    vertices = np.frombuffer(
        body, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<u2")]
    )
    map_xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1)
    cells = np.floor(np.vstack([map_xyz, points]).astype(np.float64) / 0.25).astype(np.int64)
    _, group = np.unique(cells, axis=0, return_inverse=True)
    group = group.reshape(-1)
    m = len(vertices)
    label_of_group = np.full(group.max() + 1, -1, np.int64)
    label_of_group[group[:m]] = vertices["label"]
    return label_of_group[group[m:]]


@pytest.fixture(scope="module")
def voxel_of_point(scan: tuple[NDArray[np.float32], NDArray[np.int64]]) -> NDArray[np.int64]:
    """The map voxel label of each unshifted scan point."""
    return _map_label_of(scan[0])


def _run(tmp_path: Path, xyz: NDArray[np.float32], fused: NDArray[np.uint8]) -> Path:
    run = tmp_path / "run"
    write_cloud(run / "clouds" / "000000.ply", xyz, {"label": fused})
    return run


def _expected(gt: NDArray[np.uint8], pred: NDArray[np.uint8]) -> NDArray[np.int64]:
    counted = gt < C
    cm = np.zeros((C, C + 1), np.int64)
    np.add.at(cm, (gt[counted], np.minimum(pred[counted], C)), 1)
    return cm


def _iou_by_class(gt: NDArray[np.uint8], pred: NDArray[np.uint8]) -> list[float]:
    counted = gt < C
    out = []
    for k in range(C):
        tp = np.sum((gt == k) & (pred == k))
        fp = np.sum(counted & (gt != k) & (pred == k))
        fn = np.sum((gt == k) & (pred != k))
        out.append(float(tp / (tp + fp + fn)) if tp + fp + fn else float("nan"))
    return out


def _scores(report: EvaluationReport) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    s = report.source("fused").all_points.scores
    return s.confusion, s.iou


def test_map_is_the_majority_vote_of_the_scan(
    scan: tuple[NDArray[np.float32], NDArray[np.int64]], voxel_of_point: NDArray[np.int64]
) -> None:
    # What labels.yaml promises, checked before relying on it: every point lies in a map
    # voxel, whose label is the majority of its points' ids (moving classes merged).
    meta = yaml.safe_load(_need(REAL / "labels.yaml").read_text())
    assert meta["voxel_size"] == 0.25 and meta["label_set"] == "semantickitti"
    assert (voxel_of_point >= 0).all()
    merged = scan[1].copy()
    for moving, static in meta["moving_to_static"].items():
        merged[merged == moving] = static
    cells = np.floor(scan[0].astype(np.float64) / 0.25).astype(np.int64)
    _, voxel = np.unique(cells, axis=0, return_inverse=True)
    voxel = voxel.reshape(-1)
    votes = np.zeros((voxel.max() + 1, 260), np.int64)
    np.add.at(votes, (voxel, merged), 1)
    majority = votes.argmax(axis=1)  # argmax takes the first maximum: ties to the smaller id
    np.testing.assert_array_equal(majority[voxel], voxel_of_point)


def test_scan_against_its_map_is_high_but_not_perfect(
    tmp_path: Path,
    scan: tuple[NDArray[np.float32], NDArray[np.int64]],
    voxel_of_point: NDArray[np.int64],
) -> None:
    xyz, semantic = scan
    pred = KITTI(semantic)  # moving classes reach their static fused class through the map
    gt = KITTI(voxel_of_point)
    report = evaluate_run(_run(tmp_path, xyz, pred), MAP)
    assert report.label_set == "semantickitti" and report.voxel_size == 0.25
    assert report.num_voxels == 34_436 and report.num_points == 123_389
    assert report.gt_voxels[TAX.id_of("car")] == 547
    counts = report.source("fused").all_points.scores.counts
    # Unlabeled voxels: majority id 0 (unlabeled) or 1 (outlier), both ignored.
    assert counts.total == 123_389 and counts.outside_map == 0
    assert counts.unlabeled_gt == int(np.sum(gt == 255)) == 4_482
    assert counts.evaluated == int(np.sum(gt < C)) == 118_907
    # Points of labelled voxels whose own label is unlabeled/outlier: false negatives.
    assert counts.unpredicted == int(np.sum((gt < C) & (pred == 255))) == 9
    confusion, iou = _scores(report)
    np.testing.assert_array_equal(confusion, _expected(gt, pred))
    np.testing.assert_allclose(iou, _iou_by_class(gt, pred), equal_nan=True)
    defined = ~np.isnan(iou)
    assert defined.sum() == 12  # sky, truck and water are absent from scan and map
    assert np.all(iou[defined] > 0.8) and np.all(iou[defined] < 1.0)
    s = report.source("fused").all_points.scores
    assert 0.9 < s.miou < 0.99
    assert s.miou == pytest.approx(np.nanmean(_iou_by_class(gt, pred)))
    assert confusion[TAX.id_of("road"), TAX.id_of("road")] == 20_651


def test_relabelling_cars_as_trucks(
    tmp_path: Path,
    scan: tuple[NDArray[np.float32], NDArray[np.int64]],
    voxel_of_point: NDArray[np.int64],
) -> None:
    xyz, semantic = scan
    car, truck = TAX.id_of("car"), TAX.id_of("truck")
    pred = KITTI(semantic)
    base = evaluate_run(_run(tmp_path / "a", xyz, pred), MAP)
    flipped = np.where(pred == car, truck, pred).astype(np.uint8)
    report = evaluate_run(_run(tmp_path / "b", xyz, flipped), MAP)
    before, iou_before = _scores(base)
    confusion, iou = _scores(report)
    # The car column moves into the truck column; nothing else changes.
    expected = before.copy()
    expected[:, truck] += expected[:, car]
    expected[:, car] = 0
    np.testing.assert_array_equal(confusion, expected)
    assert iou[car] == 0.0 and iou[truck] == 0.0  # truck: false positives only
    others = [k for k in range(C) if k not in (car, truck)]
    np.testing.assert_array_equal(iou[others], iou_before[others])
    assert (
        report.source("fused").all_points.scores.miou < base.source("fused").all_points.scores.miou
    )
    np.testing.assert_allclose(iou, _iou_by_class(KITTI(voxel_of_point), flipped), equal_nan=True)


def test_shifted_scan_loses_agreement(
    tmp_path: Path,
    scan: tuple[NDArray[np.float32], NDArray[np.int64]],
    voxel_of_point: NDArray[np.int64],
) -> None:
    xyz, semantic = scan
    pred = KITTI(semantic)
    shifted = xyz + np.array([0.25, 0.0, 0.0], dtype=np.float32)  # one voxel along x
    report = evaluate_run(_run(tmp_path, shifted, pred), MAP)
    voxel_label = _map_label_of(shifted)
    counts = report.source("fused").all_points.scores.counts
    assert counts.outside_map == int(np.sum(voxel_label < 0)) > 0
    gt = KITTI(voxel_label)  # -1 (outside) maps to unlabeled
    confusion, _ = _scores(report)
    np.testing.assert_array_equal(confusion, _expected(gt, pred))
    # A third of the points leave the map; the rest meet their neighbours' labels.
    assert 0.3 < counts.outside_map / counts.total < 0.4
    miou = report.source("fused").all_points.scores.miou
    assert miou == pytest.approx(np.nanmean(_iou_by_class(gt, pred)))
    unshifted = float(np.nanmean(_iou_by_class(KITTI(voxel_of_point), pred)))
    assert miou < unshifted - 0.03
