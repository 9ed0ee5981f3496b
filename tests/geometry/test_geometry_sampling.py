"""Bilinear sampling of score maps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.geometry import GeometryError, sample_bilinear


def plane(h: int = 6, w: int = 8, c: int = 3) -> np.ndarray:
    """Channel k holds (k + 1) * (2 u + 3 v) + 1: bilinear interpolation is exact on it."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([(k + 1) * (2 * u + 3 * v) + 1 for k in range(c)], axis=2)


def test_hand_computed_values() -> None:
    grid = np.zeros((2, 2, 1), dtype=np.float32)
    grid[0, 1, 0] = 4.0
    grid[1, 1, 0] = 8.0
    # u = 0.25, v = 0.5: 0.25 * (0.5 * 4 + 0.5 * 8) = 1.5
    out = sample_bilinear(grid, [[0.25, 0.5], [1.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(out[:, 0], [1.5, 8.0, 0.0])


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 7.0), st.floats(0.0, 5.0)), min_size=1, max_size=20),
    st.sampled_from(["exact", "fast"]),
)
def test_linear_function_reproduced(uv: list[tuple[float, float]], method: str) -> None:
    pts = np.asarray(uv)
    out = sample_bilinear(plane(), pts, method=method)  # type: ignore[arg-type]
    expected = np.stack([(k + 1) * (2 * pts[:, 0] + 3 * pts[:, 1]) + 1 for k in range(3)], 1)
    # "fast" quantizes positions to 1/32 px: error <= |gradient| / 64 per axis.
    atol = 1e-4 if method == "exact" else (3 * 5) / 64 + 1e-4
    np.testing.assert_allclose(out, expected, atol=atol)


def test_border_clamps_and_2d_maps() -> None:
    grid = plane(c=1)[:, :, 0]
    out = sample_bilinear(grid, [[-0.5, -0.5], [7.49, 5.49], [3.0, 2.0]])
    assert out.shape == (3,)
    np.testing.assert_allclose(out, [1.0, 2 * 7 + 3 * 5 + 1, 2 * 3 + 3 * 2 + 1])
    single = sample_bilinear(np.full((1, 1, 2), 7.0, dtype=np.float32), [[0.3, -0.2]])
    np.testing.assert_allclose(single, [[7.0, 7.0]])


def test_uint8_maps_and_many_channels() -> None:
    rgb = np.zeros((2, 2, 3), dtype=np.uint8)
    rgb[:, 1] = 200
    np.testing.assert_allclose(sample_bilinear(rgb, [[0.5, 0.5]]), [[100, 100, 100]])
    rng = np.random.default_rng(0)
    scores = rng.random((48, 85, 15), dtype=np.float32)
    uv = np.column_stack([rng.uniform(-0.5, 84.5, 500), rng.uniform(-0.5, 47.5, 500)])
    exact = sample_bilinear(scores, uv)
    fast = sample_bilinear(scores, uv, method="fast")
    assert exact.dtype == np.float32 and exact.shape == (500, 15)
    assert np.abs(exact - fast).max() < 1.0 / 32  # |gradient| < 1 on [0, 1] noise


def test_errors() -> None:
    with pytest.raises(GeometryError, match="NaN or inf"):
        sample_bilinear(plane(), [[np.nan, 1.0]])
    with pytest.raises(GeometryError, match=r"must be \(N, 2\)"):
        sample_bilinear(plane(), [1.0, 2.0, 3.0])
    with pytest.raises(GeometryError, match=r"\(H, W\) or \(H, W, C\)"):
        sample_bilinear(np.zeros(5, np.float32), [[1.0, 2.0]])
