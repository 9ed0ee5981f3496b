"""Detection boxes on the RGB image's pixels (Eq. 5): RGB boxes directly, thermal boxes
through the aligned depth.

A thermal box lives in thermal pixels. Every RGB pixel with depth is a 3-D point; moved
into the thermal camera (``t_thermal_rgb``, Eq. 1 between the cameras) and projected, it
falls inside the box or not, and its Gaussian weight is the box's at that thermal
position (paper: "the RGB-D depth enables projection from RGB to thermal image"). Pixels
without depth get no thermal evidence. Projecting all 407k pixels through the thermal lens
each frame would cost more than the rest of the image fusion, so a coarse grid (every
``stride``-th pixel) finds the RGB region of each box first and only that region is mapped
exactly. The grid itself goes through OpenCV in float32 (:class:`.warp.RayProjector`, the
thermal lens tabulated; under 0.001 px from the exact model, against a margin of a grid
step) when every box lies on the lens table, else through the exact model; a region may
then differ by a grid step at its edge, the pixels in the box and their weights do not
(tested against the exact grid).

Both kinds of box keep only their depth foreground (:mod:`.foreground`, on the depth image)
when clustering is on; a box with too few depth pixels is fused whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, Bool, Floats, Index
from semfuse_cli.fusion.config import ImageFusionConfig
from semfuse_cli.fusion.detections import Boxes, CompactVotes, box_weights, grid_weights
from semfuse_cli.fusion.foreground import cluster_ranges, foreground_limits, in_ranges
from semfuse_cli.fusion.warp import RayProjector
from semfuse_cli.geometry import CameraModel

Pairs = tuple[Index, Index, F64]


def _empty() -> Pairs:
    return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0)


def _keep_foreground(
    pixel_lists: list[Index], depth_lists: list[F64], cfg: ImageFusionConfig
) -> list[Bool]:
    """Per box, which of its pixels are foreground (all of them when clustering is off)."""
    if not cfg.use_clustering:
        return [np.ones(p.size, dtype=bool) for p in pixel_lists]
    samples: list[F64] = []
    groups: list[Index] = []
    for k, depth in enumerate(depth_lists):
        finite = depth[np.isfinite(depth)]
        step = max(1, math.ceil(finite.size / cfg.cluster_samples))
        picked = finite[::step]
        samples.append(picked)
        groups.append(np.full(picked.size, k, dtype=np.intp))
    sampled = np.concatenate(samples) if samples else np.zeros(0)
    grouped = np.concatenate(groups) if groups else np.zeros(0, dtype=np.intp)
    if cfg.cluster_rule == "per_cluster":
        ranges = cluster_ranges(sampled, grouped, len(depth_lists), cfg)
        return [
            in_ranges(depth, np.zeros(depth.size, dtype=np.intp), [box_ranges])
            for depth, box_ranges in zip(depth_lists, ranges, strict=True)
        ]
    limits = foreground_limits(
        sampled,
        grouped,
        len(depth_lists),
        quantile=cfg.quantile,
        gap_m=cfg.cluster_gap_m,
        gap_rel=cfg.cluster_gap_rel,
        min_points=cfg.cluster_min_points,
    )
    out = []
    for k, depth in enumerate(depth_lists):
        if math.isinf(limits[k]):
            out.append(np.ones(depth.size, dtype=bool))
        else:
            with np.errstate(invalid="ignore"):
                out.append(depth <= limits[k])
    return out


def _pairs(
    pixel_lists: list[Index],
    weight_lists: list[F64],
    depth_lists: list[F64],
    boxes: Boxes,
    cfg: ImageFusionConfig,
) -> Pairs:
    keep = _keep_foreground(pixel_lists, depth_lists, cfg)
    if not pixel_lists:
        return _empty()
    pixels = np.concatenate([p[m] for p, m in zip(pixel_lists, keep, strict=True)])
    weights = np.concatenate([w[m] for w, m in zip(weight_lists, keep, strict=True)])
    classes = np.concatenate(
        [np.full(int(m.sum()), boxes.class_ids[k], dtype=np.intp) for k, m in enumerate(keep)]
    )
    return pixels, classes, weights


def rgb_box_pairs(
    boxes: Boxes, shape: tuple[int, int], depth: F32 | None, cfg: ImageFusionConfig
) -> Pairs:
    """``(pixel (P,), class (P,), weight (P,))`` of RGB boxes on an ``(H, W)`` image.

    Pixels are flat indices ``row * W + col`` whose centres lie inside a box; ``depth`` is
    the cleaned aligned depth (NaN missing), or None (boxes are then fused whole).
    """
    if len(boxes) == 0:
        return _empty()
    h, w = shape
    pixel_lists: list[Index] = []
    weight_lists: list[F64] = []
    depth_lists: list[F64] = []
    for k, (x0, y0, x1, y1) in enumerate(boxes.boxes):  # K boxes, each a vectorized slice
        c0, c1 = max(math.ceil(x0), 0), min(math.floor(x1), w - 1) + 1
        r0, r1 = max(math.ceil(y0), 0), min(math.floor(y1), h - 1) + 1
        cols, rows = np.arange(c0, c1), np.arange(r0, r1)
        pixel_lists.append((rows[:, None] * w + cols[None, :]).ravel())
        weight_lists.append(grid_weights(rows, cols, boxes, k))
        if depth is not None:
            depth_lists.append(depth[r0:r1, c0:c1].astype(np.float64).ravel())
        else:
            depth_lists.append(np.full(rows.size * cols.size, np.nan))
    return _pairs(pixel_lists, weight_lists, depth_lists, boxes, cfg)


class ThermalProjector:
    """Maps RGB pixels with depth into the thermal image (module docstring)."""

    def __init__(
        self, rgb: CameraModel, rays: F32, thermal: CameraModel, stride: int, min_depth_m: float
    ) -> None:
        """``rays``: ``(H, W, 3)`` RGB camera-frame points at unit depth per pixel."""
        self.rays = rays
        self.thermal = thermal
        # One coarse grid step in the RGB image moves about this many thermal pixels.
        self.margin = stride * max(1.0, thermal.fx / rgb.fx) + 1.0
        self.stride = stride
        self.min_depth_m = min_depth_m
        h, w = rays.shape[:2]
        rows, cols = np.arange(0, h, stride), np.arange(0, w, stride)
        self._coarse = (rows[:, None] * w + cols[None, :]).ravel()
        self._coarse_rays = rays.reshape(-1, 3)[self._coarse].astype(np.float64)
        # The coarse grid through OpenCV in float32 (module docstring). Its positions are
        # valid everywhere without distortion (K itself), on the lens table's cover, or
        # nowhere (no table: the exact model instead).
        self._grid = RayProjector(np.ascontiguousarray(rays[::stride, ::stride]), thermal)
        table = self._grid.table
        self._cover = (
            (-math.inf, -math.inf, math.inf, math.inf)
            if table is None
            else (table.cover if table.ok else None)
        )
        self._nan = np.full((rows.size, cols.size), np.nan, dtype=np.float32)

    def _to_thermal(
        self, z: Floats, rays: Floats, t_thermal_rgb: F64
    ) -> tuple[Index | None, F64, F64]:
        """Which of the pixels with depths ``z`` and unit-depth rays ``rays`` have depth in
        front of the thermal camera (indices; None: all), and their thermal positions and
        depths."""
        keep = np.flatnonzero(np.isfinite(z))
        all_kept = keep.size == z.size
        if not all_kept:  # indexing costs more than the test
            z, rays = z[keep], rays[keep]
        points = rays.astype(np.float64) * z[:, None]
        # cv2.transform: a BLAS-free rigid transform, 5x faster than einsum here.
        moved = cv2.transform(points.reshape(-1, 1, 3), t_thermal_rgb[:3, :]).reshape(-1, 3)
        uv, zt = self.thermal.project(moved)
        ok = (zt >= self.min_depth_m) & np.isfinite(uv[:, 0])
        if ok.all():
            return None if all_kept else keep, uv, zt
        return keep[ok], uv[ok], zt[ok]

    def _coarse_grid(self, boxes: Boxes, depth: F32, t_thermal_rgb: F64) -> tuple[F32, F32]:
        """Thermal positions ``u, v`` of the coarse grid's pixels, ``(rows, cols)`` each;
        NaN (or far outside) where a pixel has no depth or is not in front of the camera."""
        cover, m, b = self._cover, self.margin, boxes.boxes
        on_table = cover is not None and (
            b[:, 0].min() - m >= cover[0]
            and b[:, 1].min() - m >= cover[1]
            and b[:, 2].max() + m <= cover[2]
            and b[:, 3].max() + m <= cover[3]
        )
        z = np.ascontiguousarray(depth[:: self.stride, :: self.stride])
        if not on_table:
            u = np.full(z.shape, np.nan, dtype=np.float32)
            v = u.copy()
            keep, exact, _ = self._to_thermal(z.ravel(), self._coarse_rays, t_thermal_rgb)
            at = slice(None) if keep is None else keep
            u.reshape(-1)[at], v.reshape(-1)[at] = exact[:, 0], exact[:, 1]
            return u, v
        u, v, zt = self._grid.project(z, t_thermal_rgb)
        # No depth (NaN) or behind the camera: NaN. Off the table reads OUTSIDE already.
        lost = cv2.bitwise_not(cv2.compare(zt, self.min_depth_m, cv2.CMP_GE))  # type: ignore[call-overload]
        cv2.bitwise_or(lost, cv2.compare(z, z, cv2.CMP_NE), dst=lost)
        for plane in (u, v):
            cv2.copyTo(self._nan, lost, plane)
        return u, v

    def _regions(self, boxes: Boxes, u: F32, v: F32, shape: tuple[int, int]) -> list[_Region]:
        """Each box's RGB region: the bounding rows and columns of the coarse pixels within
        ``margin`` thermal pixels of it, one grid step wider (boxes without any: none)."""
        h, w = shape
        s, margin = self.stride, self.margin
        regions = []
        for k, (x0, y0, x1, y1) in enumerate(boxes.boxes):
            near = cv2.inRange(u, float(x0 - margin), float(x1 + margin))
            cv2.bitwise_and(near, cv2.inRange(v, float(y0 - margin), float(y1 + margin)), dst=near)
            col, row, n_cols, n_rows = cv2.boundingRect(near)
            if n_cols:
                r0, r1 = max(row * s - s, 0), min((row + n_rows - 1) * s + s, h - 1) + 1
                c0, c1 = max(col * s - s, 0), min((col + n_cols - 1) * s + s, w - 1) + 1
                regions.append(_Region(k, slice(r0, r1), slice(c0, c1), w))
        return regions

    def pairs(self, boxes: Boxes, depth: F32, t_thermal_rgb: F64, cfg: ImageFusionConfig) -> Pairs:
        """``(pixel, class, weight)`` of thermal boxes on the RGB image's pixels."""
        if len(boxes) == 0:
            return _empty()
        u, v = self._coarse_grid(boxes, depth, t_thermal_rgb)
        regions = self._regions(boxes, u, v, depth.shape)
        if not regions:
            return _empty()
        # All regions mapped exactly in one call, sliced from the images (no gathers).
        flat = np.concatenate([r.pixels() for r in regions])
        owner = np.concatenate([np.full(r.size, r.box, dtype=np.intp) for r in regions])
        keep, uv, zt = self._to_thermal(
            np.concatenate([depth[r.rows, r.cols].ravel() for r in regions]),
            np.concatenate([self.rays[r.rows, r.cols].reshape(-1, 3) for r in regions]),
            t_thermal_rgb,
        )
        if keep is not None:
            flat, owner = flat[keep], owner[keep]
        bounds = np.searchsorted(owner, np.arange(len(boxes) + 1))
        pixel_lists: list[Index] = []
        weight_lists: list[F64] = []
        depth_lists: list[F64] = []
        for k in range(len(boxes)):
            mine = slice(int(bounds[k]), int(bounds[k + 1]))
            inside, weight = box_weights(uv[mine], boxes, k)
            pixel_lists.append(flat[mine][inside])
            weight_lists.append(weight)
            depth_lists.append(zt[mine][inside])
        return _pairs(pixel_lists, weight_lists, depth_lists, boxes, cfg)


@dataclass(frozen=True, slots=True)
class _Region:
    """Box ``box``'s candidate RGB pixels: ``rows x cols`` of an image ``width`` wide."""

    box: int
    rows: slice
    cols: slice
    width: int

    @property
    def size(self) -> int:
        return int((self.rows.stop - self.rows.start) * (self.cols.stop - self.cols.start))

    def pixels(self) -> Index:
        """``(size,)`` flat pixel indices, row by row."""
        r = np.arange(self.rows.start, self.rows.stop, dtype=np.intp)
        c = np.arange(self.cols.start, self.cols.stop, dtype=np.intp)
        flat: Index = (r[:, None] * self.width + c[None, :]).ravel()
        return flat


@dataclass(frozen=True, slots=True, eq=False)
class PixelVotes:
    """Combined detection evidence on image pixels, as :func:`~.detections.combine_votes`.

    Only what Eq. 5 needs on class planes: the weight ``W`` and, per class with a vote,
    ``W c_det[:, k]`` (float32). The sums are the same ``bincount`` sums, so the values
    equal ``combine_votes``'s; only the full ``(T, C)`` ``c_det`` is never formed.

    Attributes:
        targets: ``(T,) intp`` sorted distinct pixels.
        weight: ``(T,) float32`` ``W = 1 - prod(1 - w_k)``.
        adds: ``(class, (T,) float32 W c_det[:, class])`` for the classes with a vote.
    """

    targets: Index
    weight: F32
    adds: tuple[tuple[int, F32], ...]


def combine_pixel_votes(
    compact: CompactVotes | None, *, num_classes: int, label_smoothing: float = 0.0
) -> PixelVotes:
    """:func:`~.detections.combine_votes` for pixels, without the ``(T, C)`` class table:
    the votes of :func:`~.detections.compact_votes` (None: no pair has a weight)."""
    if compact is None:
        return PixelVotes(np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.float32), ())
    weight = compact.weight.astype(np.float32)
    shares = compact.shares(num_classes, label_smoothing)
    adds = tuple((cls, weight * share.astype(np.float32)) for cls, share in shares)
    return PixelVotes(compact.touched, weight, adds)
