"""LiDAR scans as the range images projection-based networks (SalsaNext, RangeNet++) read.

Two constructions (:func:`build_range_image` picks one):

* **Organized scans** ``(H, W)`` whose size is a multiple of the network input ``(h, w)``
  are subsampled by taking every ``H / h``-th row and ``W / w``-th column (the paper's 2x
  subsampling of the OS0-128: 128 x 1024 -> 64 x 512). Scan point ``(r, c)`` sits at the
  continuous image position ``(r * h / H, c * w / W)``.
* **Unorganized scans** (or organized ones of another size) are projected spherically as in
  RangeNet++: column ``u = (1 - atan2(y, x) / pi) / 2 * w`` (azimuth), row from the beam
  index when the scan has a ``ring`` field (``v = (rank + 1/2) * h / R`` for ``R`` beams,
  beams ordered top to bottom by their mean elevation) or else from the elevation,
  ``v = (fov_up - pitch) / (fov_up - fov_down) * h``. A pixel holds the closest point that
  falls into it; the others are kept for back-projection.

Positions are continuous with pixel centres at integers (``point_row``, ``point_col``), so
back-projection (``lidar_input.backproject_scores``) can look at the pixels around every
point, including those the subsampling or a closer point displaced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, F64, I64, U16, Bool, Floats
from semfuse_cli.frames import LidarScan


def point_ranges(xyz: Floats) -> Floats:
    """``(...)`` Euclidean norms of ``(..., 3)`` points, in their dtype.

    Per coordinate plane: ``np.linalg.norm(xyz, axis=-1)`` reduces the short last axis
    about 7x slower.
    """
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    out: Floats = np.sqrt(x * x + y * y + z * z)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class RangeImage:
    """A scan on an ``h x w`` grid.

    Attributes:
        range: ``(h, w) float32`` metres, 0 in empty pixels.
        xyz: ``(h, w, 3) float32`` sensor-frame coordinates, 0 in empty pixels.
        intensity: ``(h, w) float32``, 0 in empty pixels.
        valid: ``(h, w) bool``, True where a point landed.
        point_index: ``(h, w) int64`` index of that point in the scan, -1 where empty.
        point_row: ``(N,) float32`` continuous row of every scan point (pixel centres at
            integers), NaN for invalid points.
        point_col: ``(N,) float32`` continuous column, NaN for invalid points.
        point_range: ``(N,) float32`` range of every scan point (0 for invalid ones).
        wraps: True when the columns cover 360 degrees, so column ``w`` is column 0.
    """

    range: F32
    xyz: F32
    intensity: F32
    valid: Bool
    point_index: I64
    point_row: F32
    point_col: F32
    point_range: F32
    wraps: bool = True

    @property
    def height(self) -> int:
        return int(self.range.shape[0])

    @property
    def width(self) -> int:
        return int(self.range.shape[1])

    @property
    def num_points(self) -> int:
        return int(self.point_row.shape[0])


def build_range_image(
    scan: LidarScan,
    height: int,
    width: int,
    fov_up_deg: float | None = None,
    fov_down_deg: float | None = None,
) -> RangeImage:
    """The ``height x width`` range image of a scan (see the module doc for the rules).

    Args:
        scan: the scan; invalid points keep their slot but are not placed.
        height: rows of the network input.
        width: columns of the network input.
        fov_up_deg: top of the vertical field of view for elevation binning (unorganized
            scans without ``ring``); None uses the scan's highest point.
        fov_down_deg: bottom of it; None uses the scan's lowest point.
    """
    if scan.shape is not None and scan.shape[0] % height == 0 and scan.shape[1] % width == 0:
        return _subsample_organized(scan, height, width)
    return _project(scan, height, width, fov_up_deg, fov_down_deg)


@dataclass(frozen=True, slots=True, eq=False)
class _ScanPoints:
    """``ok (N,) bool``: valid with a finite, positive range; ``rng (N,) float32``: range,
    0 where not ok."""

    ok: Bool
    rng: F32

    @classmethod
    def of(cls, scan: LidarScan) -> _ScanPoints:
        rng = point_ranges(scan.xyz).astype(np.float32, copy=False)
        ok = scan.valid & np.isfinite(rng) & (rng > 0)
        return cls(ok, np.where(ok, rng, np.float32(0.0)).astype(np.float32))


def _subsample_organized(scan: LidarScan, height: int, width: int) -> RangeImage:
    assert scan.shape is not None
    rows_full, cols_full = scan.shape
    step_r, step_c = rows_full // height, cols_full // width
    points = _ScanPoints.of(scan)
    grid = np.arange(scan.num_points, dtype=np.int64).reshape(rows_full, cols_full)
    kept = grid[::step_r, ::step_c]
    point_row = np.repeat(np.arange(rows_full, dtype=np.float32) / step_r, cols_full)
    point_col = np.tile(np.arange(cols_full, dtype=np.float32) / step_c, rows_full)
    return _assemble(scan, points, np.where(points.ok[kept], kept, -1), point_row, point_col)


def _assemble(
    scan: LidarScan,
    points: _ScanPoints,
    point_index: I64,
    point_row: NDArray[np.floating[Any]],
    point_col: NDArray[np.floating[Any]],
) -> RangeImage:
    """The range image whose pixels show ``point_index`` (-1 empty), with every scan
    point's continuous position."""
    ok, rng = points.ok, points.rng
    xyz, reflect, ranges = scan.xyz, scan.intensity, rng
    if scan.num_points == 0:  # an empty scan: one dummy point for the (empty) pixels to index
        xyz = np.zeros((1, 3), np.float32)
        reflect = ranges = np.zeros(1, np.float32)
    valid = point_index >= 0
    safe = np.where(valid, point_index, 0)
    image_xyz = np.where(valid[..., None], xyz[safe], np.float32(0.0)).astype(np.float32)
    intensity = np.where(valid, reflect[safe], np.float32(0.0)).astype(np.float32)
    image_range = np.where(valid, ranges[safe], np.float32(0.0)).astype(np.float32)
    nan = np.float32(np.nan)
    return RangeImage(
        range=image_range,
        xyz=image_xyz,
        intensity=intensity,
        valid=valid,
        point_index=point_index.astype(np.int64),
        point_row=np.where(ok, point_row, nan).astype(np.float32),
        point_col=np.where(ok, point_col, nan).astype(np.float32),
        point_range=rng,
    )


def _beam_rows(ring: U16, pitch: F64, ok: Bool, height: int) -> F64:
    """Continuous image row ``v`` from beam indices, beams ordered top to bottom."""
    beams = int(ring[ok].max()) + 1
    counts = np.bincount(ring[ok], minlength=beams)
    sums = np.bincount(ring[ok], weights=pitch[ok], minlength=beams)
    present = counts > 0
    mean_pitch = sums[present] / counts[present]
    ids = np.flatnonzero(present)
    # Drivers disagree on whether beam 0 is the top (Ouster) or the bottom (many Velodyne
    # drivers); the sign of the pitch-vs-index slope tells which.
    top_first = len(ids) < 2 or np.polyfit(ids, mean_pitch, 1)[0] <= 0
    rank = ring.astype(np.float64) if top_first else (beams - 1 - ring.astype(np.float64))
    return (rank + 0.5) * height / beams


def _project(
    scan: LidarScan, height: int, width: int, fov_up_deg: float | None, fov_down_deg: float | None
) -> RangeImage:
    points = _ScanPoints.of(scan)
    ok, rng = points.ok, points.rng
    if not ok.any():
        nowhere = np.full(scan.num_points, np.nan, dtype=np.float32)
        return _assemble(scan, points, np.full((height, width), -1, np.int64), nowhere, nowhere)
    x, y, z = (scan.xyz[:, i].astype(np.float64) for i in range(3))
    safe_range = np.where(ok, rng, 1.0).astype(np.float64)
    pitch = np.arcsin(np.clip(z / safe_range, -1.0, 1.0))
    u = 0.5 * (1.0 - np.arctan2(y, x) / math.pi) * width
    if scan.ring is not None:
        v = _beam_rows(scan.ring, pitch, ok, height)
    else:
        up = math.radians(fov_up_deg) if fov_up_deg is not None else float(pitch[ok].max())
        down = math.radians(fov_down_deg) if fov_down_deg is not None else float(pitch[ok].min())
        span = up - down if up > down else 1.0
        v = (up - pitch) / span * height
    cols = np.floor(u).astype(np.int64) % width
    rows = np.clip(np.floor(v).astype(np.int64), 0, height - 1)
    # The closest point wins a pixel: sort by (pixel, range) and keep each pixel's first.
    candidates = np.flatnonzero(ok)
    pixel = rows[candidates] * width + cols[candidates]
    order = np.lexsort((rng[candidates], pixel))
    pixel_sorted = pixel[order]
    first = np.ones(order.shape[0], dtype=bool)
    first[1:] = pixel_sorted[1:] != pixel_sorted[:-1]
    index = np.full(height * width, -1, dtype=np.int64)
    index[pixel_sorted[first]] = candidates[order[first]]
    return _assemble(scan, points, index.reshape(height, width), v - 0.5, u - 0.5)
