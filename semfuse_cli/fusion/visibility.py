"""Which scan points a camera can see: a cheap frustum cull and the depth-image occlusion test.

The offset between LiDAR and camera lets a camera see the LiDAR's background *around* a
nearer object, and points that the LiDAR saw behind a person's silhouette project onto the
person in the image. Two tests keep those points from being painted (beyond the paper):

* the z-buffer of the scan's own points (:func:`semfuse_cli.geometry.depth_buffer_visible`);
* the aligned RGB-D depth image: a point more than ``depth * rel + m`` behind the
  (min-filtered) depth image at its pixel is hidden (:func:`depth_image_visible`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, Bool, Floats, Index
from semfuse_cli.geometry import CameraModel

# The cull cone is widened by this factor so that rounding never drops a visible point.
_CONE_MARGIN = 1.05


def border_rays(camera: CameraModel) -> F64:
    """``(M, 3)`` viewing rays of the image border's outer edge, two per pixel (the edge
    at -0.5 and ``size - 0.5``, OpenCV pixel centres)."""
    w, h = camera.width, camera.height
    us = np.linspace(-0.5, w - 0.5, max(2 * w, 2))
    vs = np.linspace(-0.5, h - 0.5, max(2 * h, 2))
    border = np.concatenate(
        [
            np.column_stack([us, np.full_like(us, -0.5)]),
            np.column_stack([us, np.full_like(us, h - 0.5)]),
            np.column_stack([np.full_like(vs, -0.5), vs]),
            np.column_stack([np.full_like(vs, w - 0.5), vs]),
        ]
    )
    rays: F64 = camera.unproject(border)
    return rays


def frustum_tangents(camera: CameraModel) -> tuple[float, float] | None:
    """``(max |x/z|, max |y/z|)`` over the image border's viewing rays, or None.

    None when some border pixel has no viewing ray in front of the camera (a fisheye
    beyond 90 degrees); then no cull is possible.
    """
    rays = border_rays(camera)
    if not np.all(np.isfinite(rays)) or np.any(rays[:, 2] <= 1e-6):
        return None
    tx = float(np.max(np.abs(rays[:, 0] / rays[:, 2])))
    ty = float(np.max(np.abs(rays[:, 1] / rays[:, 2])))
    return tx * _CONE_MARGIN, ty * _CONE_MARGIN


def frustum_candidates(
    points: F64,
    tangents: tuple[float, float] | None,
    min_depth_m: float,
    max_depth_m: float,
) -> Index:
    """Indices of camera-frame points ``(M, 3)`` that may project into the image.

    A superset of the visible points (the exact test is the camera model's); it only
    saves projecting the scan's points behind and beside the camera. NaN rows are dropped.
    """
    z = points[:, 2]
    keep = (z >= min_depth_m) & (z <= max_depth_m)
    if tangents is not None:
        tx, ty = tangents
        keep &= np.abs(points[:, 0]) <= tx * z
        keep &= np.abs(points[:, 1]) <= ty * z
    return np.flatnonzero(keep)


def depth_image_visible(
    uv: F64,
    depth: F64,
    depth_image: Floats,
    *,
    radius_px: int,
    tolerance_m: float,
    tolerance_rel: float,
) -> Bool:
    """``(M,) bool``: points not hidden behind the depth image.

    Args:
        uv: ``(M, 2)`` pixel positions inside the image.
        depth: ``(M,)`` the points' depths (camera-frame ``z``).
        depth_image: ``(H, W)`` aligned depth in metres; NaN, 0 and negative values are
            missing and hide nothing.
        radius_px: the image is min-filtered over ``(2 r + 1)^2`` pixels first, so the
            background right beside a foreground edge counts as hidden.
        tolerance_m, tolerance_rel: hidden when ``depth > image * (1 + rel) + m``.
    """
    if depth.size == 0:
        return np.zeros(0, dtype=bool)
    img = np.array(depth_image, dtype=np.float32, copy=True)
    # Missing (NaN, <= 0, -inf) -> +inf, with three cheap OpenCV passes.
    cv2.patchNaNs(img, 0.0)
    _, missing = cv2.threshold(img, 0.0, float("inf"), cv2.THRESH_BINARY_INV)
    cv2.max(img, missing, dst=img)
    if radius_px > 0:
        size = 2 * radius_px + 1
        kernel = np.ones((size, size), dtype=np.uint8)
        img = np.asarray(cv2.erode(img, kernel, borderType=cv2.BORDER_REPLICATE))
    h, w = img.shape
    col = np.clip(np.rint(uv[:, 0]).astype(np.intp), 0, w - 1)
    row = np.clip(np.rint(uv[:, 1]).astype(np.intp), 0, h - 1)
    surface = img[row, col].astype(np.float64)
    return np.asarray(depth <= surface * (1.0 + tolerance_rel) + tolerance_m)


def swept_frustum_candidates(
    points: F32,
    transform: F64,
    tangents: tuple[float, float] | None,
    *,
    min_depth_m: float,
    max_depth_m: float,
    slack: F32,
) -> Index:
    """Indices of points that may fall into the camera's cull cone after moving a little.

    The cheap first cull of a scan, before its points are deskewed: ``points`` ``(M, 3)``
    are moved rigidly by ``transform`` (``(4, 4)``, to the camera frame) in float32, and
    a point is kept when some position within ``slack[i]`` metres of it passes
    :func:`frustum_candidates`. With ``slack`` bounding how far deskewing (and the float32
    rounding) can move each point, the result is a superset of what the exact cull keeps
    on the deskewed points: for ``p' = p + d, |d| <= s``, ``|x'| <= t z'`` implies
    ``|x| <= t z + s (1 + t)``.

    Example::

        keep = swept_frustum_candidates(
            xyz, t_cam_lidar, (1.0, 0.6), min_depth_m=0.1, max_depth_m=inf, slack=slack
        )
    """
    m = points.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    pts = np.ascontiguousarray(points, dtype=np.float32).reshape(m, 1, 3)
    cam = cv2.transform(pts, np.asarray(transform, dtype=np.float64)[:3, :])
    x, y, z = (np.asarray(p, dtype=np.float32).reshape(m) for p in cv2.split(cam))
    s = np.asarray(slack, dtype=np.float32)
    keep = z >= np.float32(min_depth_m) - s
    if math.isfinite(max_depth_m):
        keep &= z <= np.float32(max_depth_m) + s
    if tangents is not None:
        for coord, tangent in ((x, tangents[0]), (y, tangents[1])):
            bound = z * np.float32(tangent)
            bound += s * np.float32(1.0 + tangent)
            keep &= np.abs(coord) <= bound
    return np.flatnonzero(keep)
