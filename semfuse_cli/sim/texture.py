"""Procedural surface texture: two octaves of hashed value noise on world coordinates.

Blocky cell noise (no interpolation) is enough at camera resolution and costs a few integer
operations per pixel; the cell size comes from the material.
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32, I32

_P1, _P2, _P3 = np.uint32(73856093), np.uint32(19349663), np.uint32(83492791)


def _hash01(ix: I32, iy: I32, iz: I32) -> F32:
    """Uniform ``[-1, 1)`` value per integer cell (wrapping 32-bit arithmetic)."""
    h = (ix.view(np.uint32) * _P1) ^ (iy.view(np.uint32) * _P2) ^ (iz.view(np.uint32) * _P3)
    h ^= h >> np.uint32(13)
    h *= np.uint32(1274126177)
    h ^= h >> np.uint32(16)
    out = (h & np.uint32(0xFFFF)).astype(np.float32) * np.float32(2.0 / 65536.0)
    return np.asarray(out - np.float32(1.0), np.float32)


def value_noise(points: F32, inv_scale: F32) -> F32:
    """``(N,)`` noise in about ``[-1, 1]`` at ``points (N, 3)``, cell size ``1 / inv_scale``."""
    fine = np.floor(points * inv_scale[:, None]).astype(np.int32)
    coarse = fine >> 3
    n1 = _hash01(fine[:, 0], fine[:, 1], fine[:, 2])
    n2 = _hash01(coarse[:, 0], coarse[:, 1], coarse[:, 2])
    return np.float32(0.55) * n1 + np.float32(0.45) * n2
