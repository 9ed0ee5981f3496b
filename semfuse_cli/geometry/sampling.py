"""Bilinear sampling of ``(H, W, C)`` score maps at sub-pixel positions, vectorized.

Pixel centres are at integer coordinates (see :mod:`.camera`); positions outside the grid
of centres are clamped to the border, so any point inside ``[-0.5, W - 0.5) x [-0.5,
H - 0.5)`` gets the value of its nearest border pixels, as ``cv2.BORDER_REPLICATE``.

Two implementations (measured in ``scripts/bench/bench_geometry.py``):

* ``exact``: the four neighbours are gathered in one ``take`` over the map viewed as one
  ``C * itemsize``-byte record per pixel, then weighted in one ``einsum``; float32 weights.
* ``fast``: ``cv2.remap``. For more than four channels OpenCV quantizes the sub-pixel
  position to 1/32 px, so a value may be off by up to ``|gradient| / 64`` (at most 0.016
  for softmax scores); several times faster on large point counts.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F32, F64, Array
from semfuse_cli.geometry.errors import GeometryError

SamplingMethod = Literal["exact", "fast"]
# cv2.remap's maps must be narrower than SHRT_MAX columns.
_REMAP_COLUMNS = 4096


def _check(values: Array, uv: F64) -> None:
    if values.ndim not in (2, 3) or values.shape[0] == 0 or values.shape[1] == 0:
        raise GeometryError(
            f"a score map must be (H, W) or (H, W, C) with H, W > 0; got shape {values.shape}."
        )
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise GeometryError(f"sample positions must be (N, 2) pixels; got shape {uv.shape}.")
    if not np.all(np.isfinite(uv)):
        raise GeometryError(
            "sample positions contain NaN or inf; select visible points (Projection.visible) "
            "before sampling."
        )


def sample_bilinear(values: Array, uv: ArrayLike, method: SamplingMethod = "exact") -> F32:
    """Bilinearly interpolated values at pixel positions.

    Args:
        values: ``(H, W, C)`` or ``(H, W)`` map (any real dtype; float32 is the fast path).
        uv: ``(N, 2)`` finite pixel positions ``(u, v)``.
        method: ``exact`` or ``fast`` (see the module docstring).

    Returns:
        ``(N, C)`` (or ``(N,)`` for a 2-D map) float32.

    Raises:
        GeometryError: bad shapes or non-finite positions.
    """
    pix = np.asarray(uv, dtype=np.float64)
    _check(values, pix)
    squeeze = values.ndim == 2
    grid = np.ascontiguousarray(values[:, :, None] if squeeze else values, dtype=np.float32)
    out = _sample_fast(grid, pix) if method == "fast" else _sample_exact(grid, pix)
    return out[:, 0] if squeeze else out


def _sample_exact(grid: F32, uv: F64) -> F32:
    height, width, channels = grid.shape
    n = uv.shape[0]
    u = np.clip(uv[:, 0], 0.0, width - 1)
    v = np.clip(uv[:, 1], 0.0, height - 1)
    x0 = u.astype(np.intp)  # floor, as u >= 0
    y0 = v.astype(np.intp)
    fx = (u - x0).astype(np.float32)
    fy = (v - y0).astype(np.float32)
    dx = (x0 < width - 1).astype(np.intp)
    dy = (y0 < height - 1).astype(np.intp) * width
    idx = np.empty((n, 4), dtype=np.intp)
    idx[:, 0] = y0 * width + x0
    idx[:, 1] = idx[:, 0] + dx
    idx[:, 2] = idx[:, 0] + dy
    idx[:, 3] = idx[:, 2] + dx
    # One record per pixel: the gather moves whole C-vectors instead of C scalars each.
    records = grid.reshape(-1, channels).view(np.dtype((np.void, 4 * channels))).ravel()
    corners = records.take(idx).view(np.float32).reshape(n, 4, channels)
    gx = 1.0 - fx
    gy = 1.0 - fy
    weights = np.empty((n, 4), dtype=np.float32)
    weights[:, 0] = gx * gy
    weights[:, 1] = fx * gy
    weights[:, 2] = gx * fy
    weights[:, 3] = fx * fy
    out: F32 = np.einsum("nk,nkc->nc", weights, corners)
    return out


def _sample_fast(grid: F32, uv: F64) -> F32:
    height, width, channels = grid.shape
    n = uv.shape[0]
    rows = -(-n // _REMAP_COLUMNS)
    map_x = np.zeros(rows * _REMAP_COLUMNS, dtype=np.float32)
    map_y = np.zeros(rows * _REMAP_COLUMNS, dtype=np.float32)
    map_x[:n] = uv[:, 0]
    map_y[:n] = uv[:, 1]
    # Clamp first: BORDER_REPLICATE alone would still blend across the outer half pixel.
    np.clip(map_x, 0.0, width - 1, out=map_x)
    np.clip(map_y, 0.0, height - 1, out=map_y)
    shape = (rows, _REMAP_COLUMNS)
    out = cv2.remap(
        grid,
        map_x.reshape(shape),
        map_y.reshape(shape),
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return np.asarray(out, dtype=np.float32).reshape(-1, channels)[:n]
