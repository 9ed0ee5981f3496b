"""A LiDAR's angular sampling: how far apart its neighbouring returns are, in angle.

The occlusion test (:func:`semfuse_cli.geometry.visibility.angular_buffer_visible`) needs
it: a surface the LiDAR sampled hides what is behind it from a nearby camera over the
angles between its returns, whatever the camera image's resolution. The spacing is
measured on a scan, not taken from a sensor table: each return's nearest neighbours in
(azimuth, elevation) from the sensor origin; the horizontal spacing is the median distance
to the nearest neighbour beside it, the vertical one to the nearest neighbour above or
below (an HDL-64's lasers shift with range, so beam tables would not do for KITTI's
unorganized scans anyway).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import Floats

# Returns nearer than this are left out: their elevation from the origin is bent by the
# lasers' own offsets from it (an HDL-64's are ~0.2 m).
_MIN_RANGE_M = 4.0
_MAX_QUERIES = 20_000
_NEIGHBOURS = 8


@dataclass(frozen=True, slots=True)
class AngularSpacing:
    """Median angle between neighbouring returns: ``horizontal_rad`` along a beam's sweep,
    ``vertical_rad`` between beams."""

    horizontal_rad: float
    vertical_rad: float

    def describe(self) -> str:
        return f"{np.degrees(self.horizontal_rad):.3f} x {np.degrees(self.vertical_rad):.3f} deg"


def angular_spacing(xyz: Floats) -> AngularSpacing | None:
    """The spacing of a scan's returns ``(N, 3)`` (valid ones, sensor frame), or None when
    too few returns lie beyond 4 m to tell."""
    import open3d as o3d  # heavy (its viewer pulls in dash): loaded on first use

    p = np.asarray(xyz, dtype=np.float64)
    r = np.linalg.norm(p, axis=1)
    keep = r > _MIN_RANGE_M
    if np.count_nonzero(keep) < 100:
        return None
    p, r = p[keep], r[keep]
    angles = np.zeros((p.shape[0], 3), dtype=np.float32)
    angles[:, 0] = np.arctan2(p[:, 1], p[:, 0])
    angles[:, 1] = np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0))
    queries = angles[:: max(1, angles.shape[0] // _MAX_QUERIES)]
    search = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor.from_numpy(angles))
    search.knn_index()
    queries = np.ascontiguousarray(queries)
    index, _ = search.knn_search(o3d.core.Tensor.from_numpy(queries), _NEIGHBOURS + 1)
    offsets = angles[index.numpy()[:, 1:]] - queries[:, None, :]
    d_az = np.abs(offsets[..., 0])
    d_az = np.minimum(d_az, 2 * np.pi - d_az)  # across the +-pi seam
    d_el = np.abs(offsets[..., 1])
    beside = np.where(d_az > 2 * d_el, np.hypot(d_az, d_el), np.inf).min(axis=1)
    above = np.where(d_el > 2 * d_az, d_el, np.inf).min(axis=1)
    beside, above = beside[np.isfinite(beside) & (beside > 0)], above[np.isfinite(above)]
    if beside.size < 50 or above.size < 50:
        return None
    return AngularSpacing(float(np.median(beside)), float(np.median(above)))
