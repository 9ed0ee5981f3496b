"""Per-voxel state as growable structure-of-arrays rows (one row per voxel).

Rows are appended and never move, so the hash index maps a key to a fixed row. Columns a
configuration does not keep have a zero-width row shape and cost nothing. Capacity grows
by an eighth of itself with ``ndarray.resize``: ``realloc`` remaps the pages instead of
copying them, so growth costs only the zero-fill of the new rows, and small steps keep the
unused capacity (and so the map's memory) within 12.5 % of what is needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import I64, Ints
from semfuse_cli.mapping.config import MapConfig

_COMPACT_ROWS = 1 << 16


@dataclass(frozen=True, slots=True)
class Column:
    """One per-voxel column: its row shape and dtype, and what it means."""

    name: str
    row_shape: tuple[int, ...]
    dtype: np.dtype[Any]
    doc: str


def columns(num_classes: int, config: MapConfig) -> tuple[Column, ...]:
    """The per-voxel columns a map with this configuration keeps."""
    long_c = num_classes if config.keeps_long else 0
    long_1 = () if config.keeps_long else (0,)
    return (
        Column("keys", (), np.dtype(np.uint64), "packed voxel index"),
        Column("mean", (3,), np.dtype(np.float32), "mean position of all points, m"),
        Column("num_points", (), np.dtype(np.uint32), "points ever fused"),
        Column("num_scans", (), np.dtype(np.uint32), "scans that observed the voxel"),
        Column("first_scan", (), np.dtype(np.uint32), "first observing scan (scan table id)"),
        Column("last_scan", (), np.dtype(np.uint32), "last observing scan (scan table id)"),
        Column("folded", (long_c,), np.dtype(np.float32), "infinite-horizon L (Eq. 12)"),
        Column("num_folded", long_1, np.dtype(np.uint32), "scans fused into `folded`"),
    )


def compact(arr: NDArray[Any], rows: I64) -> None:
    """Move ``arr[rows]`` (``rows`` ascending) to ``arr[: len(rows)]`` in place.

    Chunk by chunk, so the temporary is one chunk, not a second map: each chunk is read
    before it is written and rows only move down, so no chunk overwrites rows a later chunk
    still reads.
    """
    for begin in range(0, rows.shape[0], _COMPACT_ROWS):
        part = rows[begin : begin + _COMPACT_ROWS]
        arr[begin : begin + part.shape[0]] = arr[part]


def row_nbytes(num_classes: int, config: MapConfig) -> int:
    """Bytes of one voxel row (excluding the hash index and capacity slack)."""
    return sum(
        int(np.prod(col.row_shape, dtype=np.int64)) * col.dtype.itemsize
        for col in columns(num_classes, config)
    )


class VoxelStore:
    """The per-voxel columns of one map, ``size`` rows in use out of ``capacity``."""

    def __init__(self, num_classes: int, config: MapConfig, capacity: int = 0) -> None:
        self.columns = columns(num_classes, config)
        self.arrays: dict[str, NDArray[Any]] = {
            col.name: np.zeros((capacity, *col.row_shape), dtype=col.dtype) for col in self.columns
        }
        self.size = 0

    @property
    def capacity(self) -> int:
        return int(self.arrays["keys"].shape[0])

    @property
    def nbytes(self) -> int:
        """Bytes allocated, capacity included."""
        return sum(int(a.nbytes) for a in self.arrays.values())

    def __getitem__(self, name: str) -> NDArray[Any]:
        return self.arrays[name]

    def take(self, name: str, rows: Ints) -> NDArray[Any]:
        """A copy of column ``name`` at ``rows``: ``(R, *row_shape)``."""
        return np.take(self.arrays[name], rows, axis=0)

    def put(self, name: str, rows: Ints, values: NDArray[Any]) -> None:
        """Write ``values`` ``(R, *row_shape)`` into column ``name`` at distinct ``rows``.

        numpy scatters rows of a 2-D array element by element; viewed as one opaque item
        per row they are copied whole, 3-4x faster.
        """
        arr = self.arrays[name]
        if arr.ndim == 1:
            arr[rows] = values
            return
        width = arr.shape[1]  # columns are (capacity,) or (capacity, width), C-contiguous
        if width == 0 or rows.shape[0] == 0:
            return
        item = np.dtype((np.void, arr.itemsize * width))
        src = np.ascontiguousarray(values, dtype=arr.dtype).reshape(-1, width)
        np.put(arr.view(item)[:, 0], rows, src.view(item)[:, 0])

    def append(self, count: int) -> int:
        """Reserve ``count`` zeroed rows at the end; return the first."""
        first = self.size
        needed = first + count
        if needed > self.capacity:
            self._grow(max(needed, self.capacity + self.capacity // 8, 4096))
        self.size = needed
        return first

    def keep_rows(self, rows: I64) -> None:
        """Keep only ``rows`` (ascending), moved to the front in their order; the rows
        freed behind them are zeroed (``append`` hands out zeroed rows)."""
        for arr in self.arrays.values():
            compact(arr, rows)
            arr[rows.shape[0] : self.size] = 0
        self.size = int(rows.shape[0])

    def _grow(self, capacity: int) -> None:
        old = self.capacity
        for col in self.columns:
            shape = (capacity, *col.row_shape)
            try:
                # In place (realloc, zero-filled); only the dict may reference the column.
                self.arrays[col.name].resize(shape, refcheck=True)
            except ValueError:
                # Someone holds a view of the column: fall back to a copy.
                grown = np.zeros(shape, dtype=col.dtype)
                grown[:old] = self.arrays[col.name][:old]
                self.arrays[col.name] = grown

    @classmethod
    def from_arrays(
        cls, num_classes: int, config: MapConfig, arrays: dict[str, NDArray[Any]]
    ) -> VoxelStore:
        """A store holding ``arrays`` (one per column, equal row counts); it takes over arrays
        that own their memory, so the caller must not use them afterwards."""
        store = cls(num_classes, config, capacity=0)
        size = int(arrays["keys"].shape[0])
        for col in store.columns:
            arr = np.ascontiguousarray(arrays[col.name], dtype=col.dtype)
            if arr.shape != (size, *col.row_shape):
                raise ValueError(
                    f"column {col.name!r} has shape {arr.shape}, expected {(size, *col.row_shape)}"
                )
            # The store needs own, writable memory to grow it in place. Arrays that are so
            # (fresh from a file or a merge) are taken over: no second copy of the map.
            if not (arr.flags.owndata and arr.flags.writeable):
                arr = arr.copy()
            store.arrays[col.name] = arr
        store.size = size
        return store
