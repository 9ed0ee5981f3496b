"""Overlays on hand-made arrays: exact colours at known pixels, boxes at known pixels."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.export import (
    ExportInputError,
    append_legend,
    blend,
    colorize_labels,
    draw_detections,
    legend,
    scores_to_labels,
    to_display_rgb,
)
from semfuse_cli.frames import Detections
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
CAR = TAX.id_of("car")
PERSON = TAX.id_of("person")


def _detections(boxes: list[list[float]], ids: list[int], scores: list[float]) -> Detections:
    return Detections(
        stamp_ns=0,
        frame_id="cam",
        boxes=np.array(boxes, dtype=np.float32).reshape(-1, 4),
        class_ids=np.array(ids, dtype=np.int32),
        scores=np.array(scores, dtype=np.float32),
    )


def test_colorize_labels_gives_taxonomy_colours_and_black_for_unlabeled() -> None:
    labels = np.array([[0, 8], [255, 200]], dtype=np.uint8)
    rgb = colorize_labels(labels, TAX.color_lut())
    assert rgb.shape == (2, 2, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 0], [128, 64, 128])  # road
    np.testing.assert_array_equal(rgb[0, 1], [70, 130, 180])  # sky
    np.testing.assert_array_equal(rgb[1, 0], [0, 0, 0])
    np.testing.assert_array_equal(rgb[1, 1], [0, 0, 0])


def test_colorize_labels_errors() -> None:
    with pytest.raises(ExportInputError, match="labels must be uint8"):
        colorize_labels(np.zeros((2, 2), np.int32), TAX.color_lut())
    with pytest.raises(ExportInputError, match=r"lut must be \(256, 3\) uint8"):
        colorize_labels(np.zeros((2, 2), np.uint8), TAX.colors)


def test_blend_weights_and_mask() -> None:
    base = np.full((2, 3, 3), 100, dtype=np.uint8)
    top = np.zeros((2, 3, 3), dtype=np.uint8)
    top[:] = (200, 0, 40)
    full = blend(base, top, 0.25)
    np.testing.assert_array_equal(full[1, 2], [125, 75, 85])  # 0.75 * 100 + 0.25 * top
    mask = np.array([[True, False, False], [False, False, True]])
    part = blend(base, top, 0.25, mask=mask)
    np.testing.assert_array_equal(part[0, 0], [125, 75, 85])
    np.testing.assert_array_equal(part[1, 2], [125, 75, 85])
    np.testing.assert_array_equal(part[0, 1], [100, 100, 100])
    np.testing.assert_array_equal(blend(base, top, 0.0), base)
    np.testing.assert_array_equal(blend(base, top, 1.0), top)
    assert base[0, 0, 0] == 100  # input untouched


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros((2, 2, 3), np.uint8), np.zeros((2, 3, 3), np.uint8), 0.5, None), "same size"),
        ((np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 3), np.uint8), 1.5, None), r"\[0, 1\]"),
        ((np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), 0.5, None), "to_display_rgb"),
        (
            (np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 3), np.uint8), 0.5, np.ones((2, 2))),
            r"mask must be \(2, 2\) bool",
        ),
    ],
)
def test_blend_errors(
    args: tuple[NDArray[np.uint8], NDArray[np.uint8], float, object], match: str
) -> None:
    with pytest.raises(ExportInputError, match=match):
        blend(args[0], args[1], args[2], mask=args[3])  # type: ignore[arg-type]


def test_scores_to_labels() -> None:
    scores = np.array(
        [
            [0.1, 0.7, 0.2],  # argmax 1
            [0.4, 0.4, 0.2],  # tie: first wins
            [0.0, 0.0, 0.0],  # no information
            [0.2, np.nan, 0.9],  # broken
            [0.3, 0.35, 0.35],  # below min_score below
        ],
        dtype=np.float32,
    )
    np.testing.assert_array_equal(scores_to_labels(scores), [1, 0, 255, 255, 1])
    np.testing.assert_array_equal(scores_to_labels(scores, min_score=0.36), [1, 0, 255, 255, 255])
    image = np.zeros((2, 2, 15), np.float32)
    image[0, 1, 11] = 0.9
    np.testing.assert_array_equal(scores_to_labels(image), [[255, 11], [255, 255]])
    with pytest.raises(ExportInputError, match=r"\(\.\.\., C\) float"):
        scores_to_labels(np.zeros((2, 3), np.int32))
    with pytest.raises(ExportInputError, match="do not fit uint8 labels"):
        scores_to_labels(np.zeros((1, 300), np.float32))


def test_box_is_drawn_at_the_rounded_corners() -> None:
    image = np.zeros((60, 50, 3), dtype=np.uint8)
    dets = _detections([[10.2, 20.0, 30.0, 40.4]], [CAR], [0.87])
    out = draw_detections(image, dets, TAX.names, TAX.colors, thickness=1)
    car = TAX.colors[CAR]
    np.testing.assert_array_equal(out[40, 10:31], np.tile(car, (21, 1)))  # bottom edge
    np.testing.assert_array_equal(out[20:41, 30], np.tile(car, (21, 1)))  # right edge
    np.testing.assert_array_equal(out[20:41, 10], np.tile(car, (21, 1)))  # left edge
    assert not out[41].any() and not out[21:40, 31:].any()  # nothing outside the box
    assert not out[21:40, 11:30].any()  # inside stays black
    # The tag strip sits above the box in the car colour with white ink on dark blue.
    tag = out[:20, 10:]
    assert (tag == car).all(axis=2).sum() > 50
    assert (tag == 255).all(axis=2).any()
    assert not image.any()  # the input is untouched


def test_thick_boxes_unknown_classes_nan_boxes_and_no_detections() -> None:
    image = np.zeros((60, 60, 3), dtype=np.uint8)
    dets = _detections(
        [[5, 40, 25, 55], [30, 30, 50, 50], [np.nan, 0, 1, 1]], [PERSON, 99, CAR], [0.5, 0.5, 0.5]
    )
    out = draw_detections(image, dets, TAX.names, TAX.colors, thickness=3, show_scores=False)
    person = TAX.colors[PERSON]
    for row in (53, 54, 55):  # thickness 3 grows inward from the bottom edge, row 55
        np.testing.assert_array_equal(out[row, 15], person)
    assert not out[56, 15].any() and not out[52, 15].any()
    for col in (5, 6, 7, 23, 24, 25):
        np.testing.assert_array_equal(out[48, col], person)
    assert not out[48, 4].any() and not out[48, 8:23].any() and not out[48, 26].any()
    np.testing.assert_array_equal(out[50, 40], [255, 255, 255])  # unknown id: white
    np.testing.assert_array_equal(
        draw_detections(image, _detections([], [], []), TAX.names, TAX.colors), image
    )
    with pytest.raises(ExportInputError, match="thickness must be at least 1"):
        draw_detections(image, dets, TAX.names, TAX.colors, thickness=0)
    with pytest.raises(ExportInputError, match=r"colors must be \(C, 3\) uint8"):
        draw_detections(image, dets, TAX.names, TAX.colors.astype(np.int32))


def test_legend_layout_and_swatch_colours() -> None:
    strip = legend(TAX.names, TAX.colors, 848)
    # 848 // 120 = 7 columns of 121 px, ceil(15 / 7) = 3 rows of 20 px; swatches at 4 px
    assert strip.shape == (60, 848, 3)
    np.testing.assert_array_equal(strip[8, 8], TAX.colors[0])  # road: row 0, column 0
    np.testing.assert_array_equal(strip[30, 131], TAX.colors[8])  # sky: row 1, column 1
    np.testing.assert_array_equal(strip[48, 8], TAX.colors[14])  # other_object: row 2
    np.testing.assert_array_equal(strip[59, 847], [32, 32, 32])  # background
    assert (strip[:20, 20:121] == 255).all(axis=2).any()  # the name "road" in white
    framed = append_legend(np.zeros((480, 848, 3), np.uint8), strip)
    assert framed.shape == (540, 848, 3)
    np.testing.assert_array_equal(framed[488, 8], TAX.colors[0])
    narrow = legend(["a", "b"], TAX.colors, 100)
    assert narrow.shape == (40, 100, 3)  # one column when 120 px do not fit


def test_legend_errors() -> None:
    with pytest.raises(ExportInputError, match="at least 3 rows"):
        legend(["a", "b", "c"], TAX.colors[:2], 200)
    with pytest.raises(ExportInputError, match="width >= 1"):
        legend(["a"], TAX.colors, 0)
    with pytest.raises(ExportInputError, match="legend is 100 px wide but the frame 848"):
        append_legend(np.zeros((4, 848, 3), np.uint8), legend(["a"], TAX.colors, 100))


def test_to_display_rgb() -> None:
    rgb = np.arange(12, dtype=np.uint8).reshape(2, 2, 3)
    out = to_display_rgb(rgb)
    np.testing.assert_array_equal(out, rgb)
    assert out is not rgb
    grey = np.array([[0, 7]], dtype=np.uint8)
    np.testing.assert_array_equal(to_display_rgb(grey), [[[0, 0, 0], [7, 7, 7]]])
    thermal = np.array([[1000, 1500, 2000]], dtype=np.uint16)
    np.testing.assert_array_equal(
        to_display_rgb(thermal, percentiles=(0, 100))[..., 0], [[0, 128, 255]]
    )
    depth = np.array([[1.0, np.nan, 3.0]], dtype=np.float32)
    np.testing.assert_array_equal(
        to_display_rgb(depth, percentiles=(0, 100))[..., 1], [[0, 0, 255]]
    )
    with pytest.raises(ExportInputError, match=r"\(H, W, 3\) uint8 RGB or \(H, W\) grey"):
        to_display_rgb(np.zeros((2, 2, 4), np.uint8))
    with pytest.raises(ExportInputError, match="cannot display an image of dtype bool"):
        to_display_rgb(np.zeros((2, 2), np.bool_))
