"""A run's map for the exports, whether it stayed in memory (``map/semantic_map.npz``) or
spilled to tiles (``map/tiles/``): both are read as a
:class:`~semfuse_cli.mapping.StoredMap`, one snapshot part at a time.

:class:`MapPoints` is the compact read-out the viewers and the report picture need (voxel
centre, label, label probability, normalized entropy: 21 bytes a voxel, a fifth of a
snapshot's), gathered part by part so that a tiled map is never held whole as a snapshot.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, U8
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.mapping import MappingError, StoredMap, VoxelSnapshot, open_stored_map
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.ply import normalized_entropy
from semfuse_cli.mapping.stored import NPZ_FILE, TILES_DIR
from semfuse_cli.mapping.stream import snapshot_parts
from semfuse_cli.mapping.tile_io import MANIFEST


@dataclass(frozen=True, slots=True, eq=False)
class MapPoints:
    """One point per voxel of a map for one horizon, in key order.

    Attributes:
        centers: ``(V, 3) float32`` voxel centres, m, map frame.
        labels: ``(V,) uint8`` fused class ids.
        probability: ``(V,) float32`` the label's probability.
        entropy: ``(V,) float32`` normalized entropy, 0 certain .. 1 uniform.
    """

    voxel_size: float
    horizon: Horizon
    num_classes: int
    centers: F32
    labels: U8
    probability: F32
    entropy: F32

    @property
    def num_voxels(self) -> int:
        return int(self.labels.shape[0])

    @classmethod
    def of(cls, snapshot: VoxelSnapshot) -> MapPoints:
        """The points of a snapshot."""
        return cls(
            voxel_size=float(snapshot.voxel_size),
            horizon=snapshot.horizon,
            num_classes=snapshot.num_classes,
            centers=snapshot.centers,
            labels=snapshot.labels,
            probability=label_probability(snapshot),
            entropy=normalized_entropy(snapshot.entropy, snapshot.num_classes),
        )


#: What the report picture and the viewers take: a snapshot, or its compact points.
MapView = VoxelSnapshot | MapPoints


def as_points(view: MapView) -> MapPoints:
    """The :class:`MapPoints` of either kind of map view."""
    return view if isinstance(view, MapPoints) else MapPoints.of(view)


def label_probability(snapshot: VoxelSnapshot) -> F32:
    """``(V,) float32`` the probability of each voxel's label."""
    if not snapshot.num_voxels:
        return np.zeros(0, np.float32)
    out: F32 = np.exp(snapshot.log_probs.max(axis=1)).astype(np.float32)
    return out


def has_map(map_dir: str | Path) -> bool:
    """Whether a run's ``map/`` folder holds a map (tiles or the npz)."""
    folder = Path(map_dir)
    return (folder / TILES_DIR / MANIFEST).is_file() or (folder / NPZ_FILE).is_file()


def open_run_map(map_dir: str | Path) -> StoredMap:
    """The map of a run's ``map/`` folder: its tiles when the run spilled, else its npz.

    Raises:
        ExportInputError: the folder holds no map.
        MapFileError: a damaged one (its message names the file).
    """
    folder = Path(map_dir)
    if not has_map(folder):
        raise ExportInputError(
            f"{folder} holds no map (neither {TILES_DIR}/{MANIFEST} nor {NPZ_FILE}); the run "
            "had no LiDAR or ran with output.map: false."
        )
    return open_stored_map(folder)


def default_horizon(source: StoredMap) -> Horizon:
    """The infinite horizon where the map keeps one, else the short one."""
    return "long" if source.config.keeps_long else "short"


def map_parts(source: StoredMap, horizon: Horizon | None = None) -> Iterator[VoxelSnapshot]:
    """The snapshot of ``source`` (``horizon``, else :func:`default_horizon`) in parts.

    Raises:
        ExportInputError: the map does not keep ``horizon``, or a tile is damaged.
    """
    try:
        yield from snapshot_parts(source, horizon or default_horizon(source))
    except MappingError as err:
        raise ExportInputError(f"cannot read the map: {err}") from err


def read_map_points(source: StoredMap, horizon: Horizon | None = None) -> MapPoints:
    """:class:`MapPoints` of ``source``, gathered one snapshot part at a time.

    Raises:
        ExportInputError: as :func:`map_parts`.
    """
    chosen = horizon or default_horizon(source)
    compact = [MapPoints.of(part) for part in map_parts(source, chosen)]
    c = source.num_classes
    return MapPoints(
        voxel_size=float(source.config.voxel_size),
        horizon=chosen,
        num_classes=c,
        centers=np.concatenate([np.zeros((0, 3), np.float32)] + [p.centers for p in compact]),
        labels=np.concatenate([np.zeros(0, np.uint8)] + [p.labels for p in compact]),
        probability=np.concatenate([np.zeros(0, np.float32)] + [p.probability for p in compact]),
        entropy=np.concatenate([np.zeros(0, np.float32)] + [p.entropy for p in compact]),
    )
