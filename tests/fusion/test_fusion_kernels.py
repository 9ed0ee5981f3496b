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
from semfuse_cli.fusion.image import _NO_PREVIOUS, _VoteArrays

NO_VOTES = _VoteArrays.of(None, 3)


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
        _NO_PREVIOUS[c] if previous is None else previous,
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
