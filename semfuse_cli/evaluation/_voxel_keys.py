"""Voxel indices packed into one sortable ``int64`` per point (21 bits per axis)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

BITS = 21
#: Voxel indices must lie in ``[-OFFSET, OFFSET)`` on every axis (about +-262 km at 0.25 m).
OFFSET = 1 << (BITS - 1)
_MASK = (1 << BITS) - 1


def voxel_indices(
    xyz: NDArray[np.floating], voxel_size: float, origin: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Integer voxel index ``floor((xyz - origin) / voxel_size)`` of each point.

    Computed in float64, so a float32 coordinate exactly on a boundary belongs to the voxel
    above it (``floor`` is inclusive below, exclusive above), also for negative coordinates.

    Returns:
        ``(N, 3) int64`` indices (0 where invalid) and ``(N,) bool`` validity: the point is
        finite and its index is within the packable range.
    """
    scaled = np.array(xyz, dtype=np.float64)  # a copy, worked on in place
    scaled -= origin
    scaled /= voxel_size
    np.floor(scaled, out=scaled)
    # NaN fails both comparisons, so this also rejects non-finite points.
    inside = (scaled >= -OFFSET) & (scaled < OFFSET)
    valid = inside[:, 0] & inside[:, 1] & inside[:, 2]
    scaled[~valid] = 0.0
    return scaled.astype(np.int64), valid


def pack(indices: NDArray[np.int64]) -> NDArray[np.int64]:
    """One ``int64`` per ``(N, 3)`` index row, ordered by x, then y, then z (in range only)."""
    shifted = indices + OFFSET
    return (shifted[:, 0] << (2 * BITS)) | (shifted[:, 1] << BITS) | shifted[:, 2]


def unpack(keys: NDArray[np.int64]) -> NDArray[np.int64]:
    """The ``(N, 3) int64`` voxel indices of packed keys (the inverse of :func:`pack`)."""
    return (
        np.stack([(keys >> (2 * BITS)) & _MASK, (keys >> BITS) & _MASK, keys & _MASK], axis=1)
        - OFFSET
    )
