"""Read-out of voxel estimates, shared by maps in memory and maps streamed from tiles.

Both call the same functions on the same chunks (``CHUNK_ROWS`` voxels of the key-sorted
voxels with evidence), so a streamed export is bit-identical to the in-memory snapshot:
numpy's reductions take other code paths for very short arrays, so equal values need equal
chunking, not just equal formulas.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64, U32, U64, Bool
from semfuse_cli.mapping import _keys
from semfuse_cli.mapping._window import WindowEvidence
from semfuse_cli.mapping.config import Horizon, MapConfig
from semfuse_cli.mapping.errors import MapHorizonError
from semfuse_cli.mapping.log_bayes import entropy, log_normalize
from semfuse_cli.mapping.snapshot import VoxelSnapshot

#: Voxels per chunk when reading a whole map out, bounding the temporaries.
CHUNK_ROWS = 1 << 16


def require_horizon(config: MapConfig, horizon: Horizon) -> None:
    """Raise :class:`MapHorizonError` unless a map with ``config`` keeps ``horizon``."""
    if horizon not in ("short", "long"):
        raise MapHorizonError(f"horizon must be 'short' or 'long', got {horizon!r}.")
    if horizon == "short" and not config.keeps_short:
        raise MapHorizonError(
            "this map keeps no short horizon (MapConfig.horizon_scans = 0); query "
            "horizon='long', or build the map with horizon_scans >= 1."
        )
    if horizon == "long" and not config.keeps_long:
        raise MapHorizonError(
            "this map keeps no infinite-horizon estimate (MapConfig.eviction = 'drop' "
            "discards scans that leave the window); query horizon='short', or build the map "
            "with eviction='fold'."
        )


def has_evidence(
    horizon: Horizon,
    num_folded: U32 | None,
    window: WindowEvidence | None,
    ids: NDArray[Any],
) -> Bool:
    """Whether each voxel holds evidence for ``horizon``: folded scans (long horizon) or
    window observations (non-dynamic ones for the long horizon).

    Args:
        num_folded: the voxels' fold counts (long horizon), else None.
        window: the window's evidence when the map keeps one.
        ids: the voxels' ids in ``window`` (map rows or keys).
    """
    found = np.zeros(ids.shape[0], dtype=np.bool_)
    if horizon == "long" and num_folded is not None:
        found |= num_folded > 0
    if window is not None:
        inside, pos = window.lookup(ids)
        if horizon == "long":
            inside[inside] = window.has_static[pos[inside]]
        found |= inside
    return found


def estimate(
    horizon: Horizon,
    folded: F32 | None,
    window: WindowEvidence | None,
    ids: NDArray[Any],
    num_classes: int,
) -> F32:
    """Normalised log-probabilities ``(R, C)`` of voxels (uniform where no evidence).

    Args:
        folded: the voxels' folded estimates (long horizon), else None.
        window, ids: as for :func:`has_evidence`.
    """
    if horizon == "long" and folded is not None:
        acc = folded.astype(np.float32)
    else:
        acc = np.zeros((ids.shape[0], num_classes), dtype=np.float32)
    if window is not None:
        inside, pos = window.lookup(ids)
        acc[inside] += (window.static if horizon == "long" else window.total)[pos[inside]]
    return log_normalize(acc)


def snapshot_part(
    horizon: Horizon,
    voxel_size: float,
    *,
    keys: U64,
    cols: dict[str, NDArray[Any]],
    log_probs: F32,
    stamps: I64,
) -> VoxelSnapshot:
    """A snapshot of one chunk of key-sorted voxels with their estimates."""
    idx = _keys.unpack(keys)
    return VoxelSnapshot(
        voxel_size=float(voxel_size),
        horizon=horizon,
        keys=idx,
        centers=((idx.astype(np.float64) + 0.5) * voxel_size).astype(np.float32),
        means=cols["mean"],
        log_probs=log_probs,
        labels=np.argmax(log_probs, axis=1).astype(np.uint8),
        counts=cols["num_points"],
        scan_counts=cols["num_scans"],
        first_ns=stamps[cols["first_scan"]],
        last_ns=stamps[cols["last_scan"]],
        entropy=entropy(log_probs),
    )


def concatenate(
    parts: list[VoxelSnapshot], horizon: Horizon, voxel_size: float, num_classes: int
) -> VoxelSnapshot:
    """One snapshot of consecutive parts."""

    def cat(name: str, empty: NDArray[Any]) -> NDArray[Any]:
        arrays = [getattr(p, name) for p in parts]
        return np.concatenate(arrays) if arrays else empty

    c = num_classes
    return VoxelSnapshot(
        voxel_size=float(voxel_size),
        horizon=horizon,
        keys=cat("keys", np.zeros((0, 3), np.int32)),
        centers=cat("centers", np.zeros((0, 3), np.float32)),
        means=cat("means", np.zeros((0, 3), np.float32)),
        log_probs=cat("log_probs", np.zeros((0, c), np.float32)),
        labels=cat("labels", np.zeros(0, np.uint8)),
        counts=cat("counts", np.zeros(0, np.uint32)),
        scan_counts=cat("scan_counts", np.zeros(0, np.uint32)),
        first_ns=cat("first_ns", np.zeros(0, np.int64)),
        last_ns=cat("last_ns", np.zeros(0, np.int64)),
        entropy=cat("entropy", np.zeros(0, np.float32)),
    )
