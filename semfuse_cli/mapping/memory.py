"""Memory model of the voxel map: bytes per voxel by column, the window, a flight estimate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli.mapping._store import columns
from semfuse_cli.mapping.config import MapConfig

#: Hash index bytes per voxel: 4-byte slots at a load between 1/4 and 1/2.
INDEX_BYTES_PER_VOXEL = (8, 16)
#: Capacity growth factor of the voxel rows (the most slack a map can carry).
GROWTH = 1.125


def bytes_per_voxel_by_column(num_classes: int, config: MapConfig) -> dict[str, int]:
    """Bytes of each per-voxel column for this configuration (zero-width columns omitted)."""
    out: dict[str, int] = {}
    for col in columns(num_classes, config):
        size = int(np.prod(col.row_shape, dtype=np.int64)) * col.dtype.itemsize
        if size:
            out[col.name] = size
    return out


def bytes_per_voxel(num_classes: int, config: MapConfig) -> int:
    """Bytes of one voxel row, without the hash index (8-16 B) and capacity slack."""
    return sum(bytes_per_voxel_by_column(num_classes, config).values())


def bytes_per_observation(num_classes: int, config: MapConfig) -> int:
    """Bytes one voxel observation of one scan takes in the window of the last ``n`` scans:
    its log-probabilities, its row number and its dynamic flag."""
    if not config.keeps_short:
        return 0
    return num_classes * np.dtype(config.deque_dtype).itemsize + 4 + 1


@dataclass(frozen=True, slots=True)
class MemoryEstimate:
    """Extrapolated size of a map after a flight.

    Attributes:
        num_voxels: voxels after the flight.
        bytes_rows: the voxel rows, ``num_voxels * bytes_per_voxel``.
        bytes_window: the window of the last ``n`` scans (independent of the flight length).
        bytes_total: rows with the most capacity slack (x1.125), hash index (upper bound)
            and window.
    """

    num_voxels: int
    bytes_rows: int
    bytes_window: int
    bytes_total: int


def estimate_flight_memory(
    num_classes: int,
    config: MapConfig,
    *,
    initial_voxels: int,
    new_voxels_per_scan: float,
    voxels_per_scan: float,
    num_scans: int,
) -> MemoryEstimate:
    """Linear model ``V = initial + rate * scans`` of a map over a flight, and its bytes.

    Args:
        num_classes: classes per voxel.
        config: the map settings.
        initial_voxels: voxels after the first scans (the sensor's first view).
        new_voxels_per_scan: growth rate once the first view is mapped.
        voxels_per_scan: distinct voxels one scan observes (sizes the window).
        num_scans: scans in the flight (10 minutes at 10 Hz: 6000).
    """
    voxels = round(initial_voxels + new_voxels_per_scan * num_scans)
    rows = voxels * bytes_per_voxel(num_classes, config)
    window = round(
        config.horizon_scans * voxels_per_scan * bytes_per_observation(num_classes, config)
    )
    total = int(rows * GROWTH) + voxels * INDEX_BYTES_PER_VOXEL[1] + window
    return MemoryEstimate(
        num_voxels=voxels, bytes_rows=rows, bytes_window=window, bytes_total=total
    )
