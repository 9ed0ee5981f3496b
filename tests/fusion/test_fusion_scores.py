"""Class-plane reductions: argmax (first wins ties), normalized entropy, normalization."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from semfuse_cli.fusion._scores import (
    CHUNK,
    argmax_planes,
    entropy_planes,
    image_entropy,
    labels_and_entropy,
    plane_labels,
    to_planes,
)


def test_entropy_values() -> None:
    c = 15
    scores = np.zeros((4, c), dtype=np.float32)
    scores[0, 3] = 1.0  # certain
    scores[1] = 1.0 / c  # uniform
    scores[2, :2] = 0.5  # two classes
    scores[3, :3] = [0.5, 0.25, 0.25]
    labels, entropy = labels_and_entropy(scores)
    assert labels.tolist() == [3, 0, 0, 0]
    expected = [
        0.0,
        1.0,
        math.log(2) / math.log(c),
        (0.5 * math.log(2) + 0.5 * math.log(4)) / math.log(c),
    ]
    np.testing.assert_allclose(entropy, expected, atol=1e-6)
    assert entropy.dtype == np.float32 and labels.dtype == np.uint8


def test_plane_labels_over_several_chunks() -> None:
    planes = np.random.default_rng(8).random((15, 2 * CHUNK + 123), dtype=np.float32)
    planes[:, 5] = 0.25  # a tie: the first class wins
    labels = plane_labels(planes)
    assert labels.dtype == np.uint8 and labels[5] == 0
    np.testing.assert_array_equal(labels, planes.argmax(axis=0))


def test_image_entropy_reads_planes_and_interleaved_scores_alike() -> None:
    # 3 x 7000 pixels: more than one chunk, the last one short (the in-place path's own
    # scratch); the planes view and the interleaved copy give the per-pixel values.
    rng = np.random.default_rng(4)
    h, w, c = 3, 7000, 15
    assert h * w % CHUNK and h * w > CHUNK
    raw = rng.random((c, h, w), dtype=np.float32) ** 4
    raw[:, 0, :5] = 0.0
    raw[3, 0, :5] = 1.0  # certain pixels (exact zeros elsewhere)
    planes = raw / raw.sum(axis=0, keepdims=True)
    view = planes.transpose(1, 2, 0)
    interleaved = np.ascontiguousarray(view)
    _, expected = labels_and_entropy(interleaved.reshape(-1, c))
    got = image_entropy(view)
    assert got.shape == (h, w) and got.dtype == np.float32
    np.testing.assert_allclose(got.ravel(), expected, atol=1e-6)
    np.testing.assert_allclose(image_entropy(interleaved).ravel(), expected, atol=1e-6)
    assert np.all(got[0, :5] == 0.0) and 0.3 < float(got.mean()) < 1.0


@settings(max_examples=30, deadline=None)
@given(
    arrays(
        np.float32,
        st.tuples(st.integers(1, 50), st.integers(2, 20)),
        elements=st.sampled_from([0.0, 0.125, 0.25, 0.5, 0.75, 1.0]),
    )
)
def test_argmax_matches_numpy_including_ties(scores: np.ndarray) -> None:
    planes = to_planes(scores)
    assert argmax_planes(planes).tolist() == scores.argmax(axis=1).tolist()


def test_entropy_of_an_empty_column_is_zero() -> None:
    assert entropy_planes(np.zeros((1, 3), np.float32)).tolist() == [0.0, 0.0, 0.0]


def plogp_entropy(scores: np.ndarray) -> np.ndarray:
    p = scores.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0.0, p * np.log(p), 0.0)
    out: np.ndarray = np.clip(-terms.sum(axis=1) / math.log(scores.shape[1]), 0.0, 1.0)
    return out


@pytest.mark.parametrize("zero_columns", [0, 3, 60])
def test_entropy_with_exact_zeros(zero_columns: int) -> None:
    # log 0 is -inf: the columns holding a 0 are redone with max(p, tiny), one by one when
    # they are few (3 of 100) and all together when they are many (60 of 100).
    rng = np.random.default_rng(zero_columns)
    scores = rng.random((100, 15), dtype=np.float32) ** 4
    scores[:zero_columns, 5:] = 0.0
    scores /= scores.sum(axis=1, keepdims=True)
    got = entropy_planes(to_planes(scores))
    np.testing.assert_allclose(got, plogp_entropy(scores), atol=2e-6)
    assert np.isfinite(got).all() and got.min() > 0.0


def test_argmax_of_a_nan_column_is_zero() -> None:
    planes = np.array([[0.2, np.nan, 0.1], [0.7, 0.5, 0.1], [0.1, 0.5, 0.8]], np.float32)
    assert argmax_planes(planes).tolist() == [1, 0, 2]


@pytest.mark.parametrize("shape", [(4, 1), (2, 1), (3, 4)])
def test_entropy_of_tiny_planes_with_zeros(shape: tuple[int, int]) -> None:
    # The exact-zero pass (max(p, tiny)) on the smallest inputs: four classes and one point,
    # two classes; four values or fewer go to numpy, as OpenCV's bindings can read such an
    # array beside a number as a Scalar.
    planes = np.full(shape, 1.0 / shape[0], dtype=np.float32)
    planes[0, 0] = 0.0
    planes[1:, 0] = 1.0 / (shape[0] - 1)
    got = entropy_planes(planes)
    assert got.shape == (shape[1],)
    np.testing.assert_allclose(got, plogp_entropy(planes.T), atol=2e-6)
