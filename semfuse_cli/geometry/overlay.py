"""Draw projected points over a camera image, coloured by depth (for people to look at).

Pure array work (no file I/O): each point paints a small disc; where discs overlap the
nearest point wins, through a depth buffer rather than drawing order, so the result does
not depend on the order of the points.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import U8, Array


def depth_colours(depth: ArrayLike, max_depth_m: float) -> U8:
    """``(N, 3) uint8`` RGB colours: red near, through yellow and green, to blue at the limit."""
    z = np.clip(np.asarray(depth, dtype=np.float64) / max_depth_m, 0.0, 1.0)
    levels = np.round(255.0 * (1.0 - z)).astype(np.uint8).reshape(-1, 1)
    bgr = cv2.applyColorMap(levels, cv2.COLORMAP_JET).reshape(-1, 3)
    return np.ascontiguousarray(bgr[:, ::-1])


def draw_points(
    pixels: Array,
    uv: ArrayLike,
    depth: ArrayLike,
    *,
    max_depth_m: float = 50.0,
    radius_px: int = 2,
) -> U8:
    """A copy of ``pixels`` with points drawn as discs coloured by depth.

    Args:
        pixels: ``(H, W, 3) uint8`` RGB or ``(H, W)`` grey image.
        uv: ``(N, 2)`` pixel positions (points outside the image are ignored).
        depth: ``(N,)`` depths in metres.
        max_depth_m: depth mapped to the far end of the colour scale.
        radius_px: disc radius.

    Returns:
        ``(H, W, 3) uint8`` RGB.
    """
    image = np.asarray(pixels)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    out = np.array(image, dtype=np.uint8, copy=True)
    h, w = out.shape[:2]
    p = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    z = np.asarray(depth, dtype=np.float64).ravel()
    keep = np.isfinite(p).all(axis=1) & np.isfinite(z)
    col = np.rint(p[keep, 0]).astype(np.intp)
    row = np.rint(p[keep, 1]).astype(np.intp)
    z = z[keep]
    dy, dx = np.mgrid[-radius_px : radius_px + 1, -radius_px : radius_px + 1]
    disc = dx * dx + dy * dy <= radius_px * radius_px
    rows = (row[:, None] + dy[disc][None, :]).ravel()
    cols = (col[:, None] + dx[disc][None, :]).ravel()
    zz = np.repeat(z, int(disc.sum()))
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    flat = rows[inside] * w + cols[inside]
    buffer = np.full(h * w, np.inf)
    np.minimum.at(buffer, flat, zz[inside])
    painted = np.flatnonzero(np.isfinite(buffer))
    out.reshape(-1, 3)[painted] = depth_colours(buffer[painted], max_depth_m)
    return out
