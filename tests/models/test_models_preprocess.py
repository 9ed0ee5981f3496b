"""Image pre-processing and its inverse: hand-computed letterbox geometry and tensor values."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import InferenceError
from semfuse_cli.models.manifest import ImageInputSpec
from semfuse_cli.models.preprocess import ImageGeometry, prepare_image

SPEC = ImageInputSpec(
    name=None, width=64, height=64, resize="letterbox", pad_value=114, interpolation="nearest"
)


def _frame(pixels: np.ndarray, encoding: str = "rgb8") -> ImageFrame:
    return ImageFrame(5, "cam", pixels, encoding, encoding)


def test_letterbox_geometry_and_box_inverse() -> None:
    # 100 x 50 into 64 x 64: s = min(0.64, 1.28) -> 64 x 32 content, 16 rows of padding above
    geometry = ImageGeometry.fit(100, 50, SPEC)
    assert (geometry.content_width, geometry.content_height) == (64, 32)
    assert (geometry.pad_left, geometry.pad_top) == (0, 16)
    boxes = np.array([[0, 16, 64, 48], [32, 0, 48, 20], [-5, 30, 70, 70]], np.float32)
    np.testing.assert_allclose(
        geometry.boxes_to_image(boxes),
        np.array([[0, 0, 100, 50], [50, 0, 75, 6.25], [0, 21.875, 100, 50]]),
    )


def test_letterbox_tensor_is_padded_with_pad_value_and_scaled() -> None:
    pixels = np.zeros((50, 100, 3), np.uint8)
    pixels[..., 0] = 255  # pure red
    prepared = prepare_image(_frame(pixels), SPEC)
    tensor = prepared.tensor
    assert tensor.shape == (1, 3, 64, 64) and tensor.dtype == np.float32
    np.testing.assert_allclose(tensor[0, :, :16], 114 / 255)  # padding above
    np.testing.assert_allclose(tensor[0, :, 48:], 114 / 255)  # and below
    np.testing.assert_allclose(tensor[0, 0, 16:48], 1.0)
    np.testing.assert_allclose(tensor[0, 1:, 16:48], 0.0)


def test_bgr_mean_std_and_nhwc() -> None:
    spec = replace(
        SPEC,
        width=4,
        height=2,
        resize="resize",
        layout="nhwc",
        color_order="bgr",
        mean=(0.5, 0.25, 0.0),
        std=(0.5, 0.25, 2.0),
    )
    pixels = np.empty((2, 4, 3), np.uint8)
    pixels[...] = (255, 51, 0)  # r, g, b
    tensor = prepare_image(_frame(pixels), spec).tensor
    assert tensor.shape == (1, 2, 4, 3)
    # model order b, g, r: (0 - 0.5) / 0.5, (0.2 - 0.25) / 0.25, (1 - 0) / 2
    np.testing.assert_allclose(tensor[0, 0, 0], [-1.0, -0.2, 0.5], rtol=1e-6)


def test_uint8_and_float16_inputs() -> None:
    pixels = np.full((2, 4, 3), 7, np.uint8)
    raw = prepare_image(
        _frame(pixels), replace(SPEC, width=4, height=2, dtype="uint8", pixel_scale=1.0)
    )
    assert raw.tensor.dtype == np.uint8 and int(raw.tensor.max()) == 7
    half = prepare_image(_frame(pixels), replace(SPEC, width=4, height=2, dtype="float16"))
    assert half.tensor.dtype == np.float16


def test_channel_conversions() -> None:
    grey_spec = replace(
        SPEC, channels=1, mean=(0.0,), std=(1.0,), width=4, height=2, resize="resize"
    )
    rgb = np.zeros((2, 4, 3), np.uint8)
    rgb[..., 1] = 255  # green -> BT.601 grey 0.587 * 255 = 149.7 -> 150
    grey = prepare_image(_frame(rgb), grey_spec).tensor
    assert grey.shape == (1, 1, 2, 4)
    np.testing.assert_allclose(grey, 150 / 255)
    mono = np.full((2, 4), 9, np.uint8)
    three = prepare_image(
        _frame(mono, "mono8"), replace(SPEC, width=4, height=2, resize="resize")
    ).tensor
    np.testing.assert_allclose(three, 9 / 255)
    # 16-bit thermal goes through AGC: the hot half becomes 255, the cold half 0
    thermal = np.full((2, 4), 20000, np.uint16)
    thermal[:, 2:] = 21000
    out = prepare_image(_frame(thermal, "mono16"), grey_spec).tensor
    np.testing.assert_allclose(out[0, 0, :, :2], 0.0)
    np.testing.assert_allclose(out[0, 0, :, 2:], 1.0)


def test_unsupported_pixels() -> None:
    with pytest.raises(
        InferenceError, match=r"cannot feed a rgb16 image with pixels \(2, 2, 3\) uint16"
    ):
        prepare_image(_frame(np.zeros((2, 2, 3), np.uint16), "rgb16"), SPEC)


def test_scores_return_to_the_image_and_letterbox_padding_never_bleeds_in() -> None:
    geometry = ImageGeometry.fit(100, 50, replace(SPEC, interpolation="linear"))
    # scores at quarter resolution (16 x 16 cells over the 64 x 64 input): the padding cells
    # (rows 0-3 and 12-15) say class 0, the image cells class 1
    scores = np.zeros((16, 16, 2), np.float32)
    scores[:, :, 0] = 1.0
    scores[4:12, :, 0] = 0.0
    scores[4:12, :, 1] = 1.0
    back = geometry.scores_to_image(scores)
    assert back.shape == (50, 100, 2)
    np.testing.assert_allclose(back[:, :, 1], 1.0)
    nearest = geometry.scores_to_image(scores, nearest=True)
    np.testing.assert_array_equal(nearest[:, :, 1], 1.0)


def test_scores_bilinear_upsampling_is_exact_on_a_ramp() -> None:
    spec = replace(SPEC, width=8, height=8, resize="resize")
    geometry = ImageGeometry.fit(16, 16, spec)
    # a ramp over the 4 x 4 output grid: value = column index
    ramp = np.tile(np.arange(4, dtype=np.float32), (4, 1))[:, :, None]
    back = geometry.scores_to_image(ramp)[:, :, 0]
    # image column x -> grid (x + 0.5) / 4 - 0.5, clamped to [0, 3]
    expected = np.clip((np.arange(16) + 0.5) / 4 - 0.5, 0, 3)
    np.testing.assert_allclose(back[0], expected, atol=1e-6)  # cv2.resize: float weights


def test_stretched_scores_are_bilinear_with_exact_weights() -> None:
    """The resize path against a float64 bilinear reference: 80 x 48 cells of 15 classes
    (the bundled segmentation's output grid) to 848 x 480 pixels."""
    spec = replace(SPEC, width=320, height=192, resize="resize")
    geometry = ImageGeometry.fit(848, 480, spec)
    assert geometry.stretched
    scores = np.random.default_rng(3).random((48, 80, 15), dtype=np.float32)
    back = geometry.scores_to_image(scores)
    xs = np.clip((np.arange(848) + 0.5) * 80 / 848 - 0.5, 0, 79)
    ys = np.clip((np.arange(480) + 0.5) * 48 / 480 - 0.5, 0, 47)
    x0, y0 = np.floor(xs).astype(int), np.floor(ys).astype(int)
    x1, y1 = np.minimum(x0 + 1, 79), np.minimum(y0 + 1, 47)
    fx, fy = (xs - x0)[None, :, None], (ys - y0)[:, None, None]
    s = scores.astype(np.float64)
    expected = (
        s[y0][:, x0] * (1 - fx) * (1 - fy)
        + s[y0][:, x1] * fx * (1 - fy)
        + s[y1][:, x0] * (1 - fx) * fy
        + s[y1][:, x1] * fx * fy
    )
    assert back.shape == (480, 848, 15) and back.dtype == np.float32
    np.testing.assert_allclose(back, expected, atol=2e-5)
    assert not ImageGeometry.fit(100, 50, replace(SPEC, resize="letterbox")).stretched
