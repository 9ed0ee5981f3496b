"""Voxel indices and their packing into one ``uint64`` key per voxel.

Voxel index = ``floor(xyz / voxel_size)`` with the grid origin at ``(0, 0, 0)``, the
convention of the annotated ground-truth maps. Packing the three indices into one integer
lets numpy sort, compare and hash voxels as scalars. x and y get 24 bits, z 16 bits: at the
default 0.25 m that spans ±2,097 km horizontally and ±8.2 km vertically around the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, I32, I64, U64, Bool, Floats

_BITS_XY = 24
_BITS_Z = 16
_OFFSET = np.array([1 << (_BITS_XY - 1), 1 << (_BITS_XY - 1), 1 << (_BITS_Z - 1)], np.int64)
_SHIFT = (np.uint64(_BITS_XY + _BITS_Z), np.uint64(_BITS_Z))
#: Smallest and largest representable voxel index per axis (inclusive).
INDEX_MIN = -_OFFSET
INDEX_MAX = _OFFSET - 1


class ExtentError(ValueError):
    """Some points lie outside the representable voxel index range."""

    def __init__(self, outside: Bool) -> None:
        super().__init__(f"{int(outside.sum())} points outside the voxel index range")
        self.outside = outside


@dataclass(frozen=True, slots=True, eq=False)
class VoxelRuns:
    """A scan's points grouped by voxel.

    Attributes:
        keys: ``(U,) uint64`` packed keys of the scan's distinct voxels, ascending.
        run: ``(N,) int64`` per point, the position of its voxel in ``keys``.
        counts: ``(U,) int64`` points per voxel.
        low, high: ``(3,) int64`` smallest and largest voxel index per axis (zeros when
            the scan has no points).
    """

    keys: U64
    run: I64
    counts: I64
    low: I64
    high: I64


def pack_coords(coords: F32, voxel_size: float) -> U64:
    """Packed voxel keys ``(N,) uint64`` of class-major coordinates ``(3, N)``.

    Working on the ``(3, N)`` layout keeps every pass contiguous (three times faster than on
    ``(N, 3)``).

    Raises:
        ExtentError: a point's voxel index does not fit the key.
    """
    return _pack_columns(_floor_indices(coords, voxel_size)[0].astype(np.int64))


def voxel_runs(coords: F32, voxel_size: float) -> VoxelRuns:
    """Group the points of class-major coordinates ``(3, N)`` by voxel, in key order.

    A scan spans few voxels per axis, so its voxel indices relative to the scan's corner fit
    in a few dozen bits, with room for the point number below them: one ``np.sort`` of those
    composite keys orders the points by voxel (about twice as fast as an ``argsort`` of the
    packed keys). Scans too large for that fall back to the ``argsort``.

    Raises:
        ExtentError: a point's voxel index does not fit the key.
    """
    q, low, high = _floor_indices(coords, voxel_size)
    n = q.shape[1]
    bounds = low.astype(np.int64), high.astype(np.int64)
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return VoxelRuns(np.zeros(0, dtype=np.uint64), empty, empty, *bounds)
    bits = [int(span).bit_length() for span in (high - low).astype(np.int64).tolist()]
    point_bits = (n - 1).bit_length()
    local = sum(bits) + point_bits <= 64
    if local:
        # Fields from the top: x, y, z relative to the scan's corner, then the point number,
        # so the order is the packed keys' (lexicographic in x, y, z), ties by point.
        q -= low[:, None]
        rel = q.astype(np.uint64)
        rel[0] <<= np.uint64(bits[1] + bits[2] + point_bits)
        rel[1] <<= np.uint64(bits[2] + point_bits)
        rel[2] <<= np.uint64(point_bits)
        composite = rel[0] | rel[1]
        composite |= rel[2]
        composite |= np.arange(n, dtype=np.uint64)
        composite.sort()
        order = (composite & np.uint64((1 << point_bits) - 1)).view(np.int64)
        codes = composite >> np.uint64(point_bits)  # the local voxel code of each point
    else:
        codes = _pack_columns(q.astype(np.int64))
        order = np.argsort(codes, kind="stable")
        codes = codes[order]
    is_start = np.empty(n, dtype=np.bool_)
    is_start[0] = True
    np.not_equal(codes[1:], codes[:-1], out=is_start[1:])
    starts = np.flatnonzero(is_start)
    voxel = np.cumsum(is_start, dtype=np.int64)
    voxel -= 1
    run = np.empty(n, dtype=np.int64)
    run[order] = voxel
    counts = np.diff(starts, append=n)
    keys = codes[starts]
    if local:  # decode the local codes back into packed keys
        fields = np.empty((3, keys.shape[0]), dtype=np.uint64)
        np.right_shift(keys, np.uint64(bits[1] + bits[2]), out=fields[0])
        np.right_shift(keys, np.uint64(bits[2]), out=fields[1])
        fields[1] &= np.uint64((1 << bits[1]) - 1)
        np.bitwise_and(keys, np.uint64((1 << bits[2]) - 1), out=fields[2])
        keys = _pack_columns(fields.view(np.int64) + bounds[0][:, None])
    return VoxelRuns(keys, run, counts, *bounds)


def _floor_indices(coords: F32, voxel_size: float) -> tuple[F64, F64, F64]:
    """Voxel indices ``(3, N)`` of class-major coordinates as (integral) float64, checked
    against the key, and their smallest and largest value per axis ``(3,)`` (zeros when
    ``N = 0``)."""
    q: F64 = np.empty(coords.shape, dtype=np.float64)
    np.divide(coords, float(voxel_size), out=q)
    np.floor(q, out=q)
    if not q.size:
        zero = np.zeros(3, dtype=np.float64)
        return q, zero, zero
    low, high = q.min(axis=1), q.max(axis=1)
    if (low < INDEX_MIN).any() or (high > INDEX_MAX).any():
        outside: Bool = np.any((q < INDEX_MIN[:, None]) | (q > INDEX_MAX[:, None]), axis=0)
        raise ExtentError(outside)
    return q, low, high


def _pack_columns(idx: I64) -> U64:
    """Packed keys ``(N,) uint64`` of in-range voxel indices ``(3, N) int64``."""
    u = (idx + _OFFSET[:, None]).view(np.uint64)
    keys: U64 = u[0] << _SHIFT[0]
    keys |= u[1] << _SHIFT[1]
    keys |= u[2]
    return keys


def voxel_indices_within(
    points: Floats,
    voxel_size: float,
    origin: F64 | None = None,
) -> tuple[I64, Bool]:
    """Voxel indices ``floor((points - origin) / voxel_size)`` ``(N, 3) int64`` and whether
    each fits the key ``(N,) bool``.

    Computed in float64, so a float32 coordinate exactly on a boundary belongs to the voxel
    above it, also for negative coordinates. ``origin``: the corner of voxel ``(0, 0, 0)``
    (default the origin). Non-finite or out-of-range points get index 0 and ``False``.
    """
    if origin is None:
        q = np.floor(np.divide(points, float(voxel_size), dtype=np.float64))
    else:
        q = np.array(points, dtype=np.float64)  # a copy, worked on in place
        q -= origin
        q /= float(voxel_size)
        np.floor(q, out=q)
    ok = np.all((q >= INDEX_MIN) & (q <= INDEX_MAX), axis=1)  # False for NaN too
    q[~ok] = 0.0
    return q.astype(np.int64), ok


def pack(idx: I64) -> U64:
    """Pack ``(N, 3) int64`` voxel indices (all in range) into ``(N,) uint64`` keys.

    The key order is lexicographic in (x, y, z), so sorted keys give a deterministic
    voxel order.
    """
    u = (np.asarray(idx, dtype=np.int64) + _OFFSET).astype(np.uint64)
    keys: U64 = (u[:, 0] << _SHIFT[0]) | (u[:, 1] << _SHIFT[1]) | u[:, 2]
    return keys


def pack_columns(idx: I64) -> U64:
    """Pack ``(3, N) int64`` voxel indices (all in range) into ``(N,) uint64`` keys."""
    return _pack_columns(np.asarray(idx, dtype=np.int64))


def unpack_columns(keys: U64) -> I64:
    """Inverse of :func:`pack_columns`: ``(N,) uint64`` keys to ``(3, N) int64`` indices."""
    k = np.asarray(keys, dtype=np.uint64)
    out = np.empty((3, k.shape[0]), dtype=np.uint64)
    np.right_shift(k, _SHIFT[0], out=out[0])
    np.right_shift(k, _SHIFT[1], out=out[1])
    out[1] &= np.uint64((1 << _BITS_XY) - 1)
    np.bitwise_and(k, np.uint64((1 << _BITS_Z) - 1), out=out[2])
    idx = out.view(np.int64)
    idx -= _OFFSET[:, None]
    return idx


def unpack(keys: U64) -> I32:
    """Inverse of :func:`pack`: ``(N,) uint64`` keys to ``(N, 3) int32`` voxel indices."""
    k = np.asarray(keys, dtype=np.uint64)
    x = (k >> _SHIFT[0]).astype(np.int64)
    y = ((k >> _SHIFT[1]) & np.uint64((1 << _BITS_XY) - 1)).astype(np.int64)
    z = (k & np.uint64((1 << _BITS_Z) - 1)).astype(np.int64)
    cells: I32 = (np.stack([x, y, z], axis=1) - _OFFSET).astype(np.int32)
    return cells
