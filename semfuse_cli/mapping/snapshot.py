"""A read-only export of a map's voxels for one time horizon."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, I32, I64, U8, U32
from semfuse_cli.mapping.config import Horizon


@dataclass(frozen=True, slots=True, eq=False)
class VoxelSnapshot:
    """The voxels of a map that hold evidence for one horizon, sorted by voxel index.

    Attributes:
        voxel_size: voxel edge length in metres.
        horizon: ``"short"`` (the last ``n`` scans) or ``"long"`` (infinite horizon).
        keys: ``(V, 3) int32`` voxel indices ``floor(xyz / voxel_size)``, lexicographic order.
        centers: ``(V, 3) float32`` voxel centres ``(keys + 0.5) * voxel_size``, m.
        means: ``(V, 3) float32`` mean position of all points that fell into each voxel, m.
        log_probs: ``(V, C) float32`` normalised class log-probabilities ``L`` (Eq. 12).
        labels: ``(V,) uint8`` most likely class, ``argmax(log_probs)``.
        counts: ``(V,) uint32`` points fused into each voxel over the whole run.
        scan_counts: ``(V,) uint32`` scans that observed each voxel over the whole run.
        first_ns: ``(V,) int64`` stamp of the first observing scan, ns.
        last_ns: ``(V,) int64`` stamp of the last observing scan, ns.
        entropy: ``(V,) float32`` entropy of the class distribution in nats, in [0, log C].
    """

    voxel_size: float
    horizon: Horizon
    keys: I32
    centers: F32
    means: F32
    log_probs: F32
    labels: U8
    counts: U32
    scan_counts: U32
    first_ns: I64
    last_ns: I64
    entropy: F32

    @property
    def num_voxels(self) -> int:
        return int(self.keys.shape[0])

    @property
    def num_classes(self) -> int:
        return int(self.log_probs.shape[1])

    @property
    def probs(self) -> F32:
        """``(V, C) float32`` class probabilities ``exp(log_probs)`` (Eq. 13)."""
        out: F32 = np.exp(self.log_probs)
        return out
