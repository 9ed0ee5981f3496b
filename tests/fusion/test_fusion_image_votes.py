"""The image path's vote combination and its Eq. 5 (in the fusion kernel) match the generic ones."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import C

from semfuse_cli.fusion import combine_votes
from semfuse_cli.fusion._kernels import fuse_pixels
from semfuse_cli.fusion.detections import compact_votes
from semfuse_cli.fusion.image import _VoteArrays
from semfuse_cli.fusion.image_detections import PixelVotes, combine_pixel_votes


def random_pairs(seed: int, n_targets: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = 400
    targets = rng.integers(0, n_targets, p)
    classes = rng.choice([2, 9, 9, 11], p)  # repeated and overlapping boxes of 3 classes
    weights = rng.uniform(0.0, 1.0, p)
    weights[:5] = 0.0  # zero weights are dropped
    weights[5] = 1.0  # a weight of one leaves nothing of the segmentation
    return targets, classes, weights


def kernel(scores: np.ndarray, votes: PixelVotes | None, normalize: bool) -> np.ndarray:
    """``(M, C)`` scores through the fusion kernel without a previous frame."""
    m, c = scores.shape
    v = _VoteArrays.of(votes)
    out = np.empty_like(scores)
    nowhere = np.zeros(1, np.float32)
    fuse_pixels(
        scores, np.zeros((0, c), np.float32), nowhere, nowhere, np.zeros(1, bool), 1,
        np.ones(c, np.float32), normalize, v.targets, v.keep, v.classes, v.adds,
        out, np.empty(m, np.uint8), np.empty(0, np.uint8),
    )  # fmt: skip
    return out


@pytest.mark.parametrize("smoothing", [0.0, 0.1])
@pytest.mark.parametrize("scaled", [False, True])
def test_pixel_votes_equal_combine_votes(smoothing: float, scaled: bool) -> None:
    m = 300
    targets, classes, weights = random_pairs(int(smoothing * 10) + scaled, m)
    rng = np.random.default_rng(7)
    scores = rng.random((m, C), dtype=np.float32)
    generic = combine_votes(
        targets, classes, weights, num_targets=m, num_classes=C, label_smoothing=smoothing
    )
    compact = compact_votes(targets, classes, weights, m)
    pixel = combine_pixel_votes(compact, num_classes=C, label_smoothing=smoothing)
    np.testing.assert_array_equal(pixel.targets, generic.targets)
    np.testing.assert_array_equal(pixel.weight, generic.weight.astype(np.float32))
    expected = scores.copy()
    if scaled:
        expected /= expected.sum(axis=1, keepdims=True)
    generic.apply(expected)
    got = kernel(scores, pixel, normalize=scaled)
    # Scaling and (1 - W) are one multiply here, two there: float32 rounding only.
    np.testing.assert_allclose(got, expected, rtol=3e-7, atol=1e-8)
    untouched = np.setdiff1d(np.arange(m), generic.targets)
    if not scaled:
        np.testing.assert_array_equal(got[untouched], scores[untouched])


def test_no_votes_only_scale() -> None:
    compact = compact_votes(np.zeros(3, np.intp), np.zeros(3, np.intp), np.zeros(3), 4)
    empty = combine_pixel_votes(compact, num_classes=C)
    scores = np.full((4, C), 2.0, dtype=np.float32)
    scores[3] = 0.0  # an all-zero pixel stays zero
    got = kernel(scores, empty, normalize=True)
    np.testing.assert_allclose(got[:3], 1.0 / C, rtol=1e-6)
    np.testing.assert_array_equal(got[3], 0.0)
    np.testing.assert_array_equal(kernel(scores, None, normalize=False), scores)


def test_one_class_of_boxes_votes_its_full_weight() -> None:
    # Boxes of one class: c_det is one-hot, so W c_det is W itself (no division).
    targets, _, weights = random_pairs(11, 300)
    classes = np.full(targets.size, 9)
    generic = combine_votes(targets, classes, weights, num_targets=300, num_classes=C)
    pixel = combine_pixel_votes(compact_votes(targets, classes, weights, 300), num_classes=C)
    assert [k for k, _ in pixel.adds] == [9]
    np.testing.assert_array_equal(pixel.adds[0][1], generic.weight.astype(np.float32))
    np.testing.assert_array_equal(generic.c_det[:, 9], 1.0)
