"""The working set of a map with a spill folder: which tiles are in memory, which on disk.

Every scan *touches* the tiles its bounding box meets (a superset of the tiles it observes).
A tile can leave memory once none of the last ``n`` scans touched it: then no window record
refers to its voxels, so their whole state is the per-voxel rows, and writing those rows to
a tile file and reading them back later is lossless. Tiles farther than the working radius
from the latest scan's centre leave memory together, once one of them is a tile edge beyond
the radius (so that a vehicle moving along the boundary does not spill every scan); a scan
whose box meets a tile on disk reads the tile back before it is integrated.

Each voxel also carries its *row id*: the row it would have in a map that never spilled
(rows there never move, so that is the number of voxels that existed before it). Saving a
spilled map to one ``.npz`` writes the voxels in row-id order, byte for byte the file the
same map would have written without spilling.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, I64, U64, Bool, Columns, Index, Ints
from semfuse_cli.mapping import _readout, _tiles
from semfuse_cli.mapping._store import VoxelStore, compact
from semfuse_cli.mapping._voxel_hash import VoxelHashIndex
from semfuse_cli.mapping._window import ScanRecord, ScanWindow
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import MapFileError
from semfuse_cli.mapping.tile_io import (
    KeyedRecord,
    Manifest,
    TileFile,
    write_manifest,
    write_tile,
)

#: Most tiles a scan's bounding box may touch (16 m tiles: 320 m x 320 m x 48 m).
MAX_BOX_TILES = 1200


class WorkingSet:
    """The tiles a live map knows, their state and when a scan last touched each.

    Attributes:
        folder: where tile files go.
        tile_voxels: tile edge in voxels; ``edge_m`` in metres.
        codes: ``(K,) uint64`` every tile touched so far, sorted.
        touched: ``(K,) int64`` the last scan that touched each.
        resident: ``(K,) bool`` whether each tile's voxels are in memory.
        on_disk: ``(K,) int64`` voxels in each non-resident tile's file (0: none).
    """

    def __init__(self, folder: Path, num_classes: int, config: MapConfig) -> None:
        self.folder = _empty_folder(folder)
        self.num_classes = num_classes
        self.config = config
        self.tile_voxels = config.tile_voxels
        self.voxel_size = float(config.voxel_size)
        self.edge_m = self.tile_voxels * self.voxel_size
        self.radius = float(config.working_radius)
        self.codes: U64 = np.zeros(0, np.uint64)
        self.touched: I64 = np.zeros(0, np.int64)
        self.resident = np.zeros(0, np.bool_)
        self.on_disk: I64 = np.zeros(0, np.int64)
        self.row_ids = RowIds()
        self.tiles_written = 0
        self.tiles_read = 0

    @property
    def spilled(self) -> bool:
        """Whether any voxels have ever been written to a tile file (tiles without voxels
        leave memory without one)."""
        return self.tiles_written > 0

    @property
    def nbytes(self) -> int:
        """Bytes of the tile table and the row ids."""
        table = self.codes.nbytes + self.touched.nbytes + self.resident.nbytes
        return int(table + self.on_disk.nbytes + self.row_ids.nbytes)

    @property
    def voxels_on_disk(self) -> int:
        return int(self.on_disk.sum())

    def touch(self, keys: U64, low: I64, high: I64, scan_id: int) -> U64:
        """Record that a scan with voxels ``keys`` (voxel index box ``low..high``) arrives;
        return the codes of the tiles it touches that must be read back from disk first.

        It touches the tiles of its box; when a stray return makes the box span more than
        :data:`MAX_BOX_TILES` tiles, exactly the tiles of its voxels."""
        spans = (high // self.tile_voxels) - (low // self.tile_voxels) + 1
        if int(np.prod(spans)) > MAX_BOX_TILES:
            box = np.unique(_tiles.tile_codes(keys, self.tile_voxels))
        else:
            box = _tiles.codes_in_box(low, high, self.tile_voxels)
        pos = np.searchsorted(self.codes, box)
        known = pos < self.codes.shape[0]
        known[known] = self.codes[pos[known]] == box[known]
        if not known.all():
            self._add(box[~known])
            pos = np.searchsorted(self.codes, box)
        self.touched[pos] = scan_id
        back = pos[~self.resident[pos]]
        self.resident[back] = True
        loaded = back[self.on_disk[back] > 0]
        codes = self.codes[loaded]
        self.on_disk[back] = 0
        return codes

    def _add(self, codes: U64) -> None:
        merged = np.union1d(self.codes, codes)
        pos = np.searchsorted(merged, self.codes)
        touched = np.zeros(merged.shape[0], np.int64)
        resident = np.ones(merged.shape[0], np.bool_)
        on_disk = np.zeros(merged.shape[0], np.int64)
        touched[pos], resident[pos], on_disk[pos] = self.touched, self.resident, self.on_disk
        self.codes, self.touched, self.resident, self.on_disk = merged, touched, resident, on_disk

    def due(self, low: I64, high: I64, window_start: int) -> U64:
        """Tiles to spill after a scan with box ``low..high``: those beyond the working
        radius and outside the window, once one of them is beyond radius + one tile edge."""
        if self.radius <= 0.0:
            return np.zeros(0, np.uint64)
        free = np.flatnonzero(self.resident & (self.touched < window_start))
        if not free.size:
            return np.zeros(0, np.uint64)
        centre = (low + high + 1).astype(np.float64) * (0.5 * self.voxel_size)
        dist = _tiles.distances(self.codes[free], centre, self.edge_m)
        if not (dist > self.radius + self.edge_m).any():
            return np.zeros(0, np.uint64)
        out: U64 = self.codes[free[dist > self.radius]]
        return out

    def spilled_out(self, codes: U64, counts: I64) -> None:
        """Mark ``codes`` as out of memory, ``counts`` voxels in their files."""
        pos = np.searchsorted(self.codes, codes)
        self.resident[pos] = False
        self.on_disk[pos] = counts

    def disk_tiles(self) -> tuple[U64, I64]:
        """Codes and voxel counts of the non-resident tiles with a file."""
        on = (~self.resident) & (self.on_disk > 0)
        return self.codes[on], self.on_disk[on]

    def tile_file(self, code: np.uint64) -> Path:
        return self.folder / _tiles.file_name(_index_of(code))

    # -------------------------------------------------------------- moving voxels

    def _read(self, code: np.uint64) -> Columns:
        with TileFile(
            self.tile_file(code),
            num_classes=self.num_classes,
            config=self.config,
            tile_voxels=self.tile_voxels,
            index=_index_of(code),
            with_row_ids=True,
        ) as tile:
            return tile.read()  # every column and the row ids

    def read_back(self, codes: U64, store: VoxelStore, index: VoxelHashIndex) -> None:
        """Append the voxels of the tile files ``codes`` (tiles a scan reaches again) to the
        map's rows and index; the files go (a spill writes new ones)."""
        if not codes.size:
            return
        parts = [self._read(code) for code in codes]  # a loop over tiles
        self.tiles_read += len(parts)
        for code in codes:
            self.tile_file(code).unlink()
        count = sum(int(cols["keys"].shape[0]) for cols in parts)
        first = store.append(count)
        for name in store.arrays:
            store[name][first : first + count] = np.concatenate([cols[name] for cols in parts])
        self.row_ids.put(first, np.concatenate([cols["row_ids"] for cols in parts]))
        index.insert(store["keys"][: store.size], first)

    def spill(
        self, codes: U64, store: VoxelStore, index: VoxelHashIndex, window: ScanWindow
    ) -> None:
        """Write the voxels of tiles ``codes`` (sorted, outside the window) to their files
        and drop them from the map's rows, window rows and index."""
        if not codes.size:
            return
        size = store.size
        keys = store["keys"][:size]
        row_tiles = _tiles.tile_codes(keys, self.tile_voxels)
        pos = np.minimum(np.searchsorted(codes, row_tiles), codes.shape[0] - 1)
        leaving = codes[pos] == row_tiles
        if not leaving.any():  # tiles a scan's box met but no voxel lies in: no files
            self.spilled_out(codes, np.zeros(codes.shape[0], np.int64))
            return
        if not self.row_ids.active:
            self.row_ids.start(size)
        ids = self.row_ids.view(size)
        counts = np.zeros(codes.shape[0], np.int64)
        self.folder.mkdir(parents=True, exist_ok=True)
        for tile, rows in _group_by_tile(np.flatnonzero(leaving), row_tiles, keys):
            cols = {name: store.take(name, rows) for name in store.arrays}
            write_tile(self.folder, _index_of(tile), self.tile_voxels, cols, ids[rows])
            counts[np.searchsorted(codes, tile)] = rows.shape[0]
            self.tiles_written += 1
        _keep_rows(~leaving, store, index, window, self.row_ids)
        self.spilled_out(codes, counts)

    def write_all(self, store: VoxelStore, window: ScanWindow, stamps: I64) -> Path:
        """Write every tile in memory and then the manifest; return the folder."""
        size = store.size
        keys = store["keys"][:size]
        ids = self.row_ids.view(size)
        row_tiles = _tiles.tile_codes(keys, self.tile_voxels)
        written, counts = [], []
        self.folder.mkdir(parents=True, exist_ok=True)
        for tile, rows in _group_by_tile(np.arange(size), row_tiles, keys):
            cols = {name: store.take(name, rows) for name in store.arrays}
            write_tile(self.folder, _index_of(tile), self.tile_voxels, cols, ids[rows])
            written.append(tile)
            counts.append(rows.shape[0])
        disk_codes, disk_counts = self.disk_tiles()
        codes = np.concatenate([np.array(written, np.uint64), disk_codes])
        order = np.argsort(codes)
        records = [
            KeyedRecord(r.scan_id, keys[r.rows], ids[r.rows], r.obs, r.dynamic) for r in window
        ]
        manifest = Manifest(
            num_classes=self.num_classes,
            config=self.config,
            tile_voxels=self.tile_voxels,
            row_order="rows",
            scan_stamps_ns=stamps,
            tiles=_tiles.tile_indices(codes[order]),
            counts=np.concatenate([np.array(counts, np.int64), disk_counts])[order],
            window=records,
        )
        write_manifest(self.folder, manifest)
        return self.folder

    def query(self, keys: U64) -> tuple[Index, F32]:
        """Long-horizon read-out of voxels ``keys`` found in tiles on disk (read, not kept):
        their positions in ``keys`` and their ``(R, C)`` log-probabilities."""
        point_tiles = _tiles.tile_codes(keys, self.tile_voxels)
        disk, _ = self.disk_tiles()
        where, values = [np.zeros(0, np.intp)], [np.zeros((0, self.num_classes), np.float32)]
        for code in np.intersect1d(point_tiles, disk):  # a loop over tiles
            cols = self._read(code)
            mine = np.flatnonzero(point_tiles == code)
            last = cols["keys"].shape[0] - 1
            pos = np.minimum(np.searchsorted(cols["keys"], keys[mine]), last)
            hit = (cols["keys"][pos] == keys[mine]) & (cols["num_folded"][pos] > 0)
            folded = cols["folded"][pos[hit]]
            where.append(mine[hit])
            values.append(_readout.estimate("long", folded, None, pos[hit], self.num_classes))
        return np.concatenate(where), np.concatenate(values)


class RowIds:
    """Row ids of the rows in memory, ``None`` until the first spill (then row == id)."""

    def __init__(self) -> None:
        self._ids: I64 | None = None
        self.size = 0

    @property
    def active(self) -> bool:
        return self._ids is not None

    @property
    def nbytes(self) -> int:
        return 0 if self._ids is None else int(self._ids.nbytes)

    def start(self, size: int) -> None:
        """Begin tracking, with the current ``size`` rows numbered ``0..size-1``."""
        self._ids = np.arange(max(size, 1024), dtype=np.int64)
        self.size = size

    def view(self, size: int) -> I64:
        """Ids of the first ``size`` rows (rows themselves before tracking started)."""
        if self._ids is None:
            return np.arange(size, dtype=np.int64)
        return self._ids[:size]

    def append(self, count: int, first_id: int) -> None:
        """Number ``count`` new rows ``first_id, first_id + 1, ...``."""
        if self._ids is None:
            return
        needed = self.size + count
        if needed > self._ids.shape[0]:
            grown = np.empty(max(needed, self._ids.shape[0] + self._ids.shape[0] // 8), np.int64)
            grown[: self.size] = self._ids[: self.size]
            self._ids = grown
        self._ids[self.size : needed] = np.arange(first_id, first_id + count, dtype=np.int64)
        self.size = needed

    def put(self, first: int, ids: I64) -> None:
        """Give the rows ``first:`` (read back from disk, just appended) their ``ids``."""
        assert self._ids is not None and first == self.size
        self.append(ids.shape[0], 0)
        self._ids[first : first + ids.shape[0]] = ids

    def keep(self, rows: I64) -> None:
        """Keep only the ids of ``rows`` (ascending), as ``VoxelStore.keep_rows``."""
        assert self._ids is not None
        compact(self._ids, rows)
        self.size = int(rows.shape[0])


def _index_of(code: np.uint64) -> I64:
    index: I64 = _tiles.tile_indices(np.array([code], np.uint64))[0]
    return index


def _keep_rows(
    keep: Bool,
    store: VoxelStore,
    index: VoxelHashIndex,
    window: ScanWindow,
    row_ids: RowIds,
) -> None:
    """Compact the rows to those where ``keep`` holds; renumber window records and index."""
    new_row = np.cumsum(keep, dtype=np.int32)
    new_row -= 1
    kept = np.flatnonzero(keep)
    store.keep_rows(kept)
    row_ids.keep(kept)
    records = []
    for record in window:  # at most n records
        if not keep[record.rows].all():
            raise AssertionError("a tile in the window was spilled")
        records.append(ScanRecord(record.scan_id, new_row[record.rows], record.obs, record.dynamic))
    window.replace(records)
    new_row[~keep] = -1
    index.renumber(new_row)


def _empty_folder(folder: Path) -> Path:
    """``folder`` if it is missing or empty (a spill folder must hold only this map's tiles)."""
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise MapFileError(
            f"spill folder {folder} is a file or holds files already; give the map a new or "
            "empty folder."
        )
    return folder


def _group_by_tile(rows: Ints, row_tiles: U64, keys: U64) -> list[tuple[np.uint64, I64]]:
    """``rows`` grouped by tile (tiles ascending), each group sorted by key."""
    rows = rows.astype(np.int64)
    order = rows[np.lexsort((keys[rows], row_tiles[rows]))]
    tiles = row_tiles[order]
    if not order.size:
        return []
    starts = np.flatnonzero(np.concatenate([[True], tiles[1:] != tiles[:-1]]))
    ends = np.append(starts[1:], order.shape[0])
    return [(tiles[a], order[a:b]) for a, b in zip(starts, ends, strict=True)]
