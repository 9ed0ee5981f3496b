"""Files of a map kept in tiles: one ``.npz`` per tile and a manifest (see docs/mapping.md).

A tile file ``<ix>_<iy>_<iz>.npz`` holds the voxels inside tile ``(ix, iy, iz)``, sorted by
voxel key, as one record per voxel (every per-voxel column, and for maps built by
integration the voxel's row in the single ``.npz`` file the map saves to), with the offsets
of each x-plane of the tile, so that one x-range is one contiguous row range. One array of
records instead of a member per column keeps a tile's file cheap to write and open (each
``.npy`` header is parsed with ``ast.literal_eval``), which counts when a spill writes dozens of
tiles. The manifest
``manifest.npz`` holds what is not per voxel: class count, configuration, scan stamps, the
window of the last ``n`` scans (voxels named by key) and the list of tiles. Every file is
plain numpy (``allow_pickle=False``) written atomically; the manifest is written last, so a
folder without one is no finished map.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from semfuse_cli._arrays import I64, U64, Bool, Columns, Floats
from semfuse_cli.io.atomic import atomic_write
from semfuse_cli.io.closing import Closing
from semfuse_cli.mapping import _tiles
from semfuse_cli.mapping._keys import unpack_columns
from semfuse_cli.mapping._npz_members import NpzMembers
from semfuse_cli.mapping._store import Column, columns
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import MapConfigError, MapFileError, map_write_errors

TILE_FORMAT = "semfuse.voxel_map_tile"
MANIFEST_FORMAT = "semfuse.semantic_voxel_map.tiles"
VERSION = 1
MANIFEST = "manifest.npz"
#: ``rows``: voxels carry their row number in the map's ``.npz`` (maps built by integration);
#: ``keys``: the ``.npz`` lists voxels in key order (merged maps).
RowOrder = Literal["rows", "keys"]


@dataclass(frozen=True, slots=True, eq=False)
class KeyedRecord:
    """One scan of the window, its voxels named by key (stable across memory and disk).

    Attributes:
        scan_id: index into the map's scan table.
        keys: ``(U,) uint64`` the voxels the scan observed, in the scan's order.
        row_ids: ``(U,) int64`` their rows in the map's ``.npz`` (``rows`` maps; else empty).
        obs: ``(U, C)`` normalised log-probabilities in the deque dtype.
        dynamic: ``(U,) bool`` dynamic flags.
    """

    scan_id: int
    keys: U64
    row_ids: I64
    obs: Floats
    dynamic: Bool


@dataclass(frozen=True, slots=True, eq=False)
class Manifest:
    """What a tiled map holds besides its tiles.

    Attributes:
        num_classes, config: as the map's.
        tile_voxels: tile edge in voxels.
        row_order: see :data:`RowOrder`.
        scan_stamps_ns: ``(S,) int64`` the scan table.
        tiles: ``(K, 3) int64`` the tile indices, in code order; ``counts (K,)`` their voxels.
        window: the last ``n`` scans, oldest first.
    """

    num_classes: int
    config: MapConfig
    tile_voxels: int
    row_order: RowOrder
    scan_stamps_ns: I64
    tiles: I64
    counts: I64
    window: list[KeyedRecord]

    @property
    def num_voxels(self) -> int:
        return int(self.counts.sum())


# ----------------------------------------------------------------------------- tiles


def voxel_dtype(num_classes: int, config: MapConfig, with_row_ids: bool) -> np.dtype[np.void]:
    """The record of one voxel in a tile file: the map's columns (those this configuration
    keeps) and, for ``rows`` maps, ``row_id``."""
    fields: list[tuple[str, Any, tuple[int, ...]]] = [
        (col.name, col.dtype.newbyteorder("<"), col.row_shape)
        for col in columns(num_classes, config)
        if int(np.prod(col.row_shape, dtype=np.int64))
    ]
    if with_row_ids:
        fields.append(("row_id", np.dtype("<i8"), ()))
    return np.dtype(fields)


def write_tile(
    folder: Path,
    index: I64,
    tile_voxels: int,
    cols: Columns,
    row_ids: I64 | None,
) -> Path:
    """Write one tile's voxels atomically: ``cols`` holds every column of the map in
    :func:`~semfuse_cli.mapping._store.columns` order, rows sorted by key; stored as one
    record per voxel (:func:`voxel_dtype`).

    Raises:
        MapFileError: the file cannot be written.
    """
    keys = cols["keys"]
    local_x = unpack_columns(keys)[0] - int(index[0]) * tile_voxels
    fields: list[tuple[str, Any, tuple[int, ...]]] = [
        (name, arr.dtype.newbyteorder("<"), arr.shape[1:])
        for name, arr in cols.items()
        if arr.ndim == 1 or arr.shape[1]  # zero-width columns are not stored
    ]
    if row_ids is not None:
        fields.append(("row_id", np.dtype("<i8"), ()))
    dtype = np.dtype(fields)
    voxels = np.empty(keys.shape[0], dtype=dtype)
    for name in dtype.names or ():
        voxels[name] = row_ids if name == "row_id" else cols[name]
    payload: Columns = {
        "format": np.array(TILE_FORMAT),
        "header": np.array([VERSION, *np.asarray(index).tolist(), tile_voxels], dtype=np.int64),
        "x_offsets": np.searchsorted(local_x, np.arange(tile_voxels + 1)).astype(np.int64),
        "voxels": voxels,
    }
    path = folder / _tiles.file_name(index)
    with map_write_errors(f"map tile {path}"), atomic_write(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, allow_pickle=False, **payload)
    return path


class TileFile(Closing):
    """An open tile file: its header checked, rows read by range.

    Args:
        path: the tile file.
        num_classes, config, tile_voxels: what the map says the tile must hold.
        index: the tile index the file must have.
        with_row_ids: whether the file must carry row numbers.

    Raises:
        MapFileError: missing, foreign, damaged or not matching the map.
    """

    def __init__(
        self,
        path: Path,
        *,
        num_classes: int,
        config: MapConfig,
        tile_voxels: int,
        index: I64,
        with_row_ids: bool,
    ) -> None:
        self.path = path
        self.columns: tuple[Column, ...] = columns(num_classes, config)
        self._dtype = voxel_dtype(num_classes, config, with_row_ids)
        try:
            self._npz = NpzMembers(path)
        except FileNotFoundError as err:
            raise MapFileError(f"map tile {path} is missing; the tiled map is incomplete.") from err
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise MapFileError(f"map tile {path} is no readable .npz file ({err}).") from err
        try:
            self._check(index, tile_voxels)
        except BaseException:
            self._npz.close()
            raise

    def close(self) -> None:
        """Close the file (its checked index stays: :meth:`read` reopens it)."""
        self._npz.close()

    def _check(self, index: I64, tile_voxels: int) -> None:
        npz, path = self._npz, self.path
        try:
            marker = str(npz.read("format"))
            header = npz.read("header").astype(np.int64)
            self.x_offsets: I64 = npz.read("x_offsets").astype(np.int64)
            shape = npz.shape("voxels")
            dtype = npz.dtype("voxels")
        except (KeyError, ValueError, TypeError, OSError) as err:
            raise MapFileError(f"map tile {path} is damaged or no semfuse tile ({err}).") from err
        if marker != TILE_FORMAT or header.shape != (5,) or header[0] != VERSION:
            raise MapFileError(
                f"{path} is no semfuse map tile of version {VERSION} (format {marker!r}); "
                "rebuild the map with this semfuse."
            )
        self.size = size = int(shape[0]) if len(shape) == 1 else -1
        offsets = self.x_offsets
        if (
            not np.array_equal(header[1:4], index)
            or header[4] != tile_voxels
            or size < 0
            or dtype != self._dtype
            or offsets.shape != (tile_voxels + 1,)
            or offsets[0] != 0
            or offsets[-1] != size
            or np.any(np.diff(offsets) < 0)
        ):
            raise MapFileError(
                f"map tile {path} does not fit its map (tile {header[1:4].tolist()} of "
                f"{header[4]} voxels, expected {np.asarray(index).tolist()} of {tile_voxels}); "
                "it is damaged or from another map."
            )

    def read(self, start: int = 0, stop: int | None = None, names: Sequence[str] = ()) -> Columns:
        """Rows ``start:stop`` (key order) of columns ``names`` (``"row_ids"`` among them
        when the file has row ids); every column and the row ids when ``names`` is empty."""
        stop = self.size if stop is None else stop
        has_ids = "row_id" in (self._dtype.names or ())
        wanted = list(names) or [c.name for c in self.columns] + (["row_ids"] if has_ids else [])
        try:
            voxels = self._npz.read("voxels", start, stop)
        except (ValueError, OSError) as err:
            raise MapFileError(f"map tile {self.path} is damaged ({err}).") from err
        cols: Columns = {}
        shapes = {c.name: (c.dtype, c.row_shape) for c in self.columns}
        for name in wanted:
            if name == "row_ids":
                cols[name] = np.ascontiguousarray(voxels["row_id"])
            elif name in (self._dtype.names or ()):
                cols[name] = np.ascontiguousarray(voxels[name], dtype=shapes[name][0])
            else:  # a column this configuration keeps no values in
                cols[name] = np.zeros((voxels.shape[0], *shapes[name][1]), shapes[name][0])
        keys = cols.get("keys")
        if keys is not None and keys.shape[0] > 1 and not bool(np.all(keys[1:] > keys[:-1])):
            raise MapFileError(f"map tile {self.path} holds unsorted voxel keys; it is damaged.")
        return cols


# ----------------------------------------------------------------------------- manifest


def write_manifest(folder: Path, manifest: Manifest) -> Path:
    """Write ``manifest.npz`` atomically (after the tiles it lists).

    Raises:
        MapFileError: the file cannot be written.
    """
    c = manifest.num_classes
    window = manifest.window
    dtype = manifest.config.deque_dtype
    payload: Columns = {
        "format": np.array(MANIFEST_FORMAT),
        "version": np.array(VERSION),
        "num_classes": np.array(c),
        "config": np.array(json.dumps(manifest.config.content_fields())),
        "tile_size": np.array(float(manifest.config.tile_size)),
        "tile_voxels": np.array(manifest.tile_voxels),
        "row_order": np.array(manifest.row_order),
        "scan_stamps_ns": np.asarray(manifest.scan_stamps_ns, dtype=np.int64),
        "tiles": np.asarray(manifest.tiles, dtype=np.int64).reshape(-1, 3),
        "tile_counts": np.asarray(manifest.counts, dtype=np.int64),
        "window_scan_ids": np.array([r.scan_id for r in window], dtype=np.int64),
        "window_offsets": np.cumsum([0] + [r.keys.shape[0] for r in window], dtype=np.int64),
        "window_keys": np.concatenate([np.zeros(0, np.uint64)] + [r.keys for r in window]),
        "window_row_ids": np.concatenate([np.zeros(0, np.int64)] + [r.row_ids for r in window]),
        "window_obs": np.concatenate([np.zeros((0, c), dtype)] + [r.obs for r in window]),
        "window_dynamic": np.concatenate([np.zeros(0, np.bool_)] + [r.dynamic for r in window]),
    }
    path = folder / MANIFEST
    with map_write_errors("map manifest"), atomic_write(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, allow_pickle=False, **payload)
    return path


def read_manifest(folder: Path) -> Manifest:
    """Read ``folder/manifest.npz``.

    Raises:
        MapFileError: no manifest, a foreign or damaged one, or another version.
    """
    path = folder / MANIFEST
    if not path.is_file():
        raise MapFileError(
            f"{folder} holds no tiled map ({MANIFEST} is missing); point at a run's map/tiles "
            "folder or a map .npz file."
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            content = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise MapFileError(f"{path} is no readable .npz file ({err}).") from err
    if str(content.get("format", "")) != MANIFEST_FORMAT:
        raise MapFileError(f"{path} is no semfuse tiled-map manifest.")
    if int(content.get("version", -1)) != VERSION:
        raise MapFileError(
            f"{path} is a tiled map of format version {int(content.get('version', -1))}; this "
            f"semfuse reads version {VERSION}."
        )
    try:
        num_classes = int(content["num_classes"])
        raw = json.loads(str(content["config"]))
        raw["dynamic_classes"] = tuple(raw["dynamic_classes"])
        config = MapConfig(**raw, tile_size=float(content["tile_size"]))
        row_order = str(content["row_order"])
        tile_voxels = int(content["tile_voxels"])
        tiles = content["tiles"].astype(np.int64).reshape(-1, 3)
        counts = content["tile_counts"].astype(np.int64)
        stamps = content["scan_stamps_ns"].astype(np.int64)
        window = _read_window(path, content, num_classes, row_order == "rows")
    except (KeyError, TypeError, ValueError, MapConfigError) as err:
        raise MapFileError(f"{path} has a missing or invalid entry ({err}).") from err
    if row_order not in ("rows", "keys") or counts.shape != (tiles.shape[0],):
        raise MapFileError(f"{path} lists its tiles inconsistently; it is damaged.")
    return Manifest(
        num_classes=num_classes,
        config=config,
        tile_voxels=tile_voxels,
        row_order=row_order,  # type: ignore[arg-type]
        scan_stamps_ns=stamps,
        tiles=tiles,
        counts=counts,
        window=window,
    )


def _read_window(
    path: Path, content: Columns, num_classes: int, with_row_ids: bool
) -> list[KeyedRecord]:
    scan_ids, offsets = content["window_scan_ids"], content["window_offsets"]
    keys, ids = content["window_keys"], content["window_row_ids"]
    obs, dynamic = content["window_obs"], content["window_dynamic"]
    total = keys.shape[0]
    if (
        offsets.shape != (scan_ids.shape[0] + 1,)
        or offsets[0] != 0
        or offsets[-1] != total
        or obs.shape != (total, num_classes)
        or dynamic.shape != (total,)
        or ids.shape != ((total,) if with_row_ids else (0,))
    ):
        raise ValueError("the scan window does not fit together")
    return [
        KeyedRecord(
            scan_id=int(scan_ids[i]),
            keys=keys[offsets[i] : offsets[i + 1]].astype(np.uint64),
            row_ids=ids[offsets[i] : offsets[i + 1]].astype(np.int64)
            if with_row_ids
            else np.zeros(0, np.int64),
            obs=obs[offsets[i] : offsets[i + 1]],
            dynamic=dynamic[offsets[i] : offsets[i + 1]].astype(np.bool_),
        )
        for i in range(scan_ids.shape[0])  # at most n records
    ]
