"""Range images of LiDAR scans for projection-based segmentation (paper Sec. III-B).

An organized scan keeps its driver layout: every ``row_step``-th beam and every
``col_step``-th column (the paper turns the OS0-128's 128x1024 into 64x512). An unorganized
scan is projected by beam angles as in RangeNet++/SalsaNext: the row from the elevation
within the vertical field of view, the column from the azimuth (column 0 looks backwards,
the centre column along +x), and the nearest point wins a pixel.

Both keep the map between points and pixels in both directions, so per-pixel predictions go
back to every point (also the ones subsampling dropped: they take their cell's prediction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.config import RangeImageConfig
from semfuse_cli.geometry.errors import RangeImageError


def point_ranges(xyz: NDArray[np.floating]) -> NDArray[np.floating]:
    """``(...)`` Euclidean norms of ``(..., 3)`` points, in their dtype.

    Per coordinate plane: ``np.linalg.norm(xyz, axis=-1)`` reduces the short last axis
    about 7x slower.
    """
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    out: NDArray[np.floating] = np.sqrt(x * x + y * y + z * z)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class RangeImage:
    """A LiDAR scan as an ``(h, w)`` image.

    Attributes:
        range: ``(h, w) float32`` distance from the sensor origin in metres, 0 where empty.
        xyz: ``(h, w, 3) float32`` point coordinates, 0 where empty.
        intensity: ``(h, w) float32``, 0 where empty.
        mask: ``(h, w) bool``, True where a point fills the pixel.
        pixel_point: ``(h, w) int64`` index of the scan point in each pixel, -1 where empty.
        point_pixel: ``(N,) int64`` flat pixel index (``row * w + col``) of the cell each
            scan point falls in, -1 for invalid points.
    """

    range: NDArray[np.float32]
    xyz: NDArray[np.float32]
    intensity: NDArray[np.float32]
    mask: NDArray[np.bool_]
    pixel_point: NDArray[np.int64]
    point_pixel: NDArray[np.int64]

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.range.shape[0]), int(self.range.shape[1]))

    def to_points(self, values: NDArray[np.generic], fill: float = 0.0) -> NDArray[np.generic]:
        """Per-pixel ``values (h, w, ...)`` gathered back to every scan point ``(N, ...)``.

        Invalid points (``point_pixel == -1``) get ``fill``.
        """
        if values.shape[:2] != self.shape:
            raise RangeImageError(
                f"values of shape {values.shape} do not match the range image {self.shape}."
            )
        flat = values.reshape(self.shape[0] * self.shape[1], *values.shape[2:])
        out = flat[np.maximum(self.point_pixel, 0)]
        out[self.point_pixel < 0] = fill
        return out


def build_range_image(scan: LidarScan, config: RangeImageConfig | None = None) -> RangeImage:
    """The scan's range image: organized layout when it has one, beam angles otherwise.

    Raises:
        RangeImageError: an organized shape that does not match the point count.
    """
    cfg = config or RangeImageConfig()
    if scan.shape is not None:
        rows, cols = scan.shape
        if rows * cols != scan.num_points:
            raise RangeImageError(
                f"scan {scan.frame_id!r} at {scan.stamp_ns} ns says it is organized {rows}x{cols}"
                f" but has {scan.num_points} points; the log decoder got the layout wrong."
            )
        return _organized(scan, rows, cols, cfg)
    return _by_beam_angles(scan, cfg)


def _fill(
    scan: LidarScan, pixel_point: NDArray[np.int64], point_pixel: NDArray[np.int64]
) -> RangeImage:
    h, w = pixel_point.shape
    mask = pixel_point >= 0
    src = pixel_point[mask]
    xyz = np.zeros((h, w, 3), dtype=np.float32)
    xyz[mask] = scan.xyz[src]
    intensity = np.zeros((h, w), dtype=np.float32)
    intensity[mask] = scan.intensity[src]
    rng = point_ranges(xyz).astype(np.float32, copy=False)
    return RangeImage(rng, xyz, intensity, mask, pixel_point, point_pixel)


def _organized(scan: LidarScan, rows: int, cols: int, cfg: RangeImageConfig) -> RangeImage:
    rs, cs = cfg.row_step, cfg.col_step
    w = -(-cols // cs)
    grid = np.arange(rows * cols, dtype=np.int64).reshape(rows, cols)
    pixel_point = grid[::rs, ::cs].copy()
    valid = np.asarray(scan.valid, dtype=bool)
    pixel_point[~valid[pixel_point]] = -1
    r_idx, c_idx = np.divmod(np.arange(rows * cols, dtype=np.int64), cols)
    point_pixel = (r_idx // rs) * w + c_idx // cs
    point_pixel[~valid] = -1
    return _fill(scan, pixel_point, point_pixel)


def _by_beam_angles(scan: LidarScan, cfg: RangeImageConfig) -> RangeImage:
    h, w = cfg.height, cfg.width
    xyz = scan.xyz.astype(np.float64)
    rng = point_ranges(xyz)
    valid = np.asarray(scan.valid, dtype=bool) & (rng > 0.0) & np.isfinite(rng)
    idx = np.flatnonzero(valid)
    point_pixel = np.full(scan.num_points, -1, dtype=np.int64)
    pixel_point = np.full((h, w), -1, dtype=np.int64)
    if idx.size == 0:
        return _fill(scan, pixel_point, point_pixel)
    p, r = xyz[idx], rng[idx]
    elevation = np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0))
    azimuth = np.arctan2(p[:, 1], p[:, 0])
    if cfg.fov_up_deg is not None and cfg.fov_down_deg is not None:
        up, down = np.radians(cfg.fov_up_deg), np.radians(cfg.fov_down_deg)
    else:
        up, down = float(elevation.max()), float(elevation.min())
    span = max(up - down, 1e-9)
    row = np.clip(np.floor((up - elevation) / span * h), 0, h - 1).astype(np.int64)
    col = np.floor(0.5 * (1.0 - azimuth / np.pi) * w).astype(np.int64) % w
    flat = row * w + col
    point_pixel[idx] = flat
    # Nearest point per pixel: sort by pixel, then range; take each pixel's first.
    order = np.lexsort((r, flat))
    sorted_flat = flat[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = sorted_flat[1:] != sorted_flat[:-1]
    pixel_point.ravel()[sorted_flat[first]] = idx[order[first]]
    return _fill(scan, pixel_point, point_pixel)
