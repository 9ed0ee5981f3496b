"""Lossless ``.npz`` files of a semantic voxel map, short-horizon window included.

A file holds every per-voxel column (rows in use only), the window of the last ``n`` scans
(their observations, concatenated, with offsets), the scan stamp table, the class count and
the configuration as JSON. Loading it gives a map that answers every query like the saved
one and continues integrating exactly as it would have.
"""

from __future__ import annotations

import json
import math
import struct
import zipfile
import zlib
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.io.atomic import atomic_write
from semfuse_cli.mapping._store import columns
from semfuse_cli.mapping._window import ScanRecord
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import MapConfigError, MapFileError, map_write_errors
from semfuse_cli.mapping.voxel_map import SemanticVoxelMap

FORMAT = "semfuse.semantic_voxel_map"
VERSION = 1
PREFIX = "voxel_"
_DEFLATE_RATIO = 1100
_WINDOW = ("window_scan_ids", "window_offsets", "window_rows", "window_obs", "window_dynamic")


def save_map_npz(voxel_map: SemanticVoxelMap, path: Path) -> None:
    """Write ``voxel_map`` to ``path`` (uncompressed ``.npz``, written atomically).

    Raises:
        MapFileError: the file cannot be written.
    """
    cols, stamps, window = voxel_map._state()
    c = voxel_map.num_classes
    payload: dict[str, NDArray[Any]] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "num_classes": np.array(c),
        "config": np.array(json.dumps(voxel_map.config.content_fields())),
        "scan_stamps_ns": stamps,
        "window_scan_ids": np.array([r.scan_id for r in window], dtype=np.int64),
        "window_offsets": np.cumsum([0] + [r.rows.shape[0] for r in window], dtype=np.int64),
        "window_rows": np.concatenate([np.zeros(0, np.int32)] + [r.rows for r in window]),
        "window_obs": np.concatenate(
            [np.zeros((0, c), voxel_map.config.deque_dtype)] + [r.obs for r in window]
        ),
        "window_dynamic": np.concatenate([np.zeros(0, np.bool_)] + [r.dynamic for r in window]),
    }
    payload.update({PREFIX + name: arr for name, arr in cols.items()})

    with map_write_errors("voxel map"), atomic_write(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, allow_pickle=False, **payload)


def load_map_npz(path: Path) -> SemanticVoxelMap:
    """Read a map written by :func:`save_map_npz`.

    Raises:
        MapFileError: the file is missing, no semfuse map, of another version, or damaged.
    """
    if not path.is_file():
        raise MapFileError(f"no map file at {path}; write one with SemanticVoxelMap.save_npz().")
    content = _read_arrays(path)
    marker = content.get("format")
    if marker is None or marker.shape != () or str(marker) != FORMAT:
        raise MapFileError(
            f"{path} is an .npz file but no semfuse voxel map (no format marker {FORMAT!r})."
        )
    version = _integer(content.get("version"), -1)
    if version != VERSION:
        raise MapFileError(
            f"{path} is a voxel map of format version {version}; this semfuse reads version "
            f"{VERSION}. Re-export the map with a matching semfuse."
        )
    num_classes, config = _read_header(path, content)
    cols: dict[str, NDArray[Any]] = {}
    for col in columns(num_classes, config):
        key = PREFIX + col.name
        if key not in content:
            raise MapFileError(f"{path} lacks the per-voxel column {col.name!r}; it is damaged.")
        cols[col.name] = _typed(path, col.name, content[key], col.dtype, col.row_shape)
    stamps = _typed(path, "scan_stamps_ns", content.get("scan_stamps_ns"), np.dtype(np.int64), ())
    _check_keys(path, cols)
    _check_scan_ids(path, cols, stamps.shape[0])
    window = _read_window(
        path,
        content,
        int(cols["keys"].shape[0]),
        stamps.shape[0],
        config=config,
        num_classes=num_classes,
    )
    try:
        return SemanticVoxelMap._from_state(num_classes, config, cols, stamps, window)
    except ValueError as err:
        raise MapFileError(f"{path} holds inconsistent map state: {err}.") from err


def _read_arrays(path: Path) -> dict[str, NDArray[Any]]:
    """Every array of an ``.npz`` file, each header checked before its data is read: no
    Python objects (pickles), and no more data declared than the member holds (a damaged
    header would otherwise allocate what it declares)."""
    try:
        with zipfile.ZipFile(path) as archive:
            content: dict[str, NDArray[Any]] = {}
            for info in archive.infolist():
                name = info.filename.removesuffix(".npy")
                with archive.open(info) as fh:
                    shape, dtype = _array_header(fh)
                if dtype.hasobject:
                    raise MapFileError(
                        f"{path}: array {name!r} holds Python objects (a pickle); semfuse maps "
                        "hold plain arrays only, so the file is not one or it is damaged."
                    )
                declared = math.prod(shape) * dtype.itemsize
                # Deflate expands at most ~1032x: a compressed member cannot hold more.
                room = info.file_size
                if info.compress_type != zipfile.ZIP_STORED:
                    room = min(room, info.compress_size * _DEFLATE_RATIO)
                if declared > room:
                    raise MapFileError(
                        f"{path}: array {name!r} declares {declared} bytes, but the file holds "
                        f"{room}; it is truncated or damaged."
                    )
                with archive.open(info) as fh:
                    content[name] = np.lib.format.read_array(fh, allow_pickle=False)
            return content
    except MapFileError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, struct.error) as err:
        raise MapFileError(f"{path} is no readable .npz file ({err}).") from err


def _array_header(fh: IO[bytes]) -> tuple[tuple[int, ...], np.dtype[Any]]:
    version = np.lib.format.read_magic(fh)
    if version == (1, 0):
        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
    else:
        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
    return tuple(int(n) for n in shape), dtype


def _integer(value: NDArray[Any] | None, default: int) -> int:
    """A 0-d integer array's value; ``default`` for anything else."""
    if value is None or value.shape != () or value.dtype.kind not in "iu":
        return default
    return int(value)


def _typed(
    path: Path, name: str, value: NDArray[Any] | None, dtype: np.dtype[Any], row: tuple[int, ...]
) -> NDArray[Any]:
    """``value`` if it is a ``(rows, *row)`` array of ``dtype`` (floats finite)."""
    if value is None:
        raise MapFileError(f"{path} lacks the array {name!r}; it is damaged.")
    if value.dtype != dtype or value.ndim != 1 + len(row) or value.shape[1:] != row:
        raise MapFileError(
            f"{path}: array {name!r} is {value.dtype} of shape {value.shape}, expected "
            f"{dtype} of shape (n, {', '.join(map(str, row))}); the file is damaged or not "
            "written by semfuse.".replace(", )", ")")
        )
    if dtype.kind == "f" and not np.isfinite(value).all():
        raise MapFileError(f"{path}: array {name!r} holds NaN or infinite values; it is damaged.")
    return value


def _read_header(path: Path, content: dict[str, NDArray[Any]]) -> tuple[int, MapConfig]:
    try:
        num_classes = _integer(content["num_classes"], 0)
        if not 0 < num_classes < 256:
            raise ValueError(f"num_classes {content['num_classes']!r}")
        raw = json.loads(str(content["config"]))
        raw["dynamic_classes"] = tuple(raw["dynamic_classes"])
        config = MapConfig(**raw)
    except (KeyError, TypeError, ValueError, MapConfigError) as err:
        raise MapFileError(f"{path} has a missing or invalid map header ({err}).") from err
    return num_classes, config


def _check_scan_ids(path: Path, cols: dict[str, NDArray[Any]], num_scans: int) -> None:
    for name in ("first_scan", "last_scan"):
        ids = cols[name]
        if ids.size and int(ids.max()) >= num_scans:
            raise MapFileError(
                f"{path}: a voxel's {name} is scan {int(ids.max())}, but the map has "
                f"{num_scans} scans; it is damaged."
            )


def _check_keys(path: Path, cols: dict[str, NDArray[Any]]) -> None:
    keys = cols["keys"]
    # Equal neighbours after a sort: np.unique's hashing is slow on these keys (numpy 2.4).
    ordered = np.sort(keys, axis=None)
    if keys.ndim != 1 or bool((ordered[1:] == ordered[:-1]).any()):
        raise MapFileError(f"{path} holds duplicate or malformed voxel keys; it is damaged.")


def _read_window(
    path: Path,
    content: dict[str, NDArray[Any]],
    num_voxels: int,
    num_scans: int,
    *,
    config: MapConfig,
    num_classes: int,
) -> list[ScanRecord]:
    missing = [k for k in _WINDOW if k not in content]
    if missing:
        raise MapFileError(f"{path} lacks the scan window ({missing[0]!r}); it is damaged.")
    i64, obs_type = np.dtype(np.int64), np.dtype(config.deque_dtype)
    scan_ids = _typed(path, "window_scan_ids", content.get("window_scan_ids"), i64, ())
    offsets = _typed(path, "window_offsets", content.get("window_offsets"), i64, ())
    rows = _typed(path, "window_rows", content.get("window_rows"), np.dtype(np.int32), ())
    obs = _typed(path, "window_obs", content.get("window_obs"), obs_type, (num_classes,))
    dynamic = _typed(path, "window_dynamic", content.get("window_dynamic"), np.dtype(bool), ())
    total = rows.shape[0]
    if (
        offsets.shape != (scan_ids.shape[0] + 1,)
        or offsets[0] != 0
        or offsets[-1] != total
        or obs.shape[0] != total
        or dynamic.shape != (total,)
        or np.any(np.diff(offsets) < 0)
        or (total and (rows.min() < 0 or rows.max() >= num_voxels))
        or (scan_ids.size and (scan_ids.min() < 0 or scan_ids.max() >= num_scans))
    ):
        raise MapFileError(
            f"{path} holds a scan window that does not fit its {num_voxels} voxels and "
            f"{num_scans} scans; it is damaged."
        )
    return [
        ScanRecord(
            scan_id=int(scan_ids[i]),
            rows=rows[offsets[i] : offsets[i + 1]].astype(np.int32),
            obs=obs[offsets[i] : offsets[i + 1]],
            dynamic=dynamic[offsets[i] : offsets[i + 1]].astype(np.bool_),
        )
        for i in range(scan_ids.shape[0])  # at most n records
    ]
