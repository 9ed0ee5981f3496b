"""A scan's way into the voxel map: its checks, its voxels and its per-voxel observation.

Everything here runs before the map is written to, so a scan that fails leaves the map as
it was.
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32, F64
from semfuse_cli.mapping import _keys, _planes
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import MapConfigError, MapInputError

#: Labels are exported as ``uint8``.
MAX_CLASSES = 256


def checked_num_classes(num_classes: object) -> int:
    """``num_classes`` as an ``int`` in ``[2, MAX_CLASSES]``."""
    if isinstance(num_classes, bool) or not isinstance(num_classes, int | np.integer):
        raise MapConfigError(f"num_classes must be an integer, got {num_classes!r}.")
    if not 2 <= int(num_classes) <= MAX_CLASSES:
        raise MapConfigError(
            f"num_classes must lie in [2, {MAX_CLASSES}] (labels are stored as uint8), "
            f"got {num_classes}."
        )
    return int(num_classes)


def checked_scan(
    points: F32, scores: F32, stamp_ns: int, num_classes: int, last_stamp_ns: int | None
) -> tuple[F32, F32]:
    """The scan's finite points and their scores, as float32, once shapes, types and the
    stamp (not before ``last_stamp_ns``) are checked."""
    points = np.asarray(points)
    scores = np.asarray(scores)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MapInputError(
            f"points_map must have shape (N, 3), got {points.shape}; pass the scan's xyz "
            "in the map frame."
        )
    expected = (points.shape[0], num_classes)
    if scores.shape != expected:
        raise MapInputError(
            f"scores must have shape {expected} (one {num_classes}-class score "
            f"vector per point), got {scores.shape}."
        )
    if not (np.issubdtype(points.dtype, np.floating) and np.issubdtype(scores.dtype, np.floating)):
        raise MapInputError(
            f"points_map and scores must be floating point, got {points.dtype} and {scores.dtype}."
        )
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int | np.integer):
        raise MapInputError(f"stamp_ns must be an int of nanoseconds, got {stamp_ns!r}.")
    if last_stamp_ns is not None and int(stamp_ns) < last_stamp_ns:
        raise MapInputError(
            f"scan stamp {int(stamp_ns)} ns precedes the last integrated scan "
            f"({last_stamp_ns} ns); integrate scans in time order, or build separate "
            "maps and merge them with merge_maps()."
        )
    points = points.astype(np.float32, copy=False)
    scores = scores.astype(np.float32, copy=False)
    if not np.isfinite(points).all():  # one flat pass; the row mask only when needed
        finite = np.isfinite(points).all(axis=1)
        points, scores = points[finite], scores[finite]
    return points, scores


def voxel_runs(coords: F32, voxel_size: float) -> _keys.VoxelRuns:
    """The scan's voxels in key order, with a run id per point and counts."""
    try:
        return _keys.voxel_runs(coords, voxel_size)
    except _keys.ExtentError as err:
        example = coords[:, err.outside][:, 0]
        raise MapInputError(
            f"{int(err.outside.sum())} points lie beyond the map's extent (voxel index "
            f"range {_keys.INDEX_MIN.tolist()}..{_keys.INDEX_MAX.tolist()} at "
            f"{voxel_size} m), e.g. {example.tolist()}; express the points in "
            "a local map frame or use larger voxels."
        ) from err


def merge_points(scores: F32, voxels: _keys.VoxelRuns, num_classes: int, config: MapConfig) -> F32:
    """Per-voxel normalised log-likelihood of this scan, class-major ``(C, U)``."""
    count = voxels.counts.shape[0]
    # Class-major log-scores (Eq. 7-8): contiguous weights for bincount, whole rows for
    # the normalisation.
    logs = _planes.transpose(_planes.clamped_log(scores, config.min_probability))
    merged = np.empty((num_classes, count), dtype=np.float32)
    for c in range(num_classes):  # a loop over classes, not points
        # bincount accumulates each class in float64.
        merged[c] = np.bincount(voxels.run, weights=logs[c], minlength=count)
    if config.point_fusion == "mean":
        merged /= voxels.counts.astype(np.float32)
    return _planes.log_normalize_planes(merged)


def coordinate_sums(coords: F32, voxels: _keys.VoxelRuns) -> F64:
    """``(3, U) float64`` sums of the coordinates ``(3, N)`` of each voxel's points."""
    count = voxels.counts.shape[0]
    xyz_sum = np.empty((3, count), dtype=np.float64)
    for axis in range(3):  # bincount accumulates in float64
        xyz_sum[axis] = np.bincount(voxels.run, weights=coords[axis], minlength=count)
    return xyz_sum
