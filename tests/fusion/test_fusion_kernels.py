"""The compiled image-fusion pass: Eq. 4 on hand-made pixels, the gather, the argmax."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from semfuse_cli.fusion._kernels import compiled, fuse_pixels
from semfuse_cli.fusion.image import _VoteArrays

NO_VOTES = _VoteArrays.of(None)


def run(
    current: np.ndarray,
    *,
    previous: np.ndarray | None = None,
    map_x: np.ndarray | None = None,
    map_y: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    width: int = 1,
    alpha: np.ndarray | None = None,
    normalize: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fused scores, labels, input labels) of ``(M, C)`` scores."""
    m, c = current.shape
    nowhere = np.zeros(m, np.float32)
    out = np.full((m, c), -7.0, np.float32)
    labels, first = np.full(m, 99, np.uint8), np.full(m, 99, np.uint8)
    fuse_pixels(
        current,
        np.zeros((0, c), np.float32) if previous is None else previous,
        nowhere if map_x is None else map_x,
        nowhere if map_y is None else map_y,
        np.zeros(m, bool) if valid is None else valid,
        width,
        np.full(c, 0.5, np.float32) if alpha is None else alpha,
        normalize,
        NO_VOTES.targets,
        NO_VOTES.keep,
        NO_VOTES.classes,
        NO_VOTES.adds,
        out,
        labels,
        first,
    )
    return out, labels, first


def test_equation_4_gathers_the_nearest_previous_pixel() -> None:
    # The previous frame: a 3 x 2 image of one-hot-ish scores, pixel i holding i + 1 in
    # class 0 and 1 in class 1 (before normalization).
    previous = np.zeros((6, 3), np.float32)
    previous[:, 0] = np.arange(1, 7)
    previous[:, 1] = 1.0
    current = np.tile(np.array([0.0, 0.0, 4.0], np.float32), (4, 1))
    # Halves round to even, as cv2.remap's nearest neighbour: (0.5, 0) -> pixel (0, 0),
    # (1.5, 0.5) -> (2, 0), (2.4, 1.49) -> (2, 1); the last pixel is unmatched.
    map_x = np.array([0.5, 1.5, 2.4, 9.0], np.float32)
    map_y = np.array([0.0, 0.5, 1.49, 9.0], np.float32)
    valid = np.array([True, True, True, False])
    alpha = np.array([0.25, 0.5, 0.75], np.float32)
    out, labels, _ = run(
        current, previous=previous, map_x=map_x, map_y=map_y, valid=valid, width=3, alpha=alpha
    )
    for p, source in enumerate([0, 2, 5]):
        expected = alpha * current[p] + (1.0 - alpha) * previous[source]
        np.testing.assert_allclose(out[p], expected, rtol=1e-6)
    np.testing.assert_array_equal(out[3], current[3])  # unmatched: the current scores alone
    assert labels.tolist() == [2, 2, 0, 2]  # (0.75, 0.5, 3) (2.25, 0.5, 3) (4.5, 0.5, 3) (0, 0, 4)
    normalized, _, _ = run(
        current,
        previous=previous,
        map_x=map_x,
        map_y=map_y,
        valid=valid,
        width=3,
        alpha=alpha,
        normalize=True,
    )
    np.testing.assert_allclose(normalized.sum(axis=1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(normalized[2], out[2] / out[2].sum(), rtol=1e-6)


def test_without_a_previous_frame_the_scores_pass_through() -> None:
    current = np.array([[0.2, 0.5, 0.3], [2.0, 0.0, 2.0], [0.0, 0.0, 0.0]], np.float32)
    out, labels, first = run(current, valid=np.ones(3, bool))  # valid is not read then
    np.testing.assert_array_equal(out, current)
    assert labels.tolist() == first.tolist() == [1, 0, 0]  # ties: the first class


def test_nan_pixels_get_label_zero() -> None:
    current = np.array([[0.1, np.nan, 0.9], [np.nan, 0.2, 0.8], [0.3, 0.6, 0.1]], np.float32)
    _, labels, first = run(current)
    assert labels.tolist() == first.tolist() == [0, 0, 1]


@settings(max_examples=40, deadline=None)
@given(
    arrays(
        np.float32,
        st.tuples(st.integers(1, 40), st.integers(1, 20)),
        elements=st.sampled_from([0.0, 0.125, 0.25, 0.5, 1.0, np.inf]),
    )
)
def test_labels_are_numpy_argmax_including_ties(scores: np.ndarray) -> None:
    _, labels, first = run(scores)
    assert labels.tolist() == first.tolist() == scores.argmax(axis=1).tolist()


def test_a_kernel_without_a_cache_location_still_compiles() -> None:
    # A function whose source file does not exist has no cache location (as a read-only
    # install without a writable home): numba refuses cache=True; the kernel compiles.
    namespace: dict[str, Any] = {}
    exec(compile("def twice(x):\n    return 2 * x\n", "<generated>", "exec"), namespace)
    with pytest.raises(RuntimeError, match="no locator available"):
        numba.njit(cache=True)(namespace["twice"])
    kernel: Any = compiled(namespace["twice"])
    assert kernel(21) == 42
    assert type(kernel._cache).__name__ == "NullCache"


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    m=st.integers(1, 60),
    c=st.integers(1, 17),
    smooth=st.booleans(),
    normalize=st.booleans(),
    votes=st.integers(0, 3),
)
def test_the_kernel_equals_the_equations_in_numpy(
    *, seed: int, m: int, c: int, smooth: bool, normalize: bool, votes: int
) -> None:
    """Eq. 4, the renormalization and Eq. 5 written out in numpy, on random pixels."""
    rng = np.random.default_rng(seed)
    width = 7
    current = rng.random((m, c), dtype=np.float32)
    previous = rng.random((3 * width, c), dtype=np.float32)
    map_x = rng.uniform(-0.49, width - 0.51, m).astype(np.float32)
    map_y = rng.uniform(-0.49, 2.49, m).astype(np.float32)
    valid = rng.random(m) < 0.8
    alpha = rng.uniform(0.1, 0.9, c).astype(np.float32)
    targets = np.sort(rng.choice(m, min(m, int(rng.integers(1, 10))), replace=False))
    keep = rng.uniform(0.0, 1.0, targets.size).astype(np.float32)
    classes = rng.choice(c, min(votes, c), replace=False).astype(np.intp)
    adds = (rng.random((classes.size, targets.size)) * (1.0 - keep)).astype(np.float32)
    if not classes.size:
        targets, keep = targets[:0], keep[:0]
        adds = np.zeros((0, 0), np.float32)
    out, labels = np.empty((m, c), np.float32), np.empty(m, np.uint8)
    before = previous if smooth else np.zeros((0, c), np.float32)
    fuse_pixels(
        current, before, map_x, map_y, valid, width, alpha, smooth and normalize,
        targets, keep, classes, adds, out, labels, np.empty(0, np.uint8),
    )  # fmt: skip
    expected = current.astype(np.float64)
    if smooth:
        source = np.rint(map_y).astype(int) * width + np.rint(map_x).astype(int)
        mixed = alpha * current + (1.0 - alpha) * previous[source].astype(np.float64)
        expected = np.where(valid[:, None], mixed, expected)
        if normalize:
            expected /= np.maximum(expected.sum(axis=1, keepdims=True), 1e-38)
    expected[targets] *= keep[:, None]
    for a, k in enumerate(classes):
        expected[targets, k] += adds[a]
    np.testing.assert_allclose(out, expected, rtol=2e-6, atol=1e-7)
    # The labels, where the top class leads the runner-up by more than the rounding.
    ranked = np.sort(expected, axis=1)
    clear = np.ones(m, bool) if c == 1 else ranked[:, -1] * (1 - 1e-5) > ranked[:, -2]
    assert labels[clear].tolist() == expected.argmax(axis=1)[clear].tolist()
