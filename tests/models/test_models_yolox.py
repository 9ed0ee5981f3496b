"""The built-in ``yolox`` decoder: raw (grid) and already-decoded rows of hand-made tensors,
objectness times class score, NMS, a stride mismatch, and the real COCO YOLOX-nano export
(../shared/models, skipped where it is absent) on a synthetic image."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import BUNDLED_DIR, DecoderError, DetectionModel, load_detection_model
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
PERSON, CAR, BICYCLE = (TAX.id_of(n) for n in ("person", "car", "bicycle"))
YOLOX_NANO = Path(__file__).resolve().parents[2].parent / "shared" / "models" / "yolox_nano.onnx"

# A 64 x 32 input at strides 8, 16, 32: 8 x 4 + 4 x 2 + 2 x 1 = 42 cells, row-major per level.
W, H, N = 64, 32, 42


def _cell(stride: int, gx: int, gy: int) -> int:
    offsets = {8: 0, 16: 32, 32: 40}
    return offsets[stride] + gy * (W // stride) + gx


def _raw_rows() -> np.ndarray:
    rows = np.zeros((1, N, 8), np.float32)  # x, y, w, h, obj, person, car, bicycle
    rows[0, :, 2:4] = -5.0  # tiny boxes everywhere, scores 0
    # stride 8, cell (3, 1): centre ((0.5 + 3) * 8, (0.25 + 1) * 8) = (28, 10), 16 x 8 px
    rows[0, _cell(8, 3, 1)] = (0.5, 0.25, np.log(2.0), 0.0, 0.9, 1.0, 0.1, 0.0)
    # stride 16, cell (1, 0): centre (24, 8), 16 x 16 px; car 0.8 * 0.75 = 0.6
    rows[0, _cell(16, 1, 0)] = (0.5, 0.5, 0.0, 0.0, 0.8, 0.0, 0.75, 0.0)
    # stride 32, cell (1, 0): centre (48, 16), 32 x 32 px; bicycle 0.5 * 0.8 = 0.4 < 0.5
    rows[0, _cell(32, 1, 0)] = (0.5, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.8)
    return rows


def _model(tmp_path: Path, rows: np.ndarray, params: str) -> DetectionModel:
    constant_graph(tmp_path / "model.onnx", {"output": rows}, input_shape=(1, 1, H, W))
    write_manifest(
        tmp_path / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: {W}, height: {H}, channels: 1, pixel_scale: 1.0}}
        decoder: {{name: yolox, params: {params}}}
        label_map: detection3
        postprocess: {{score_threshold: 0.5, nms_iou_threshold: 0.45}}
        """,
    )
    return load_detection_model(tmp_path / "manifest.yaml")


def _frame() -> ImageFrame:
    return ImageFrame(7, "thermal", np.full((H, W), 90, np.uint8), "mono8", "mono8")


def test_yolox_raw_rows_are_grid_decoded(tmp_path: Path) -> None:
    dets = _model(tmp_path, _raw_rows(), "{}").predict(_frame())
    np.testing.assert_allclose(dets.boxes, [[20, 6, 36, 14], [16, 0, 32, 16]], atol=1e-5)
    assert dets.class_ids.tolist() == [PERSON, CAR]
    np.testing.assert_allclose(dets.scores, [0.9, 0.6], rtol=1e-6)


def test_yolox_nms_suppresses_a_second_box_of_the_same_class(tmp_path: Path) -> None:
    rows = _raw_rows()
    rows[0, _cell(8, 3, 2)] = (0.5, -0.75, np.log(2.0), 0.0, 0.8, 1.0, 0.0, 0.0)  # same box
    rows[0, _cell(8, 4, 2)] = (0.5, -0.75, np.log(2.0), 0.0, 0.7, 0.0, 0.0, 1.0)  # bicycle
    dets = _model(tmp_path, rows, "{}").predict(_frame())
    assert dets.class_ids.tolist() == [PERSON, BICYCLE, CAR]
    np.testing.assert_allclose(dets.boxes[1], [28, 6, 44, 14], atol=1e-5)


def test_yolox_decoded_rows_pass_through(tmp_path: Path) -> None:
    rows = np.zeros((1, 3, 8), np.float32)  # any candidate count: no grid needed
    rows[0, 0] = (30.0, 12.0, 10.0, 6.0, 1.0, 0.0, 0.0, 0.95)
    dets = _model(tmp_path, rows, "{decoded: true}").predict(_frame())
    np.testing.assert_allclose(dets.boxes, [[25, 9, 35, 15]])
    assert dets.class_ids.tolist() == [BICYCLE]


def test_yolox_strides_that_do_not_fit_the_output(tmp_path: Path) -> None:
    model = _model(tmp_path, _raw_rows(), "{strides: [8, 16]}")
    with pytest.raises(DecoderError, match=r"42 candidates, but strides \[8, 16\]"):
        model.predict(_frame())


@pytest.mark.skipif(not YOLOX_NANO.exists(), reason="../shared/models/yolox_nano.onnx absent")
def test_coco_yolox_nano_loads_and_decodes(tmp_path: Path) -> None:
    write_manifest(
        tmp_path / "yolox.yaml",
        f"""\
        onnx: {YOLOX_NANO}
        role: detection
        input: {{width: 416, height: 416, color_order: bgr, pixel_scale: 1.0,
                resize: letterbox, pad_value: 114}}
        decoder: yolox
        label_map: coco_contiguous
        postprocess: {{score_threshold: 0.05}}
        """,
    )
    model = load_detection_model(tmp_path / "yolox.yaml")
    image = np.zeros((240, 320, 3), np.uint8)
    image[60:180, 120:200] = 230  # a bright block on black
    dets = model.predict(ImageFrame(0, "camera", image, "rgb8", "rgb8"))
    assert dets.boxes.shape == (len(dets), 4) and len(dets) <= 100
    assert np.all(dets.boxes[:, 2:] >= dets.boxes[:, :2])
    assert np.all((dets.scores >= 0.05) & (dets.scores <= 1.0))


REAL_THERMAL = BUNDLED_DIR / "real" / "thermal_detection"
HITUAV = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "hituav"
VAL_IMAGE = "0_80_50_0_06963.jpg"  # 21 cars and other vehicles


def test_bundled_real_thermal_detector_runs_on_16_bit_frames() -> None:
    model = load_detection_model(REAL_THERMAL / "manifest.yaml")
    assert (model.manifest.input.width, model.manifest.input.height) == (640, 512)
    raw = np.random.default_rng(0).integers(20000, 22000, size=(512, 640)).astype(np.uint16)
    dets = model.predict(ImageFrame(0, "thermal", raw, "mono16", "mono16"))
    assert set(dets.class_ids.tolist()) <= {PERSON, CAR, BICYCLE}


@pytest.mark.skipif(
    not (REAL_THERMAL.exists() and (HITUAV / "val" / VAL_IMAGE).exists()),
    reason="no bundled real thermal detector or ../shared/real/hituav",
)
def test_bundled_real_thermal_detector_finds_hituav_cars() -> None:
    import json

    import cv2

    data = json.loads((HITUAV / "annotations" / "val.json").read_text(encoding="utf-8"))
    image_id = next(im["id"] for im in data["images"] if im["filename"] == VAL_IMAGE)
    gt = np.array(
        [
            [x, y, x + w, y + h]
            for a in data["annotation"]  # HIT-UAV's key; Car 1 and OtherVehicle 3 are cars
            if a["image_id"] == image_id and a["category_id"] in (1, 3)
            for x, y, w, h in [a["bbox"]]
        ],
        np.float32,
    )
    image = np.asarray(cv2.imread(str(HITUAV / "val" / VAL_IMAGE), cv2.IMREAD_GRAYSCALE))
    dets = load_detection_model(REAL_THERMAL / "manifest.yaml").predict(
        ImageFrame(0, "thermal", image, "mono8", "mono8")
    )
    cars = dets.boxes[dets.class_ids == CAR]
    lt = np.maximum(gt[:, None, :2], cars[None, :, :2])
    rb = np.minimum(gt[:, None, 2:], cars[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_gt = np.prod(gt[:, 2:] - gt[:, :2], axis=1)
    area_cars = np.prod(cars[:, 2:] - cars[:, :2], axis=1)
    iou = inter / (area_gt[:, None] + area_cars[None] - inter)
    found = (iou.max(axis=1) >= 0.5).mean() if len(cars) else 0.0
    assert len(gt) == 21 and found >= 0.5
