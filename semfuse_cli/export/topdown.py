"""A top-down picture of a semantic map and the trajectory over it (the run report's map).

Each pixel shows the label of the highest voxel above it (a roof over the street beside it),
in the taxonomy's colours; the trajectory is a dark line from a green start to a red end;
a scale bar gives metres. x points right and y up (north up in an ENU map frame).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from semfuse_cli._arrays import F64, I32, U8
from semfuse_cli.export.map_source import MapView

_BACKGROUND = 246
_UNLABELED_GREY = 170
_TRACK = (30, 30, 30)
_START = (40, 170, 60)
_END = (210, 40, 40)
_MARGIN_PX = 12


def render_topdown(
    snapshot: MapView | None,
    colors: U8,
    track_xy: F64 | None = None,
    *,
    max_px: int = 900,
    min_px: int = 600,
) -> U8 | None:
    """The map seen from above as ``(H, W, 3) uint8`` RGB, or None with nothing to draw.

    Args:
        snapshot: the map's voxels (None: the trajectory alone).
        colors: ``(C, 3) uint8`` colour per class id.
        track_xy: ``(K, 2)`` trajectory positions in the map frame, m, or None.
        max_px: the longer side at most this many pixels before upscaling (a pixel then
            covers a whole number of voxels).
        min_px: small maps are enlarged by a whole factor to about this size.
    """
    has_map = snapshot is not None and snapshot.num_voxels > 0
    has_track = track_xy is not None and len(track_xy) > 0
    if not has_map and not has_track:
        return None
    voxel = snapshot.voxel_size if snapshot is not None else 0.25
    xy = [snapshot.centers[:, :2].astype(np.float64)] if has_map and snapshot else []
    if has_track and track_xy is not None:
        xy.append(np.asarray(track_xy, dtype=np.float64)[:, :2])
    everything = np.concatenate(xy)
    lo, hi = everything.min(axis=0) - voxel, everything.max(axis=0) + voxel
    span = float(max(hi - lo))
    cell = max(1, math.ceil(span / (max_px * voxel)))  # voxels per pixel
    m_per_px = cell * voxel
    width, height = (int(v) + 1 for v in np.ceil((hi - lo) / m_per_px))
    image = np.full((height, width, 3), _BACKGROUND, dtype=np.uint8)
    if has_map and snapshot is not None:
        _paint_voxels(image, snapshot, colors, lo, m_per_px)
    scale = max(1, min_px // max(width, height))
    if scale > 1:
        image = np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
    border = (_MARGIN_PX, _MARGIN_PX)
    image = np.pad(image, (border, border, (0, 0)), constant_values=_BACKGROUND)
    px_per_m = scale / m_per_px

    def to_px(points: F64) -> I32:
        col = (points[:, 0] - lo[0]) * px_per_m + _MARGIN_PX
        row = (height * scale - 1) - (points[:, 1] - lo[1]) * px_per_m + _MARGIN_PX
        return np.stack([col, row], axis=1).round().astype(np.int32)

    if has_track and track_xy is not None:
        _draw_track(image, to_px(np.asarray(track_xy, dtype=np.float64)[:, :2]))
    _draw_scale_bar(image, px_per_m)
    return np.ascontiguousarray(image)


def _paint_voxels(
    image: U8,
    snapshot: MapView,
    colors: U8,
    lo: F64,
    m_per_px: float,
) -> None:
    """Colour each pixel by the label of its highest voxel."""
    height, width = image.shape[:2]
    col = ((snapshot.centers[:, 0] - lo[0]) / m_per_px).astype(np.int64)
    row = (height - 1) - ((snapshot.centers[:, 1] - lo[1]) / m_per_px).astype(np.int64)
    np.clip(col, 0, width - 1, out=col)
    np.clip(row, 0, height - 1, out=row)
    pixel = row * width + col
    order = np.lexsort((snapshot.centers[:, 2], pixel))  # by pixel, then height
    sorted_pixel = pixel[order]
    top = order[np.r_[sorted_pixel[1:] != sorted_pixel[:-1], True]]
    lut = np.full((256, 3), _UNLABELED_GREY, dtype=np.uint8)
    table = np.asarray(colors, dtype=np.uint8)
    lut[: table.shape[0]] = table
    image.reshape(-1, 3)[pixel[top]] = lut[snapshot.labels[top]]


def _draw_track(image: U8, points: I32) -> None:
    if len(points) > 1:
        cv2.polylines(image, [points.reshape(-1, 1, 2)], False, _TRACK, 2, cv2.LINE_AA)
    cv2.circle(image, tuple(int(v) for v in points[0]), 5, _START, -1, cv2.LINE_AA)
    cv2.circle(image, tuple(int(v) for v in points[-1]), 5, _END, -1, cv2.LINE_AA)


def nice_length(longest_m: float) -> float:
    """The longest of 1, 2 or 5 times a power of ten that is at most ``longest_m``."""
    if longest_m <= 0:
        return 1.0
    power = 10.0 ** math.floor(math.log10(longest_m))
    return max(f * power for f in (1.0, 2.0, 5.0) if f * power <= longest_m)


def _draw_scale_bar(image: U8, px_per_m: float) -> None:
    height, width = image.shape[:2]
    metres = nice_length(0.25 * width / px_per_m)
    length = round(metres * px_per_m)
    x0, y = _MARGIN_PX + 6, height - _MARGIN_PX - 8
    cv2.rectangle(image, (x0 - 4, y - 18), (x0 + length + 4, y + 5), (255, 255, 255), -1)
    cv2.line(image, (x0, y), (x0 + length, y), _TRACK, 3)
    label = f"{metres:g} m"
    cv2.putText(image, label, (x0, y - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _TRACK, 1, cv2.LINE_AA)
