"""Which projected points a camera sees: in front, inside the image, not occluded.

The occlusion test is a depth buffer: every candidate point writes its depth into its
pixel (the nearest wins, ``np.minimum.at``), the buffer is min-filtered over a
``(2r + 1)^2`` window so that sparse foreground points also hide the background seen
between them, and a point stays visible when it is no further than the buffer depth plus a
tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F32, F64, Bool, Index
from semfuse_cli.geometry.camera import CameraModel
from semfuse_cli.geometry.config import ProjectionConfig


@dataclass(frozen=True, slots=True, eq=False)
class Projection:
    """Points projected into one camera image.

    Attributes:
        uv: ``(N, 2) float64`` pixel positions (NaN where not projectable).
        depth: ``(N,) float64`` z in the camera frame, metres.
        in_front: ``(N,) bool`` depth within ``[min_depth_m, max_depth_m]``.
        in_image: ``(N,) bool`` in front and inside ``[-0.5, W - 0.5) x [-0.5, H - 0.5)``.
        visible: ``(N,) bool`` in the image and not occluded (occlusion test optional).
    """

    uv: F64
    depth: F64
    in_front: Bool
    in_image: Bool
    visible: Bool

    @property
    def indices(self) -> Index:
        """Indices of the visible points."""
        return np.flatnonzero(self.visible)

    @property
    def num_visible(self) -> int:
        return int(np.count_nonzero(self.visible))


def inside_image(uv: ArrayLike, width: int, height: int) -> Bool:
    """``(N,) bool``: pixel positions inside ``[-0.5, W - 0.5) x [-0.5, H - 0.5)`` (NaN: False)."""
    p = np.asarray(uv, dtype=np.float64)
    u, v = p[:, 0], p[:, 1]
    return (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)


def depth_buffer_visible(
    uv: ArrayLike,
    depth: ArrayLike,
    width: int,
    height: int,
    *,
    radius_px: int = 2,
    tolerance_m: float = 0.3,
    tolerance_rel: float = 0.02,
) -> Bool:
    """``(N,) bool``: points not hidden behind nearer points (all points must be in the image).

    Args:
        uv: ``(N, 2)`` pixel positions inside the image.
        depth: ``(N,)`` positive depths.
        radius_px: each point covers ``(2 r + 1)^2`` pixels of the buffer.
        tolerance_m, tolerance_rel: a point is visible when
            ``depth <= buffer * (1 + tolerance_rel) + tolerance_m``.
    """
    p = np.asarray(uv, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float32)
    if z.size == 0:
        return np.zeros(0, dtype=bool)
    col = np.clip(np.rint(p[:, 0]).astype(np.intp), 0, width - 1)
    row = np.clip(np.rint(p[:, 1]).astype(np.intp), 0, height - 1)
    return _unhidden(
        row, col, (height, width), z, radius=radius_px, tolerance=(tolerance_m, tolerance_rel)
    )


def angular_buffer_visible(
    uv: ArrayLike,
    depth: ArrayLike,
    focal_px: tuple[float, float],
    cell_rad: tuple[float, float],
    *,
    radius_cells: int = 1,
    tolerance_m: float = 0.1,
    tolerance_rel: float = 0.05,
) -> Bool:
    """``(N,) bool``: points not hidden behind nearer points, on a depth buffer whose cells
    are angles, not pixels.

    A cell spans ``cell_rad`` (horizontal, vertical) of the camera's view: a pixel
    position ``u`` falls into cell ``floor((u + 0.5) / (fx * cell_rad[0]))``. With cells
    as large as the LiDAR's angular spacing, a sampled surface fills every cell of its
    outline and the buffer, min-filtered over ``(2 r + 1)^2`` cells, hides what the camera
    sees it cover; since ``u / fx`` does not depend on the image's size, neither does the
    result (the working resolution only changes the pixel positions' rounding).

    Args:
        uv: ``(N, 2)`` pixel positions inside the image.
        depth: ``(N,)`` positive depths.
        focal_px: ``(fx, fy)`` of the image ``uv`` are in.
        cell_rad: the cell's angular size.
        radius_cells: the min-filter's radius in cells.
        tolerance_m, tolerance_rel: visible when
            ``depth <= buffer * (1 + tolerance_rel) + tolerance_m``.
    """
    p = np.asarray(uv, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float32)
    if z.size == 0:
        return np.zeros(0, dtype=bool)
    cw, ch = focal_px[0] * cell_rad[0], focal_px[1] * cell_rad[1]
    col = np.floor((p[:, 0] + 0.5) / cw).astype(np.intp)
    row = np.floor((p[:, 1] + 0.5) / ch).astype(np.intp)
    col -= col.min()
    row -= row.min()
    shape = (int(row.max()) + 1, int(col.max()) + 1)
    return _unhidden(
        row, col, shape, z, radius=radius_cells, tolerance=(tolerance_m, tolerance_rel)
    )


def _unhidden(
    row: Index,
    col: Index,
    shape: tuple[int, int],
    z: F32,
    *,
    radius: int,
    tolerance: tuple[float, float],
) -> Bool:
    """The depth buffer test of both buffers: the nearest depth per cell, min-filtered
    over ``(2 radius + 1)^2`` cells; visible within ``tolerance`` (metres, relative)."""
    height, width = shape
    flat = row * width + col
    buffer = np.full(height * width, np.inf, dtype=np.float32)
    np.minimum.at(buffer, flat, z)
    if radius > 0:
        size = 2 * radius + 1
        kernel = np.ones((size, size), dtype=np.uint8)
        image = cv2.erode(buffer.reshape(height, width), kernel, borderType=cv2.BORDER_REPLICATE)
        buffer = np.asarray(image, dtype=np.float32).ravel()
    nearest = buffer[flat]
    return np.asarray(z <= nearest * (1.0 + tolerance[1]) + tolerance[0])


def project_points(
    camera: CameraModel, points: ArrayLike, config: ProjectionConfig | None = None
) -> Projection:
    """Project camera-frame points ``(N, 3)`` and decide which ones the camera sees."""
    cfg = config or ProjectionConfig()
    uv, depth = camera.project(points)
    in_front = (depth >= cfg.min_depth_m) & (depth <= cfg.max_depth_m)
    in_front &= np.isfinite(uv[:, 0])  # u and v are NaN together
    in_image = in_front & inside_image(uv, camera.width, camera.height)
    visible = in_image.copy()
    if cfg.occlusion:
        idx = np.flatnonzero(in_image)
        visible[idx] = depth_buffer_visible(
            uv[idx],
            depth[idx],
            camera.width,
            camera.height,
            radius_px=cfg.occlusion_radius_px,
            tolerance_m=cfg.occlusion_tolerance_m,
            tolerance_rel=cfg.occlusion_tolerance_rel,
        )
    return Projection(uv, depth, in_front, in_image, visible)
