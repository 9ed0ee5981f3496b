"""Merging maps tile by tile, for maps that do not fit in memory (spilled runs).

``merge_tiled_maps(a, b, folder)`` writes the map :func:`~semfuse_cli.mapping.merge_maps`
would return into ``folder`` as a tiled map, holding two tiles (one of each input) and the
two windows in memory at a time. It is the same merge: one scan table in time order, the
``n`` newest scans of both windows stay, every other observation is folded; per tile the
voxels are united by key, their statistics added and their folded estimates combined with
the window scans that leave, in scan order, so every voxel gets the same numbers as in the
in-memory merge (its npz, streamed, is byte-identical). Example::

    merged = merge_tiled_maps(open_stored_map("runs/a/map"), open_stored_map("runs/b/map"),
                              "runs/day/map/tiles")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import I64, U32, U64, Columns
from semfuse_cli.mapping import _tiles
from semfuse_cli.mapping._store import columns
from semfuse_cli.mapping.errors import MapFileError, MapMergeError
from semfuse_cli.mapping.merge import (
    check_compatible,
    merge_folded,
    merge_scan_tables,
    merge_stats,
    union_rows,
)
from semfuse_cli.mapping.stored import StoredMap, TiledMap
from semfuse_cli.mapping.tile_io import KeyedRecord, Manifest, write_manifest, write_tile


def merge_tiled_maps(a: StoredMap, b: StoredMap, folder: str | Path) -> TiledMap:
    """Merge two stored maps into a new tiled map in ``folder`` (missing or empty).

    Raises:
        MapMergeError: the maps differ in classes, settings or tile size.
        MapFileError: ``folder`` holds files, a tile is damaged, or a write fails.
    """
    out = _checked_target(a, b, Path(folder))

    # 1. One scan table in time order; the windows' scans renumbered into it.
    remap_a, remap_b, stamps = merge_scan_tables(a.scan_stamps_ns, b.scan_stamps_ns)
    records = [_renumber(r, remap_a) for r in a.window] + [_renumber(r, remap_b) for r in b.window]
    records.sort(key=lambda r: r.scan_id)
    first_kept = max(len(records) - a.config.horizon_scans, 0)
    leaving, kept = records[:first_kept], records[first_kept:]  # the newest n stay
    folds = _Folds(leaving, a.tile_voxels)

    # 2. Tile by tile: unite the voxels, add up their statistics, fold.
    codes = np.union1d(a.codes, b.codes)
    counts = np.zeros(codes.shape[0], np.int64)
    for i, code in enumerate(codes):  # a loop over tiles
        cols_a = _read(a, code)
        cols_b = _read(b, code)
        keys, row_a, row_b, _, _ = union_rows(cols_a["keys"], cols_b["keys"])
        merged = merge_stats(cols_a, cols_b, row_a, row_b, remap_a=remap_a, remap_b=remap_b)
        merged["keys"] = keys
        merged.update(
            merge_folded(
                a.config.keeps_long,
                cols_a,
                cols_b,
                row_a=row_a,
                row_b=row_b,
                folds=folds.in_tile(code, keys),
            )
        )
        ordered = {col.name: merged[col.name] for col in columns(a.num_classes, a.config)}
        write_tile(out, _tiles.tile_indices(codes[i : i + 1])[0], a.tile_voxels, ordered, None)
        counts[i] = keys.shape[0]

    # 3. The manifest: merged maps list their voxels in key order.
    window = [KeyedRecord(r.scan_id, r.keys, np.zeros(0, np.int64), r.obs, r.dynamic) for r in kept]
    manifest = Manifest(
        num_classes=a.num_classes,
        config=a.config,
        tile_voxels=a.tile_voxels,
        row_order="keys",
        scan_stamps_ns=stamps,
        tiles=_tiles.tile_indices(codes),
        counts=counts,
        window=window,
    )
    write_manifest(out, manifest)
    return TiledMap.open(out)


def _checked_target(a: StoredMap, b: StoredMap, out: Path) -> Path:
    """``out``, created, once the maps are found mergeable tile by tile into it."""
    check_compatible((a.num_classes, a.config), (b.num_classes, b.config))
    if a.tile_voxels != b.tile_voxels:
        raise MapMergeError(
            f"cannot merge tiled maps of {a.tile_voxels}- and {b.tile_voxels}-voxel tiles "
            "tile by tile; rebuild one with the other's mapping.tile_size."
        )
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise MapFileError(f"{out} is a file or holds files; merge into a new or empty folder.")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _renumber(record: KeyedRecord, scan_ids: U32) -> KeyedRecord:
    return KeyedRecord(
        int(scan_ids[record.scan_id]), record.keys, record.row_ids, record.obs, record.dynamic
    )


def _read(source: StoredMap, code: np.uint64) -> Columns:
    """All columns of the tile ``code`` of ``source`` (zero rows where it has none)."""
    pos = int(np.searchsorted(source.codes, code))
    if pos < source.codes.shape[0] and source.codes[pos] == code:
        cols = source.read(pos)
        cols.pop("row_ids", None)
        return cols
    return {
        col.name: np.zeros((0, *col.row_shape), col.dtype)
        for col in columns(source.num_classes, source.config)
    }


class _Folds:
    """The non-dynamic observations of the scans leaving the window, by tile."""

    def __init__(self, leaving: list[KeyedRecord], tile_voxels: int) -> None:
        self._parts: list[tuple[U64, U64, NDArray[Any]]] = []  # per scan: tiles, keys, obs
        for record in leaving:  # oldest first, as they are folded
            static = ~record.dynamic
            keys = record.keys[static]
            tiles = _tiles.tile_codes(keys, tile_voxels)
            order = np.argsort(tiles, kind="stable")
            self._parts.append((tiles[order], keys[order], record.obs[static][order]))

    def in_tile(self, code: np.uint64, keys: U64) -> list[tuple[I64, NDArray[Any]]]:
        """Per leaving scan (oldest first): rows into ``keys`` (the merged tile's sorted
        keys) and the observations of those voxels."""
        out = []
        for tiles, scan_keys, obs in self._parts:
            first = int(np.searchsorted(tiles, code, side="left"))
            last = int(np.searchsorted(tiles, code, side="right"))
            if last > first:
                rows = np.searchsorted(keys, scan_keys[first:last]).astype(np.int64)
                out.append((rows, obs[first:last]))
        return out
