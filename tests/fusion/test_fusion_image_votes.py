"""The image path's vote combination and Eq. 5 on class planes match the generic ones."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import C

from semfuse_cli.fusion import combine_votes
from semfuse_cli.fusion._scores import inverse_sums
from semfuse_cli.fusion.image_detections import apply_votes, combine_pixel_votes


def random_pairs(seed: int, n_targets: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = 400
    targets = rng.integers(0, n_targets, p)
    classes = rng.choice([2, 9, 9, 11], p)  # repeated and overlapping boxes of 3 classes
    weights = rng.uniform(0.0, 1.0, p)
    weights[:5] = 0.0  # zero weights are dropped
    weights[5] = 1.0  # a weight of one leaves nothing of the segmentation
    return targets, classes, weights


@pytest.mark.parametrize("smoothing", [0.0, 0.1])
@pytest.mark.parametrize("scaled", [False, True])
def test_pixel_votes_equal_combine_votes(smoothing: float, scaled: bool) -> None:
    m = 300
    targets, classes, weights = random_pairs(int(smoothing * 10) + scaled, m)
    rng = np.random.default_rng(7)
    planes = rng.random((C, m), dtype=np.float32)
    generic = combine_votes(
        targets, classes, weights, num_targets=m, num_classes=C, label_smoothing=smoothing
    )
    pixel = combine_pixel_votes(
        targets, classes, weights, num_targets=m, num_classes=C, label_smoothing=smoothing
    )
    np.testing.assert_array_equal(pixel.targets, generic.targets)
    np.testing.assert_array_equal(pixel.weight, generic.weight.astype(np.float32))
    expected = planes.copy()
    scale = inverse_sums(planes) if scaled else None
    if scale is not None:
        expected *= scale
    generic.apply_planes(expected)
    got = planes.copy()
    band = pixel.between(100, 250)  # one band, renumbered
    apply_votes(pixel.between(0, 100), got[:, :100], None if scale is None else scale[:, :100])
    apply_votes(band, got[:, 100:250], None if scale is None else scale[:, 100:250])
    apply_votes(pixel.between(250, m), got[:, 250:], None if scale is None else scale[:, 250:])
    # Scaling and (1 - W) are one multiply here, two there: float32 rounding only.
    np.testing.assert_allclose(got, expected, rtol=3e-7, atol=1e-8)
    untouched = np.setdiff1d(np.arange(m), generic.targets)
    if scale is None:
        np.testing.assert_array_equal(got[:, untouched], planes[:, untouched])


def test_no_votes_only_scale() -> None:
    empty = combine_pixel_votes(
        np.zeros(3, np.intp), np.zeros(3, np.intp), np.zeros(3), num_targets=4, num_classes=C
    )
    planes = np.full((C, 4), 2.0, dtype=np.float32)
    planes[:, 3] = 0.0  # an all-zero column stays zero
    apply_votes(empty, planes, inverse_sums(planes))
    np.testing.assert_allclose(planes[:, :3], 1.0 / C, rtol=1e-6)
    np.testing.assert_array_equal(planes[:, 3], 0.0)


def test_one_class_of_boxes_votes_its_full_weight() -> None:
    # Boxes of one class: c_det is one-hot, so W c_det is W itself (no division).
    targets, _, weights = random_pairs(11, 300)
    classes = np.full(targets.size, 9)
    generic = combine_votes(targets, classes, weights, num_targets=300, num_classes=C)
    pixel = combine_pixel_votes(targets, classes, weights, num_targets=300, num_classes=C)
    assert [k for k, _ in pixel.adds] == [9]
    np.testing.assert_array_equal(pixel.adds[0][1], generic.weight.astype(np.float32))
    np.testing.assert_array_equal(generic.c_det[:, 9], 1.0)
