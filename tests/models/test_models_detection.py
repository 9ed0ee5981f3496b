"""Detectors end to end with tiny ONNX graphs: YOLOv8/v5 raw layouts with NMS, TF-SSD and
torchvision post-NMS layouts, thresholds, label maps and the letterbox/resize inverse."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import DecoderError, DetectionModel, load_detection_model, load_model
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
PERSON, CAR, TRUCK, BICYCLE = (TAX.id_of(n) for n in ("person", "car", "truck", "bicycle"))
OTHER = TAX.id_of("other_object")

# Five YOLO candidates on a 64 x 64 input: (cx, cy, w, h, coco_contiguous class, score)
CANDIDATES = [
    (20.0, 30.0, 10.0, 10.0, 0, 0.9),  # person
    (21.0, 30.0, 10.0, 10.0, 0, 0.8),  # person, IoU 90/110 = 0.82 with the first: suppressed
    (21.0, 30.0, 10.0, 10.0, 2, 0.7),  # car on the same spot: another class, kept
    (40.0, 40.0, 8.0, 8.0, 7, 0.3),  # truck below the 0.5 threshold
    (50.0, 20.0, 6.0, 4.0, 14, 0.6),  # bird -> other_object
]


def _yolov8_raw(num_classes: int = 80) -> np.ndarray:
    raw = np.zeros((1, 4 + num_classes, len(CANDIDATES)), np.float32)
    for i, (cx, cy, w, h, cls, score) in enumerate(CANDIDATES):
        raw[0, :4, i] = (cx, cy, w, h)
        raw[0, 4 + cls, i] = score
        raw[0, 4 + (cls + 1) % num_classes, i] = score / 2  # a runner-up class
    return raw


def _frame(width: int = 128, height: int = 64, channels: int = 3) -> ImageFrame:
    shape = (height, width, 3) if channels == 3 else (height, width)
    encoding = "rgb8" if channels == 3 else "mono8"
    return ImageFrame(42, "camera", np.full(shape, 100, np.uint8), encoding, encoding)


def _yolo_model(tmp_path: Path, decoder: str, raw: np.ndarray, extra: str = "") -> DetectionModel:
    constant_graph(tmp_path / "model.onnx", {"output0": raw}, input_shape=(1, 3, 64, 64))
    write_manifest(
        tmp_path / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: 64, height: 64, resize: letterbox, pad_value: 114}}
        decoder: {decoder}
        label_map: coco_contiguous
        postprocess:
          score_threshold: 0.5
          nms_iou_threshold: 0.45
        {extra}
        """,
    )
    return load_detection_model(tmp_path / "model.onnx")


# 128 x 64 image letterboxed into 64 x 64: scale 0.5, 16 rows of padding on top, so an
# input box (x0, y0, x1, y1) is (2 x0, 2 (y0 - 16), 2 x1, 2 (y1 - 16)) in the image.
EXPECTED_BOXES = [[30, 18, 50, 38], [32, 18, 52, 38], [94, 4, 106, 12]]


def test_yolov8_layout_nms_thresholds_mapping_and_letterbox(tmp_path: Path) -> None:
    model = _yolo_model(tmp_path, "yolov8", _yolov8_raw())
    dets = model.predict(_frame())
    assert (dets.stamp_ns, dets.frame_id) == (42, "camera")
    np.testing.assert_allclose(dets.boxes, EXPECTED_BOXES)
    assert dets.class_ids.tolist() == [PERSON, CAR, OTHER]
    np.testing.assert_allclose(dets.scores, [0.9, 0.7, 0.6])
    assert dets.boxes.dtype == np.float32 and dets.class_ids.dtype == np.int32


def test_yolov8_transposed_layout_and_per_class_threshold(tmp_path: Path) -> None:
    raw = np.ascontiguousarray(np.transpose(_yolov8_raw(), (0, 2, 1)))  # (1, N, 84)
    extra = "  class_score_thresholds: {truck: 0.25}"
    dets = _yolo_model(tmp_path, "yolov8", raw, extra).predict(_frame())
    # the truck passes its own, lower threshold
    assert dets.class_ids.tolist() == [PERSON, CAR, OTHER, TRUCK]
    np.testing.assert_allclose(dets.boxes[3], [72, 40, 88, 56])
    capped = _yolo_model(tmp_path, "yolov8", raw, "  max_detections: 2").predict(_frame())
    assert capped.class_ids.tolist() == [PERSON, CAR]


def test_yolov8_class_agnostic_nms(tmp_path: Path) -> None:
    model = _yolo_model(tmp_path, "yolov8", _yolov8_raw(), "  class_agnostic_nms: true")
    # the car overlaps the better person box and now goes too
    assert model.predict(_frame()).class_ids.tolist() == [PERSON, OTHER]


def test_yolov5_layout_multiplies_objectness(tmp_path: Path) -> None:
    raw = np.zeros((1, len(CANDIDATES), 85), np.float32)
    for i, (cx, cy, w, h, cls, score) in enumerate(CANDIDATES):
        raw[0, i, :5] = (cx, cy, w, h, 0.95)
        raw[0, i, 5 + cls] = score / 0.95
    model = _yolo_model(tmp_path, "yolov5", raw)
    dets = model.predict(_frame())
    # objectness * class score gives back the candidates' scores (class scores alone would
    # put the truck, 0.3 / 0.95 = 0.32, still below 0.5 but the others above 0.63)
    assert dets.class_ids.tolist() == [PERSON, CAR, OTHER]
    np.testing.assert_allclose(dets.scores, [0.9, 0.7, 0.6], rtol=1e-6)
    np.testing.assert_allclose(dets.boxes, EXPECTED_BOXES)


def test_yolo_with_no_candidate_above_threshold(tmp_path: Path) -> None:
    raw = _yolov8_raw() * np.float32(0.1)
    raw[0, :4] = _yolov8_raw()[0, :4]
    dets = _yolo_model(tmp_path, "yolov8", raw).predict(_frame())
    assert len(dets) == 0 and dets.boxes.shape == (0, 4)


def _ssd_outputs() -> dict[str, np.ndarray]:
    return {
        # y_min, x_min, y_max, x_max normalized; third row is padding past num_detections
        "detection_boxes": np.array(
            [[[0.1, 0.2, 0.5, 0.6], [0.0, 0.0, 1.0, 0.5], [0, 0, 1, 1]]], np.float32
        ),
        "detection_classes": np.array([[1.0, 3.0, 1.0]], np.float32),  # COCO ids: person, car
        "detection_scores": np.array([[0.8, 0.45, 0.99]], np.float32),
        "num_detections": np.array([2.0], np.float32),
    }


def test_ssd_tf_layout_with_uint8_nhwc_input(tmp_path: Path) -> None:
    constant_graph(
        tmp_path / "ssd.onnx",
        _ssd_outputs(),
        input_shape=(1, 300, 300, 3),
        input_name="input_tensor",
        input_dtype=np.uint8,
    )
    write_manifest(
        tmp_path / "ssd.yaml",
        """\
        role: detection
        input: {width: 300, height: 300, layout: nhwc, dtype: uint8}
        decoder: ssd_tf
        label_map: coco
        postprocess: {score_threshold: 0.4}
        """,
    )
    model = load_detection_model(tmp_path / "ssd.onnx")
    dets = model.predict(_frame(600, 300))
    # stretch 600 x 300 -> 300 x 300: x scales by 1/2, y by 1
    np.testing.assert_allclose(dets.boxes, [[120, 30, 360, 150], [0, 0, 300, 300]], rtol=1e-6)
    assert dets.class_ids.tolist() == [PERSON, CAR]
    np.testing.assert_allclose(dets.scores, [0.8, 0.45])


def test_torchvision_layout_drops_unmapped_classes(tmp_path: Path) -> None:
    outputs: dict[str, np.ndarray] = {
        "boxes": np.array(
            [[10, 20, 30, 40], [0, 0, 5, 5], [1, 1, 9, 9], [50, 50, 60, 60]], np.float32
        ),
        "labels": np.array(
            [2, 12, 1, 4], np.int64
        ),  # bicycle, unused COCO id 12, person, motorcycle
        "scores": np.array([0.9, 0.95, 0.7, 0.6], np.float32),
    }
    constant_graph(tmp_path / "model.onnx", outputs, input_shape=(1, 3, "h", "w"))
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: detection
        input: {width: 64, height: 64}
        decoder: torchvision
        label_map: coco
        """,
    )
    dets = load_detection_model(tmp_path / "manifest.yaml").predict(_frame(64, 64))
    assert dets.class_ids.tolist() == [BICYCLE, PERSON, BICYCLE]
    np.testing.assert_allclose(dets.boxes[0], [10, 20, 30, 40])


def test_thermal_detector_takes_16_bit_frames_through_agc(tmp_path: Path) -> None:
    raw = np.zeros((1, 7, 1), np.float32)
    raw[0, :, 0] = (16, 16, 8, 8, 0.9, 0.0, 0.0)  # one person box in a 1-channel 32 x 32 model
    constant_graph(tmp_path / "model.onnx", {"out": raw}, input_shape=(1, 1, 32, 32))
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: detection
        input: {width: 32, height: 32, channels: 1}
        decoder: yolov8
        label_map: detection3
        """,
    )
    model = load_detection_model(tmp_path / "model.onnx")
    thermal = np.random.default_rng(0).integers(20000, 22000, size=(64, 64)).astype(np.uint16)
    dets = model.predict(ImageFrame(1, "thermal", thermal, "mono16", "mono16"))
    np.testing.assert_allclose(dets.boxes, [[24, 24, 40, 40]])
    assert dets.class_ids.tolist() == [PERSON]


def test_detection_decoder_errors(tmp_path: Path) -> None:
    constant_graph(
        tmp_path / "model.onnx", {"out": np.zeros((1, 3), np.float32)}, input_shape=(1, 3, 64, 64)
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        "role: detection\ninput: {width: 64, height: 64}\n"
        "decoder: {name: yolov8, params: {output: boxes}}\nlabel_map: detection3\n",
    )
    model = load_model(tmp_path / "manifest.yaml")
    assert isinstance(model, DetectionModel)
    with pytest.raises(
        DecoderError,
        match=r"params.output names output 'boxes', but the model's outputs are out \(1, 3\)",
    ):
        model.predict(_frame())
    write_manifest(
        tmp_path / "manifest.yaml",
        "role: detection\ninput: {width: 64, height: 64}\ndecoder: yolov8\nlabel_map: detection3\n",
    )
    with pytest.raises(DecoderError, match=r"YOLO output has shape \(1, 3\)"):
        load_detection_model(tmp_path / "manifest.yaml").predict(_frame())
