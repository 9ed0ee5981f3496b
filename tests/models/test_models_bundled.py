"""The four bundled models of the sim set: load through their manifests, run on the held-out
sample flight (seed 7, never trained on) and reach real accuracy on its ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.frames import Detections, ImageFrame, LidarScan
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.logs.records import LogMessage
from semfuse_cli.models import (
    BUNDLED_DIR,
    DetectionModel,
    LidarSegmentationModel,
    SegmentationModel,
    check_model,
    list_models,
    load_model,
)

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "urban_flight.mcap"
SIM_DIR = BUNDLED_DIR / "sim"
NAMES = ("rgb_segmentation", "rgb_detection", "thermal_detection", "lidar_segmentation")
C = 15
PERSON, BICYCLE, CAR, TRUCK = 9, 10, 11, 12

# Thresholds somewhat below what the bundled models measured on the sample (see the cards).
MIN_RGB_MIOU = 0.35
MIN_ADAPTATION_GAIN = 0.03
MIN_LIDAR_ADAPTED_MIOU = 0.06
MIN_RGB_CAR_RECALL = 0.5
MIN_RGB_PERSON_RECALL = 0.28
MIN_THERMAL_CAR_RECALL = 0.45
MIN_THERMAL_PERSON_RECALL = 0.65


def _image(msg: LogMessage) -> ImageFrame:
    frame = decode_message(msg)
    assert isinstance(frame, ImageFrame)
    return frame


class Sample:
    """Frames and ground truth of the sample flight, paired by stamp."""

    def __init__(self) -> None:
        rgb: dict[int, ImageFrame] = {}
        rgb_labels: dict[int, NDArray[np.uint8]] = {}
        thermal: dict[int, ImageFrame] = {}
        boxes: dict[str, dict[int, NDArray[np.float64]]] = {"camera": {}, "thermal": {}}
        scans: dict[int, LidarScan] = {}
        scan_labels: dict[int, NDArray[np.uint8]] = {}
        with open_log(SAMPLE) as log:
            for msg in log.messages():
                topic = msg.topic
                if topic in ("/ground_truth/camera/boxes", "/ground_truth/thermal/boxes"):
                    d = json.loads(msg.data.data)
                    rows = np.c_[np.asarray(d["boxes"]).reshape(-1, 4), d["class_ids"]]
                    boxes[topic.split("/")[2]][int(d["stamp_ns"])] = rows
                    continue
                if not hasattr(msg.data, "header"):
                    continue
                stamp = msg.data.header.stamp.sec * 10**9 + msg.data.header.stamp.nanosec
                if topic == "/camera/color/image_raw/compressed":
                    rgb[stamp] = _image(msg)
                elif topic == "/ground_truth/camera/labels":
                    rgb_labels[stamp] = np.asarray(_image(msg).pixels, dtype=np.uint8)
                elif topic == "/thermal/image_raw":
                    thermal[stamp] = _image(msg)
                elif topic == "/ouster/points":
                    scan = decode_message(msg)
                    assert isinstance(scan, LidarScan)
                    scans[stamp] = scan
                elif topic == "/ground_truth/lidar/labels":
                    raw = np.frombuffer(bytes(msg.data.data), np.uint8)
                    scan_labels[stamp] = raw.reshape(-1, msg.data.point_step)[:, 0]
        keys = sorted(set(rgb) & set(rgb_labels) & set(boxes["camera"]))
        self.rgb = [rgb[k] for k in keys]
        self.rgb_labels = [rgb_labels[k] for k in keys]
        self.rgb_boxes = [boxes["camera"][k] for k in keys]
        keys = sorted(set(thermal) & set(boxes["thermal"]))
        self.thermal = [thermal[k] for k in keys]
        self.thermal_boxes = [boxes["thermal"][k] for k in keys]
        keys = sorted(set(scans) & set(scan_labels))
        self.scans = [scans[k] for k in keys]
        self.scan_labels = [scan_labels[k] for k in keys]


@pytest.fixture(scope="module")
def sample() -> Sample:
    return Sample()


@pytest.fixture(scope="module")
def models() -> dict[str, SegmentationModel | DetectionModel | LidarSegmentationModel]:
    return {name: load_model(SIM_DIR / name / "manifest.yaml") for name in NAMES}


def _miou(pred: NDArray[np.int64], true: NDArray[np.uint8]) -> float:
    keep = true < C
    cm = np.bincount(true[keep].astype(np.int64) * C + pred[keep], minlength=C * C)
    cm = cm.reshape(C, C)
    tp, gt = np.diag(cm), cm.sum(1)
    union = gt + cm.sum(0) - tp
    return float(np.mean(tp[gt > 0] / union[gt > 0]))


def _iou(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:4], b[None, :, 2:4])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:4] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:4] - b[:, :2], axis=1)
    out: NDArray[np.float64] = inter / (area_a[:, None] + area_b[None] - inter)
    return out


def _recall(
    dets: list[Detections],
    truths: list[NDArray[np.float64]],
    gt_ids: set[int],
    det_id: int,
    min_side: float,
) -> tuple[float, int]:
    """Share of ground-truth boxes (class in ``gt_ids``, both sides >= ``min_side``) that a
    detection of ``det_id`` overlaps with IoU >= 0.5."""
    hit = total = 0
    for d, t in zip(dets, truths, strict=True):
        gt = t[np.isin(t[:, 4], list(gt_ids))]
        gt = gt[np.minimum(gt[:, 2] - gt[:, 0], gt[:, 3] - gt[:, 1]) >= min_side]
        total += len(gt)
        boxes = d.boxes[d.class_ids == det_id].astype(np.float64)
        if len(gt) and len(boxes):
            hit += int((_iou(gt, boxes).max(1) >= 0.5).sum())
    return hit / max(total, 1), total


def test_bundled_models_are_listed_without_problems() -> None:
    rows = {r.name: r for r in list_models(bundled_dir=BUNDLED_DIR) if r.model_set == "sim"}
    assert sorted(rows) == sorted(NAMES)
    assert all(r.problem is None for r in rows.values())
    for name in NAMES:
        folder = SIM_DIR / name
        assert (folder / "MODEL_CARD.md").is_file()
        assert (folder / "model.onnx").stat().st_size <= 5_000_000


def test_check_model_runs_the_lidar_model() -> None:
    report = check_model(SIM_DIR / "lidar_segmentation" / "model.onnx", runs=1, warmup=0)
    assert report.name == "lidar_segmentation"
    assert report.end_to_end.median_ms > 0


def test_rgb_segmentation_on_the_sample(sample: Sample, models: dict[str, object]) -> None:
    model = models["rgb_segmentation"]
    assert isinstance(model, SegmentationModel)
    frames = sample.rgb[::6]
    labels = sample.rgb_labels[::6]
    scores = [model.predict(f) for f in frames]
    assert scores[0].shape == (240, 424, C) and scores[0].dtype == np.float32
    np.testing.assert_allclose(scores[0].sum(-1), 1.0, atol=1e-4)
    pred = np.stack([s.argmax(-1) for s in scores])
    miou = _miou(pred, np.stack(labels))
    assert miou > MIN_RGB_MIOU, miou


def test_lidar_segmentation_adaptation_helps_on_the_sample(
    sample: Sample, models: dict[str, object]
) -> None:
    model = models["lidar_segmentation"]
    assert isinstance(model, LidarSegmentationModel)
    assert model.spec.adapt_normalization
    adapted = model.adapted(model.statistics(sample.scans))
    raw_pred, ad_pred, true = [], [], []
    for scan, labels in zip(sample.scans[::2], sample.scan_labels[::2], strict=True):
        scores = model.predict(scan)
        assert scores.shape == (scan.num_points, C) and scores.dtype == np.float32
        np.testing.assert_allclose(scores.sum(-1), 1.0, atol=1e-4)
        raw_pred.append(scores.argmax(-1)[scan.valid])
        ad_pred.append(adapted.predict(scan).argmax(-1)[scan.valid])
        true.append(labels[scan.valid])
    raw = _miou(np.concatenate(raw_pred), np.concatenate(true))
    ad = _miou(np.concatenate(ad_pred), np.concatenate(true))
    assert ad > raw + MIN_ADAPTATION_GAIN, (raw, ad)
    assert ad > MIN_LIDAR_ADAPTED_MIOU, ad


def test_lidar_labels_from_the_logits_equal_the_probabilities_argmax(
    sample: Sample, models: dict[str, object]
) -> None:
    """The bundled LiDAR model's classes are the fused ones: its raw labels come from the
    logits, with the labels of the soft-max probabilities."""
    from semfuse_cli.fusion._scores import plane_labels

    model = models["lidar_segmentation"]
    assert isinstance(model, LidarSegmentationModel)
    for scan in sample.scans[:3]:
        image = model.range_image(scan)
        ranking = model.predict_range_image_ranking(image)
        planes = model.predict_range_image_planes(image)
        assert ranking.shape == planes.shape == (C, image.height * image.width)
        assert not np.allclose(ranking.sum(axis=0), 1.0)  # logits, not probabilities
        np.testing.assert_array_equal(plane_labels(ranking), plane_labels(planes))


def test_rgb_detection_finds_persons_and_cars(sample: Sample, models: dict[str, object]) -> None:
    model = models["rgb_detection"]
    assert isinstance(model, DetectionModel)
    dets = [model.predict(f) for f in sample.rgb[::3]]
    d = dets[0]
    assert d.boxes.dtype == np.float32 and d.boxes.shape[1] == 4
    assert set(d.class_ids.tolist()) <= {PERSON, CAR, BICYCLE}
    assert np.all((d.scores >= 0.35) & (d.scores <= 1))
    truths = sample.rgb_boxes[::3]
    car, n_car = _recall(dets, truths, {CAR, TRUCK}, CAR, 12)
    person, n_person = _recall(dets, truths, {PERSON}, PERSON, 6)
    assert n_car > 20 and n_person > 20
    assert car > MIN_RGB_CAR_RECALL, car
    assert person > MIN_RGB_PERSON_RECALL, person


def test_thermal_detection_finds_persons_and_cars(
    sample: Sample, models: dict[str, object]
) -> None:
    model = models["thermal_detection"]
    assert isinstance(model, DetectionModel)
    assert sample.thermal[0].encoding == "mono16"  # raw counts: the manifest's AGC runs
    dets = [model.predict(f) for f in sample.thermal]
    truths = sample.thermal_boxes
    car, n_car = _recall(dets, truths, {CAR, TRUCK}, CAR, 12)
    person, n_person = _recall(dets, truths, {PERSON}, PERSON, 8)
    assert n_car > 5 and n_person > 20
    assert car > MIN_THERMAL_CAR_RECALL, car
    assert person > MIN_THERMAL_PERSON_RECALL, person
