"""The built-in ``nanodet`` decoder: hand-made GFL distributions decode to known boxes, the
levels are found by their shapes or by name, and the real NanoDet-m COCO export
(../shared/models, skipped where it is absent) finds the cars of the Cityscapes image."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import DecoderError, DetectionModel, load_detection_model
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
PERSON, CAR = TAX.id_of("person"), TAX.id_of("car")
SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "models"
W, H, BINS = 64, 32, 8  # levels at 8, 16, 32: 8 x 4, 4 x 2, 2 x 1 cells


def _sides(distances: tuple[float, float, float, float]) -> np.ndarray:
    """Bin logits whose expectation is each distance (in strides): all mass on the two bins
    around it, split linearly (log of the weights)."""
    logits = np.full((4, BINS), -50.0, np.float32)
    for side, d in enumerate(distances):
        lo = int(np.floor(d))
        frac = d - lo
        logits[side, lo] = np.log(max(1.0 - frac, 1e-9))
        if frac > 0:
            logits[side, lo + 1] = np.log(frac)
    return logits.reshape(-1)


def _outputs() -> dict[str, np.ndarray]:
    scores = [np.zeros((1, n, 3), np.float32) for n in (32, 8, 2)]
    boxes = [np.zeros((1, n, 4 * BINS), np.float32) for n in (32, 8, 2)]
    # stride 8, cell (2, 1): prior (20, 12); sides 1, 0.5, 2, 1.5 strides -> [12, 8, 36, 24]
    scores[0][0, 1 * 8 + 2, 0] = 0.9
    boxes[0][0, 1 * 8 + 2] = _sides((1.0, 0.5, 2.0, 1.5))
    # stride 16, cell (1, 1): prior (24, 24); 0.5 stride each side -> [16, 16, 32, 32], car
    scores[1][0, 1 * 4 + 1, 1] = 0.7
    boxes[1][0, 1 * 4 + 1] = _sides((0.5, 0.5, 0.5, 0.5))
    names = ("cls8", "cls16", "cls32", "box8", "box16", "box32")
    return dict(zip(names, [*scores, *boxes], strict=True))


def _model(tmp_path: Path, outputs: dict[str, np.ndarray], params: str = "{}") -> DetectionModel:
    constant_graph(tmp_path / "model.onnx", outputs, input_shape=(1, 3, H, W))
    write_manifest(
        tmp_path / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: {W}, height: {H}}}
        decoder: {{name: nanodet, params: {params}}}
        label_map: detection3
        postprocess: {{score_threshold: 0.5}}
        """,
    )
    return load_detection_model(tmp_path / "manifest.yaml")


def _frame() -> ImageFrame:
    return ImageFrame(0, "camera", np.zeros((H, W, 3), np.uint8), "rgb8", "rgb8")


def test_distributions_decode_to_the_box_sides(tmp_path: Path) -> None:
    dets = _model(tmp_path, _outputs()).predict(_frame())
    assert dets.class_ids.tolist() == [PERSON, CAR]
    np.testing.assert_allclose(dets.boxes, [[12, 8, 36, 24], [16, 16, 32, 32]], atol=1e-3)
    np.testing.assert_allclose(dets.scores, [0.9, 0.7], rtol=1e-6)


def test_levels_named_in_the_params_and_the_nanodet_plus_priors(tmp_path: Path) -> None:
    outputs = _outputs()
    params = "{scores: [cls8, cls16, cls32], boxes: [box8, box16, box32], center_offset: 0.0}"
    dets = _model(tmp_path, outputs, params).predict(_frame())
    # priors at the cell corner: half a stride up and left of NanoDet-m's
    np.testing.assert_allclose(dets.boxes[0], [8, 4, 32, 20], atol=1e-3)


def test_levels_that_do_not_fit_are_named(tmp_path: Path) -> None:
    outputs = _outputs()
    del outputs["box32"]
    with pytest.raises(DecoderError, match=r"one box output \(last axis 32\) per level"):
        _model(tmp_path, outputs).predict(_frame())
    with pytest.raises(DecoderError, match=r"decoder.params.scores names \['nope'\]"):
        _model(tmp_path / "b", _outputs(), "{scores: [nope], boxes: [box8]}").predict(_frame())


@pytest.mark.skipif(not (SHARED / "nanodet_m.onnx").is_file(), reason=f"{SHARED} is absent")
def test_nanodet_m_finds_the_cars_of_the_cityscapes_image(tmp_path: Path) -> None:
    (tmp_path / "model.onnx").symlink_to(SHARED / "nanodet_m.onnx")
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: detection
        input: {width: 416, height: 416, color_order: bgr, pixel_scale: 1.0,
                mean: [103.53, 116.28, 123.675], std: [57.375, 57.12, 58.395],
                resize: letterbox}
        decoder: nanodet
        label_map: coco_detection
        num_classes: 80
        postprocess: {score_threshold: 0.3, class_agnostic_nms: true}
        """,
    )
    model = load_detection_model(tmp_path / "manifest.yaml")
    pixels = np.asarray(cv2.imread(str(SHARED / "cityscapes_segmentation.bmp")))[..., ::-1]
    dets = model.predict(ImageFrame(0, "camera", np.ascontiguousarray(pixels), "rgb8", "rgb8"))
    # the red hatchback (x 134-398, y 82-182 by YOLOX-nano) and the silver car beside it
    assert len(dets.boxes) >= 2
    first = dets.boxes[np.argmin(dets.boxes[:, 0])]
    np.testing.assert_allclose(first, [134, 82, 398, 182], atol=15)
