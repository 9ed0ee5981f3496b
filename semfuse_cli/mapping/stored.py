"""A map read tile by tile: a tiled map on disk, or a map in memory seen as tiles.

Exports and merges of maps that do not fit in memory go through :class:`StoredMap`: its
header (classes, configuration, scan stamps, the window of the last ``n`` scans with voxels
named by key) is small and held whole, its voxels are read one tile, or one x-range of a
tile, at a time. Example::

    source = open_stored_map("runs/flight/map")      # tiles/ when the run spilled, else npz
    write_map_ply_streamed(source, "map.ply", horizon="long")
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import I64, U64, Columns
from semfuse_cli.mapping import _keys, _tiles
from semfuse_cli.mapping._window import WindowEvidence, window_evidence
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import MapFileError
from semfuse_cli.mapping.tile_io import (
    MANIFEST,
    KeyedRecord,
    RowOrder,
    TileFile,
    read_manifest,
)
from semfuse_cli.mapping.voxel_map import SemanticVoxelMap

#: The folder of a run's tiled map, inside the run's ``map/`` folder.
TILES_DIR = "tiles"
#: The file of a run's map when it stayed in memory, inside ``map/``.
NPZ_FILE = "semantic_map.npz"
#: Tile files a :class:`TiledMap` keeps open at most, and tiles whose checked index (zip
#: directory, ``.npy`` headers, x-plane offsets) it keeps to reopen them cheaply.
_OPEN_FILES = 64
_CHECKED_TILES = 4096


class StoredMap(ABC):
    """A map's header and its voxels by tile (tiles in code order, voxels in key order).

    Attributes:
        num_classes, config: the map's.
        tile_voxels: tile edge in voxels.
        row_order: ``rows`` (voxels carry their row in the map's ``.npz``) or ``keys``.
        scan_stamps_ns: ``(S,) int64`` the scan table.
        window: the last ``n`` scans, oldest first, voxels by key.
        codes: ``(K,) uint64`` tile codes, ascending; ``counts (K,)`` voxels per tile.
    """

    num_classes: int
    config: MapConfig
    tile_voxels: int
    row_order: RowOrder
    scan_stamps_ns: I64
    window: list[KeyedRecord]
    codes: U64
    counts: I64

    @property
    def num_voxels(self) -> int:
        return int(self.counts.sum())

    @property
    def num_scans(self) -> int:
        return int(self.scan_stamps_ns.shape[0])

    def window_evidence(self) -> WindowEvidence | None:
        """The window summed per voxel key (None when the map keeps no short horizon)."""
        if not self.config.keeps_short:
            return None
        return window_evidence(
            [r.keys for r in self.window],
            [r.obs for r in self.window],
            [r.dynamic for r in self.window],
            self.num_classes,
        )

    def close(self) -> None:  # noqa: B027 (a map in memory holds no files)
        """Release the files the map holds open."""

    @abstractmethod
    def x_offsets(self, tile: int) -> I64:
        """``(T + 1,)`` first row of each x-plane of tile number ``tile`` (and its size)."""

    @abstractmethod
    def read(
        self, tile: int, start: int = 0, stop: int | None = None, names: Sequence[str] = ()
    ) -> Columns:
        """Rows ``start:stop`` of tile number ``tile``: the columns ``names``, which may
        include ``"row_ids"`` (the rows of the map's ``.npz``, ``rows`` maps only); every
        column (and the row ids) when ``names`` is empty."""


class TiledMap(StoredMap):
    """A tiled map folder: ``manifest.npz`` and one file per tile (see tile_io)."""

    def __init__(self, folder: Path) -> None:
        manifest = read_manifest(folder)
        self.folder = folder
        self.num_classes = manifest.num_classes
        self.config = manifest.config
        self.tile_voxels = manifest.tile_voxels
        self.row_order = manifest.row_order
        self.scan_stamps_ns = manifest.scan_stamps_ns
        self.window = manifest.window
        self.codes = _tiles.codes_of_indices(manifest.tiles)
        self.counts = manifest.counts
        self._indices = manifest.tiles
        if self.codes.shape[0] > 1 and not bool(np.all(self.codes[1:] > self.codes[:-1])):
            raise MapFileError(f"{folder / MANIFEST} lists its tiles out of order; it is damaged.")
        self._files: OrderedDict[int, TileFile] = OrderedDict()  # checked (~1 KB each)
        self._open: OrderedDict[int, None] = OrderedDict()  # those with an open file

    @classmethod
    def open(cls, folder: str | Path) -> TiledMap:
        """Open a tiled map folder.

        Raises:
            MapFileError: no manifest, or a damaged one.
        """
        return cls(Path(folder))

    def _tile(self, tile: int) -> TileFile:
        opened = self._files.get(tile)
        if opened is None:
            opened = TileFile(
                self.folder / _tiles.file_name(self._indices[tile]),
                num_classes=self.num_classes,
                config=self.config,
                tile_voxels=self.tile_voxels,
                index=self._indices[tile],
                with_row_ids=self.row_order == "rows",
            )
            if opened.size != self.counts[tile]:
                opened.close()
                raise MapFileError(
                    f"map tile {opened.path} holds {opened.size} voxels, the manifest says "
                    f"{self.counts[tile]}; the tiled map is inconsistent."
                )
            self._files[tile] = opened
            if len(self._files) > _CHECKED_TILES:  # bounded, whatever the map's size
                oldest, old = self._files.popitem(last=False)
                old.close()
                self._open.pop(oldest, None)
        self._files.move_to_end(tile)
        self._open[tile] = None
        self._open.move_to_end(tile)
        if len(self._open) > _OPEN_FILES:  # a slab's files stay open, not the whole map's
            oldest, _ = self._open.popitem(last=False)
            self._files[oldest].close()
        return opened

    def close(self) -> None:
        """Close the open tile files."""
        for tile in self._open:
            self._files[tile].close()
        self._open.clear()

    def x_offsets(self, tile: int) -> I64:
        return self._tile(tile).x_offsets

    def read(
        self, tile: int, start: int = 0, stop: int | None = None, names: Sequence[str] = ()
    ) -> Columns:
        return self._tile(tile).read(start, stop, names)


class MemoryTiles(StoredMap):
    """A map in memory (not spilled) seen as tiles, e.g. to merge it with a tiled map.

    It holds read-only views of the map's columns: integrating into the map while it is in
    use makes the map copy its columns when they grow."""

    def __init__(self, voxel_map: SemanticVoxelMap, tile_voxels: int | None = None) -> None:
        cols, stamps, records = voxel_map._state()
        self.num_classes = voxel_map.num_classes
        self.config = voxel_map.config
        self.tile_voxels = tile_voxels or voxel_map.config.tile_voxels
        self.row_order = "rows"
        self.scan_stamps_ns = stamps
        keys = cols["keys"]
        self._cols = cols
        self.window = [
            KeyedRecord(r.scan_id, keys[r.rows], r.rows.astype(np.int64), r.obs, r.dynamic)
            for r in records
        ]
        row_tiles = _tiles.tile_codes(keys, self.tile_voxels)
        self._order: I64 = np.lexsort((keys, row_tiles)).astype(np.int64)
        sorted_tiles = row_tiles[self._order]
        self.codes, first, self.counts = np.unique(
            sorted_tiles, return_index=True, return_counts=True
        )
        self.counts = self.counts.astype(np.int64)
        self._first = first.astype(np.int64)
        self._x = _keys.unpack_columns(keys[self._order])[0]

    def x_offsets(self, tile: int) -> I64:
        a = int(self._first[tile])
        local = self._x[a : a + int(self.counts[tile])]
        base = int(_tiles.tile_indices(self.codes[tile : tile + 1])[0, 0]) * self.tile_voxels
        out: I64 = np.searchsorted(local - base, np.arange(self.tile_voxels + 1)).astype(np.int64)
        return out

    def read(
        self, tile: int, start: int = 0, stop: int | None = None, names: Sequence[str] = ()
    ) -> Columns:
        a, size = int(self._first[tile]), int(self.counts[tile])
        stop = size if stop is None else min(stop, size)
        rows = self._order[a + start : a + stop]
        wanted = list(names) or [*self._cols, "row_ids"]
        return {n: rows.copy() if n == "row_ids" else self._cols[n][rows] for n in wanted}


def open_stored_map(path: str | Path) -> StoredMap:
    """The map at ``path``: a tiled map folder, a map ``.npz``, or a run's ``map/`` folder
    (its ``tiles/`` when the run spilled, else its ``semantic_map.npz``).

    Raises:
        MapFileError: nothing readable as a map there.
    """
    path = Path(path)
    if path.is_dir():
        if (path / MANIFEST).is_file():
            return TiledMap.open(path)
        if (path / TILES_DIR / MANIFEST).is_file():
            return TiledMap.open(path / TILES_DIR)
        if (path / NPZ_FILE).is_file():
            return MemoryTiles(SemanticVoxelMap.load_npz(path / NPZ_FILE))
        raise MapFileError(
            f"{path} holds no map (neither {TILES_DIR}/{MANIFEST} nor {NPZ_FILE}); point at a "
            "run's map folder, a tiled map folder or a map .npz file."
        )
    return MemoryTiles(SemanticVoxelMap.load_npz(path))
