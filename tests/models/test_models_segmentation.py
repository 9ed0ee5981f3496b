"""Image segmentation end to end: soft-max, label mapping, letterbox undone, label maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, conv1x1_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import DecoderError, load_segmentation_model
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
ROAD, VEGETATION, SKY = (TAX.id_of(n) for n in ("road", "vegetation", "sky"))


def _red_blue(width: int = 32, height: int = 16) -> ImageFrame:
    pixels = np.zeros((height, width, 3), np.uint8)
    pixels[:, : width // 2, 0] = 255  # left half red
    pixels[:, width // 2 :, 2] = 255  # right half blue
    return ImageFrame(3, "cam", pixels, "rgb8", "rgb8")


def test_logits_at_half_resolution_come_back_at_image_resolution(tmp_path: Path) -> None:
    # logit_k = 4 * channel_k: a red pixel has logits (4, 0, 0), a blue one (0, 0, 4)
    conv1x1_graph(
        tmp_path / "model.onnx",
        4 * np.eye(3, dtype=np.float32),
        np.zeros(3, np.float32),
        16,
        16,
        pool=2,
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 16, height: 16, resize: letterbox, pad_value: 0}
        label_map: {0: road, 1: vegetation, 2: sky}
        """,
    )
    model = load_segmentation_model(tmp_path / "manifest.yaml")
    scores = model.predict(_red_blue())
    assert scores.shape == (16, 32, TAX.num_classes) and scores.dtype == np.float32
    np.testing.assert_allclose(scores.sum(axis=-1), 1.0, rtol=1e-5)
    p = np.exp(4.0) / (np.exp(4.0) + 2.0)
    # every row, the letterbox padding (uniform logits) above and below does not bleed in
    np.testing.assert_allclose(scores[:, :12, ROAD], p, rtol=1e-5)
    np.testing.assert_allclose(scores[:, 20:, SKY], p, rtol=1e-5)
    np.testing.assert_allclose(scores[:, :12, VEGETATION], 1 / (np.exp(4.0) + 2.0), rtol=1e-5)
    assert np.all(
        scores[..., [c for c in range(TAX.num_classes) if c not in (ROAD, VEGETATION, SKY)]] == 0
    )


def test_label_map_output_is_mapped_and_upsampled_nearest(tmp_path: Path) -> None:
    labels = np.array([[[0, 0, 1, 1], [0, 0, 1, 1], [2, 2, 2, 2], [2, 2, 2, 2]]], np.int64)
    constant_graph(tmp_path / "model.onnx", {"labels": labels}, input_shape=(1, 3, 8, 8))
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 8, height: 8}
        decoder: {name: segmentation_labels, params: {confidence: 0.9}}
        label_map: {0: road, 1: sky, 2: unlabeled}
        """,
    )
    scores = load_segmentation_model(tmp_path / "model.onnx").predict(_red_blue(16, 16))
    assert scores.shape == (16, 16, TAX.num_classes)
    np.testing.assert_allclose(scores[:8, :8, ROAD], 0.9)
    np.testing.assert_allclose(scores[:8, 8:, SKY], 0.9)
    np.testing.assert_allclose(scores[8:], 1 / TAX.num_classes)  # unlabeled -> uniform


def test_probabilities_decoder_with_nhwc_output(tmp_path: Path) -> None:
    probs = np.zeros((1, 2, 2, 2), np.float32)
    probs[..., 0], probs[..., 1] = 0.3, 0.9  # not normalized: renormalized to 0.25 / 0.75
    constant_graph(tmp_path / "model.onnx", {"probs": probs}, input_shape=(1, 3, 4, 4))
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 4, height: 4}
        decoder: {name: segmentation_probabilities, params: {layout: nhwc}}
        label_map: {0: road, 1: sky}
        """,
    )
    scores = load_segmentation_model(tmp_path / "model.onnx").predict(_red_blue(4, 4))
    np.testing.assert_allclose(scores[..., ROAD], 0.25, rtol=1e-6)
    np.testing.assert_allclose(scores[..., SKY], 0.75, rtol=1e-6)


def test_segmentation_decoder_errors(tmp_path: Path) -> None:
    constant_graph(
        tmp_path / "model.onnx",
        {"probs": np.zeros((1, 2, 2, 2, 2), np.float32)},
        input_shape=(1, 3, 4, 4),
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        "role: image_segmentation\ninput: {width: 4, height: 4}\nlabel_map: {0: road}\n",
    )
    model = load_segmentation_model(tmp_path / "model.onnx")
    with pytest.raises(
        DecoderError, match=r"the score output has shape \(2, 2, 2, 2\); expected 3 axes"
    ):
        model.predict(_red_blue(4, 4))
    constant_graph(
        tmp_path / "model.onnx",
        {"probs": np.zeros((1, 2, 2, 2), np.float32)},
        input_shape=(1, 3, 4, 4),
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        "role: image_segmentation\ninput: {width: 4, height: 4}\nlabel_map: coco_contiguous\n"
        "decoder: {name: segmentation_logits, params: {layout: chw}}\n",
    )
    with pytest.raises(DecoderError, match="layout is 'chw'; use nchw or nhwc"):
        load_segmentation_model(tmp_path / "model.onnx").predict(_red_blue(4, 4))


def test_softmax_keeps_every_probability_a_normal_float() -> None:
    """Logits far below a pixel's largest give no subnormal probabilities (each slower
    10-100x in every later operation): they stop at e^LOGIT_FLOOR; the others are exact."""
    from semfuse_cli.models._segmentation_decoders import LOGIT_FLOOR, segmentation_logits
    from semfuse_cli.models.decoding import DecodeContext

    logits = np.array([[0.0, 5.0], [-2.0, -95.0], [-300.0, -100.0]], np.float32)[:, :, None]
    context = DecodeContext("image_segmentation", 1, 2, 3, {}, 0.0, 0.5, 10, False, Path("m"))
    probs = segmentation_logits({"out": logits[None]}, context).probabilities[:, :, 0]
    floor = np.exp(LOGIT_FLOOR)
    first = np.array([1.0, np.exp(-2.0), floor]) / (1.0 + np.exp(-2.0) + floor)
    second = np.array([1.0, floor, floor]) / (1.0 + 2 * floor)
    np.testing.assert_allclose(probs[:, 0], first, rtol=1e-6)
    np.testing.assert_allclose(probs[:, 1], second, rtol=1e-6)
    assert probs.min() >= np.finfo(np.float32).tiny * 1e10  # far above the subnormals
    assert probs.argmax(axis=0).tolist() == [0, 0]


def test_softmax_of_a_single_pixel_with_four_classes() -> None:
    """A (4, 1) class-by-pixel array beside the floor would be a Scalar to OpenCV's
    bindings (nothing clamped): numpy takes it."""
    from semfuse_cli.models._segmentation_decoders import LOGIT_FLOOR, segmentation_logits
    from semfuse_cli.models.decoding import DecodeContext

    logits = np.array([0.0, -1.0, -200.0, -300.0], np.float32)[:, None, None]
    context = DecodeContext("image_segmentation", 1, 1, 4, {}, 0.0, 0.5, 10, False, Path("m"))
    probs = segmentation_logits({"out": logits[None]}, context).probabilities.reshape(4)
    floor = np.exp(LOGIT_FLOOR)
    total = 1.0 + np.exp(-1.0) + 2 * floor
    np.testing.assert_allclose(
        probs, np.array([1.0, np.exp(-1.0), floor, floor]) / total, rtol=1e-6
    )
