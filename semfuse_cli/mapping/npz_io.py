"""Lossless ``.npz`` files of a semantic voxel map, short-horizon window included.

A file holds every per-voxel column (rows in use only), the window of the last ``n`` scans
(their observations, concatenated, with offsets), the scan stamp table, the class count and
the configuration as JSON. Loading it gives a map that answers every query like the saved
one and continues integrating exactly as it would have.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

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
    try:
        with np.load(path, allow_pickle=False) as data:
            content = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise MapFileError(f"{path} is no readable .npz file ({err}).") from err
    if str(content.get("format", "")) != FORMAT:
        raise MapFileError(
            f"{path} is an .npz file but no semfuse voxel map (no format marker {FORMAT!r})."
        )
    version = int(content.get("version", -1))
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
        cols[col.name] = content[key]
    stamps = np.asarray(content.get("scan_stamps_ns", np.zeros(0, np.int64)), dtype=np.int64)
    _check_keys(path, cols)
    window = _read_window(path, content, int(cols["keys"].shape[0]), stamps.shape[0])
    try:
        return SemanticVoxelMap._from_state(num_classes, config, cols, stamps, window)
    except ValueError as err:
        raise MapFileError(f"{path} holds inconsistent map state: {err}.") from err


def _read_header(path: Path, content: dict[str, NDArray[Any]]) -> tuple[int, MapConfig]:
    try:
        num_classes = int(content["num_classes"])
        raw = json.loads(str(content["config"]))
        raw["dynamic_classes"] = tuple(raw["dynamic_classes"])
        config = MapConfig(**raw)
    except (KeyError, TypeError, ValueError, MapConfigError) as err:
        raise MapFileError(f"{path} has a missing or invalid map header ({err}).") from err
    return num_classes, config


def _check_keys(path: Path, cols: dict[str, NDArray[Any]]) -> None:
    keys = cols["keys"]
    if keys.ndim != 1 or np.unique(keys).shape[0] != keys.shape[0]:
        raise MapFileError(f"{path} holds duplicate or malformed voxel keys; it is damaged.")


def _read_window(
    path: Path, content: dict[str, NDArray[Any]], num_voxels: int, num_scans: int
) -> list[ScanRecord]:
    try:
        scan_ids = content["window_scan_ids"]
        offsets = content["window_offsets"]
        rows, obs, dynamic = (content[k] for k in ("window_rows", "window_obs", "window_dynamic"))
    except KeyError as err:
        raise MapFileError(f"{path} lacks the scan window ({err}); it is damaged.") from err
    total = rows.shape[0]
    if (
        offsets.shape != (scan_ids.shape[0] + 1,)
        or offsets[0] != 0
        or offsets[-1] != total
        or obs.shape[0] != total
        or dynamic.shape != (total,)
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
