"""The maps of several runs merged, in the order given, into one map folder.

The merge is :func:`~semfuse_cli.mapping.merge_tiled_maps`, the associative merge that
equals integrating every run's scans in time order, taken tile by tile: memory holds two
tiles and the windows at a time, whatever the maps' sizes, and a map that spilled is read
from its tiles. Taken in a fixed order the result is byte for byte reproducible. The folder
gets what a run's ``map/`` holds for a spilled map: ``tiles/`` (read by
``semfuse export map`` and by further merges) and the PLY files of the horizons the maps
keep, streamed from the tiles.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from semfuse_cli._arrays import U8
from semfuse_cli.mapping import SemanticVoxelMap, merge_tiled_maps
from semfuse_cli.mapping.stored import TILES_DIR, MemoryTiles, StoredMap, TiledMap, open_stored_map
from semfuse_cli.mapping.stream import write_map_ply_streamed
from semfuse_cli.pipeline.map_output import MAP_FILES, horizons_of


def merge_map_folders(
    map_dirs: Sequence[Path],
    out: Path,
    colors: U8 | None = None,
    class_names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Merge the maps in ``map_dirs`` (runs' ``map/`` folders), in that order, into the map
    folder ``out`` (created); returns what was written, for the reports.

    Raises:
        MapMergeError: the maps were built with different settings.
        MapFileError: a map cannot be read, or a file cannot be written.
    """
    out.mkdir(parents=True, exist_ok=True)
    merged: StoredMap = open_stored_map(map_dirs[0])
    # One map alone is merged with an empty one: the same files as for several.
    others: list[Path | None] = [*map_dirs[1:]] or [None]
    previous: Path | None = None
    for i, step in enumerate(others):
        other = _empty_like(merged) if step is None else open_stored_map(step)
        folder = out / f".merge-{i}.partial"
        _remove(folder)
        result = merge_tiled_maps(merged, other, folder)
        _close(merged)
        _close(other)
        if previous is not None:
            _remove(previous)
        merged, previous = result, folder
    _close(merged)
    assert previous is not None
    tiles = out / TILES_DIR
    _remove(tiles)
    os.replace(previous, tiles)
    source = TiledMap.open(tiles)
    files: dict[str, Any] = {"tiles": str(tiles), "runs": len(map_dirs)}
    try:
        for horizon in horizons_of(source.config):
            path = out / MAP_FILES[horizon]
            count = write_map_ply_streamed(
                source,
                path,
                horizon=horizon,  # type: ignore[arg-type]
                colors=colors,
                class_names=class_names,
            )
            files[horizon] = {"file": str(path), "voxels": count}
        files["voxels"] = source.num_voxels
        files["scans"] = source.num_scans
    finally:
        source.close()
    return files


def _empty_like(source: StoredMap) -> StoredMap:
    """A map without scans of ``source``'s kind: merging it changes nothing."""
    return MemoryTiles(SemanticVoxelMap(source.num_classes, source.config), source.tile_voxels)


def _close(source: StoredMap) -> None:
    if isinstance(source, TiledMap):
        source.close()


def _remove(folder: Path) -> None:
    if folder.is_dir():
        shutil.rmtree(folder)
