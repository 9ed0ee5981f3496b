"""Voxel indices and their packing into one ``uint64`` key per voxel.

Voxel index = ``floor(xyz / voxel_size)`` with the grid origin at ``(0, 0, 0)``, the
convention of the annotated ground-truth maps. Packing the three indices into one integer
lets numpy sort, compare and hash voxels as scalars. x and y get 24 bits, z 16 bits: at the
default 0.25 m that spans ±2,097 km horizontally and ±8.2 km vertically around the origin.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_BITS_XY = 24
_BITS_Z = 16
_OFFSET = np.array([1 << (_BITS_XY - 1), 1 << (_BITS_XY - 1), 1 << (_BITS_Z - 1)], np.int64)
_SHIFT = (np.uint64(_BITS_XY + _BITS_Z), np.uint64(_BITS_Z))
#: Smallest and largest representable voxel index per axis (inclusive).
INDEX_MIN = -_OFFSET
INDEX_MAX = _OFFSET - 1


class ExtentError(ValueError):
    """Some points lie outside the representable voxel index range."""

    def __init__(self, outside: NDArray[np.bool_]) -> None:
        super().__init__(f"{int(outside.sum())} points outside the voxel index range")
        self.outside = outside


def pack_coords(coords: NDArray[np.float32], voxel_size: float) -> NDArray[np.uint64]:
    """Packed voxel keys ``(N,) uint64`` of class-major coordinates ``(3, N)``.

    Working on the ``(3, N)`` layout keeps every pass contiguous (three times faster than on
    ``(N, 3)``).

    Raises:
        ExtentError: a point's voxel index does not fit the key.
    """
    q: NDArray[np.float64] = np.empty(coords.shape, dtype=np.float64)
    np.divide(coords, float(voxel_size), out=q)
    np.floor(q, out=q)
    if q.size and ((q.min(axis=1) < INDEX_MIN).any() or (q.max(axis=1) > INDEX_MAX).any()):
        outside: NDArray[np.bool_] = np.any(
            (q < INDEX_MIN[:, None]) | (q > INDEX_MAX[:, None]), axis=0
        )
        raise ExtentError(outside)
    shifted = q.astype(np.int64)
    shifted += _OFFSET[:, None]
    u = shifted.view(np.uint64)
    keys: NDArray[np.uint64] = u[0] << _SHIFT[0]
    keys |= u[1] << _SHIFT[1]
    keys |= u[2]
    return keys


def voxel_indices_within(
    points: NDArray[np.floating], voxel_size: float
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Voxel indices ``(N, 3) int64`` and whether each fits the key ``(N,) bool``.

    Non-finite or out-of-range points get index 0 and ``False``.
    """
    q = np.floor(np.divide(points, float(voxel_size), dtype=np.float64))
    ok = np.all((q >= INDEX_MIN) & (q <= INDEX_MAX), axis=1)  # False for NaN too
    q[~ok] = 0.0
    return q.astype(np.int64), ok


def pack(idx: NDArray[np.int64]) -> NDArray[np.uint64]:
    """Pack ``(N, 3) int64`` voxel indices (all in range) into ``(N,) uint64`` keys.

    The key order is lexicographic in (x, y, z), so sorted keys give a deterministic
    voxel order.
    """
    u = (np.asarray(idx, dtype=np.int64) + _OFFSET).astype(np.uint64)
    keys: NDArray[np.uint64] = (u[:, 0] << _SHIFT[0]) | (u[:, 1] << _SHIFT[1]) | u[:, 2]
    return keys


def unpack(keys: NDArray[np.uint64]) -> NDArray[np.int32]:
    """Inverse of :func:`pack`: ``(N,) uint64`` keys to ``(N, 3) int32`` voxel indices."""
    k = np.asarray(keys, dtype=np.uint64)
    x = (k >> _SHIFT[0]).astype(np.int64)
    y = ((k >> _SHIFT[1]) & np.uint64((1 << _BITS_XY) - 1)).astype(np.int64)
    z = (k & np.uint64((1 << _BITS_Z) - 1)).astype(np.int64)
    return (np.stack([x, y, z], axis=1) - _OFFSET).astype(np.int32)
