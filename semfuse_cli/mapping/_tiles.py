"""Tiles: cubes of ``T x T x T`` voxels, the unit in which a map moves between memory and disk.

Tile index = ``floor(voxel index / T)`` per axis, so tile ``(0, 0, 0)`` starts at the grid
origin. Tile indices are packed into one ``uint64`` code with the voxel-key packing
(:func:`semfuse_cli.mapping._keys.pack_columns`): codes sort like the indices,
lexicographically in (x, y, z).
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F64, I64, U64
from semfuse_cli.mapping import _keys

#: Keys per chunk in :func:`tile_codes` (its temporaries are 24 B per key).
_CHUNK = 1 << 18


def tile_codes(keys: U64, tile_voxels: int) -> U64:
    """``(V,) uint64`` tile code of each packed voxel key."""
    out = np.empty(keys.shape[0], dtype=np.uint64)
    for begin in range(0, keys.shape[0], _CHUNK):  # chunks bound the temporaries
        idx = _keys.unpack_columns(keys[begin : begin + _CHUNK])
        np.floor_divide(idx, tile_voxels, out=idx)
        out[begin : begin + idx.shape[1]] = _keys.pack_columns(idx)
    return out


def tile_indices(codes: U64) -> I64:
    """``(K, 3) int64`` tile indices of tile codes."""
    return np.ascontiguousarray(_keys.unpack_columns(codes).T)


def codes_of_indices(indices: I64) -> U64:
    """``(K,) uint64`` codes of ``(K, 3)`` tile indices."""
    return _keys.pack_columns(np.ascontiguousarray(np.asarray(indices, dtype=np.int64).T))


def codes_in_box(low: I64, high: I64, tile_voxels: int) -> U64:
    """Sorted codes of every tile that meets the voxel index box ``low..high`` (inclusive)."""
    first, last = low // tile_voxels, high // tile_voxels
    axes = [np.arange(a, b + 1, dtype=np.int64) for a, b in zip(first, last, strict=True)]
    grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    return _keys.pack_columns(grid)


def distances(codes: U64, point: F64, tile_edge_m: float) -> F64:
    """``(K,)`` distance in metres from ``point`` (3,) to the nearest point of each tile."""
    corner = _keys.unpack_columns(codes).astype(np.float64) * tile_edge_m  # (3, K)
    below = np.maximum(corner - point[:, None], 0.0)
    above = np.maximum(point[:, None] - (corner + tile_edge_m), 0.0)
    gap = below + above
    out: F64 = np.sqrt((gap * gap).sum(axis=0))
    return out


def file_name(index: I64 | tuple[int, int, int]) -> str:
    """``<ix>_<iy>_<iz>.npz``, the file of one spilled tile."""
    ix, iy, iz = (int(v) for v in index)
    return f"{ix}_{iy}_{iz}.npz"
