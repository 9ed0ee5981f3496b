"""``export map --format npz-plain``: a map any numpy reads, without semfuse.

Members (``numpy.load(path, allow_pickle=False)``; no object arrays):

==================  ===============  ====================================================
member              dtype, shape     content
==================  ===============  ====================================================
``centers``         float32 (V, 3)   voxel centres, m, in ``frame``
``probabilities``   float32 (V, C)   class probabilities (sum 1 per voxel)
``labels``          uint8 (V,)       most likely class id, index into ``class_names``
``entropy``         float32 (V,)     normalized entropy, 0 certain .. 1 uniform
``counts``          uint32 (V,)      points fused into the voxel
``first_ns``        int64 (V,)       stamp of the first scan that saw it, ns since epoch
``last_ns``         int64 (V,)       stamp of the last scan that saw it
``class_names``     str (C,)         the fused class names, by id
``colors``          uint8 (C, 3)     the class colours (RGB)
``voxel_size``      float64 ()       voxel edge, m
``frame``           str ()           the frame of ``centers`` (the odometry's world frame)
``horizon``         str ()           ``long`` (every scan) or ``short`` (the last n)
``wgs84``           float64 (V, 3)   latitude, longitude (deg), height (m); with GNSS only
``T_enu_map``       float64 (4, 4)   map frame to local ENU; with GNSS only
``enu_origin``      float64 (3,)     the ENU origin: latitude, longitude, height
==================  ===============  ====================================================

The voxel columns are streamed part by part into temporary files beside the output and
copied into the zip members, so a tiled map is never held whole.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import U8
from semfuse_cli.export.atomic import atomic_write
from semfuse_cli.export.errors import ExportFileError, ExportInputError
from semfuse_cli.export.georef import GeoReference
from semfuse_cli.export.map_source import default_horizon, map_parts
from semfuse_cli.mapping import StoredMap, VoxelSnapshot
from semfuse_cli.mapping._readout import concatenate
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.ply import normalized_entropy
from semfuse_cli.mapping.stream import write_npz_members


def _columns(part: VoxelSnapshot, geo: GeoReference | None) -> dict[str, NDArray[Any]]:
    cols: dict[str, NDArray[Any]] = {
        "centers": part.centers,
        "probabilities": np.exp(part.log_probs).astype(np.float32),
        "labels": part.labels,
        "entropy": normalized_entropy(part.entropy, part.num_classes),
        "counts": part.counts.astype(np.uint32),
        "first_ns": part.first_ns.astype(np.int64),
        "last_ns": part.last_ns.astype(np.int64),
    }
    if geo is not None:
        cols["wgs84"] = geo.to_geodetic(part.centers)
    return cols


def write_map_npz_plain(
    source: StoredMap,
    path: str | Path,
    *,
    class_names: Sequence[str],
    colors: U8,
    frame: str,
    horizon: Horizon | None = None,
    geo: GeoReference | None = None,
) -> int:
    """Write the plain npz of ``source`` (see the module doc) atomically; returns the
    number of voxels.

    Raises:
        ExportInputError: the map does not keep ``horizon``, or a tile is damaged.
        ExportFileError: the file cannot be written.
    """
    path = Path(path)
    chosen = horizon or default_horizon(source)
    # An empty part fixes every member's dtype and row shape, also for an empty map.
    empty = _columns(concatenate([], chosen, source.config.voxel_size, source.num_classes), geo)
    total = 0
    try:
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".semfuse-npz-") as scratch:
            files = {name: Path(scratch) / f"{name}.bin" for name in empty}
            with contextlib.ExitStack() as stack:
                handles = {name: stack.enter_context(f.open("wb")) for name, f in files.items()}
                for part in map_parts(source, chosen):
                    for name, values in _columns(part, geo).items():
                        np.ascontiguousarray(values).tofile(handles[name])
                    total += part.num_voxels
            small = _header(
                class_names=class_names, colors=colors, source=source, frame=frame,
                horizon=chosen, geo=geo,
            )  # fmt: skip
            shapes = {name: (total, *v.shape[1:]) for name, v in empty.items()}
            dtypes = {name: v.dtype for name, v in empty.items()}
            with atomic_write(path) as tmp, open(tmp, "wb") as fh:
                write_npz_members(fh, small, files, shapes, dtypes)
    except OSError as err:
        raise ExportFileError(f"the plain map {path} was not written: {err}.") from err
    return total


def _header(
    *,
    class_names: Sequence[str],
    colors: U8,
    source: StoredMap,
    frame: str,
    horizon: Horizon,
    geo: GeoReference | None,
) -> dict[str, NDArray[Any]]:
    """The members that are not per voxel."""
    if len(class_names) != source.num_classes:
        raise ExportInputError(
            f"{len(class_names)} class names for a map of {source.num_classes} classes; pass "
            "the taxonomy the map was built with."
        )
    small: dict[str, NDArray[Any]] = {
        "class_names": np.array(list(class_names), dtype=str),
        "colors": np.asarray(colors, np.uint8),
        "voxel_size": np.array(float(source.config.voxel_size)),
        "frame": np.array(frame),
        "horizon": np.array(horizon),
    }
    if geo is not None:
        small["T_enu_map"] = geo.T_enu_map
        o = geo.origin
        small["enu_origin"] = np.array([o.lat_deg, o.lon_deg, o.height_m])
    return small
