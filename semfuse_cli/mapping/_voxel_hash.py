"""A vectorised open-addressing hash index from packed voxel keys to map rows.

The map keeps its voxels in rows of append-only arrays; this index finds the row of a key.
The table stores only ``int32`` row numbers (``-1`` = empty) and compares against the map's
own key column, so it costs 4 bytes per table slot. Linear probing with Fibonacci hashing;
every operation processes all queried keys at once and loops only over probe rounds, whose
count is the longest probe sequence (a few dozen at the maximum load of one half), never
over keys. The table doubles past a load of 1/2 (to a load of 1/4), so it costs 8-16 bytes
per voxel. Measured against Open3D's ``core.HashMap`` in ``scripts/bench/bench_mapping.py``.
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import I32, I64, U64

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_EMPTY = np.int32(-1)
#: A slot whose key was removed: lookups probe past it, inserts do not reuse it (a rebuild
#: clears them).
_REMOVED = np.int32(-2)
_MIN_BITS = 10


class VoxelHashIndex:
    """Key → row index over a caller-owned ``(V,) uint64`` key column."""

    def __init__(self) -> None:
        self._bits = _MIN_BITS
        self._table: I32 = np.full(1 << self._bits, _EMPTY, dtype=np.int32)
        self._size = 0
        self._removed = 0

    @property
    def size(self) -> int:
        """Number of keys indexed."""
        return self._size

    @property
    def nbytes(self) -> int:
        """Bytes held by the table."""
        return int(self._table.nbytes)

    def _slots(self, keys: U64) -> I64:
        # Fibonacci hashing: the top bits of key * 2^64/phi spread neighbouring voxels apart.
        h: I64 = ((keys * _GOLDEN) >> np.uint64(64 - self._bits)).astype(np.int64)
        return h

    def find(self, keys: U64, row_keys: U64) -> I32:
        """Rows of ``keys`` (``(M,) uint64``), ``-1`` where absent.

        ``row_keys[r]`` must be the key stored in row ``r``.
        """
        keys = np.asarray(keys, dtype=np.uint64)
        if row_keys.shape[0] == 0:
            return np.full(keys.shape[0], _EMPTY, dtype=np.int32)
        mask = (1 << self._bits) - 1
        # The first probe, for all keys at once and without indirection: most keys sit in
        # their home slot. An empty slot's -1 reads the last row's key, masked by `occupied`.
        slot = self._slots(keys)
        rows = self._table.take(slot)
        occupied = rows >= 0
        hit = occupied & (row_keys.take(rows) == keys)
        out = np.where(hit, rows, _EMPTY)
        pending = np.flatnonzero((rows != _EMPTY) ^ hit)  # another key or a removed one
        slot = (slot[pending] + 1) & mask
        while pending.size:  # the keys that met another key: probe on
            rows = self._table.take(slot)
            occupied = rows >= 0
            hit = occupied & (row_keys.take(rows) == keys.take(pending))
            out[pending[hit]] = rows[hit]
            probe_on = (rows != _EMPTY) & ~hit
            pending = pending[probe_on]
            slot = (slot[probe_on] + 1) & mask
        return out

    def insert(self, row_keys: U64, first_row: int) -> None:
        """Index rows ``first_row:`` of ``row_keys``, whose keys are new and distinct.

        ``row_keys`` is the map's whole key column, the new rows appended at its end.
        """
        total = int(row_keys.shape[0])
        if (total + self._removed) * 2 > self._table.shape[0]:
            self.rebuild(row_keys)
            return
        rows = np.arange(first_row, total, dtype=np.int32)
        self._place(np.asarray(row_keys[first_row:], dtype=np.uint64), rows)
        self._size = total

    def rebuild(self, row_keys: U64) -> None:
        """Index ``row_keys[r]`` as row ``r`` for all rows, dropping the previous content."""
        total = int(row_keys.shape[0])
        bits = _MIN_BITS
        # Grow to a load of at most 1/4 so that the next rebuild is several scans away.
        while total * 4 > (1 << bits):
            bits += 1
        self._bits = bits
        del self._table  # the old table is not needed: release it before the new one
        self._table = np.full(1 << bits, _EMPTY, dtype=np.int32)
        self._place(np.asarray(row_keys, dtype=np.uint64), np.arange(total, dtype=np.int32))
        self._size = total
        self._removed = 0

    def renumber(self, new_rows: I32) -> None:
        """Rows moved: row ``r`` is now ``new_rows[r]``, or removed where that is ``-1``
        (a compaction of the map's rows). Linear in the table, no re-hashing."""
        used = np.flatnonzero(self._table >= 0)
        moved = new_rows.take(self._table.take(used))
        gone = moved < 0
        moved[gone] = _REMOVED
        self._table[used] = moved
        removed = int(gone.sum())
        self._removed += removed
        self._size -= removed

    def _place(self, keys: U64, rows: I32) -> None:
        mask = (1 << self._bits) - 1
        pending = np.arange(keys.shape[0], dtype=np.int64)
        slot = self._slots(keys)
        while pending.size:
            free = self._table[slot] == _EMPTY
            claim = slot[free]
            self._table[claim] = rows[pending[free]]
            # Several new keys may race for one free slot; the one whose row was written
            # last wins and the others probe on.
            placed = np.zeros(pending.shape[0], dtype=np.bool_)
            placed[free] = self._table[claim] == rows[pending[free]]
            pending = pending[~placed]
            slot = (slot[~placed] + 1) & mask
