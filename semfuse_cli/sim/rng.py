"""Deterministic random streams: one generator per (seed, purpose, index).

Every random draw of a simulation comes from ``stream(seed, "lidar", sweep_index)`` and the
like, so a sensor's noise depends only on the seed and its own frame index: turning the
thermal camera off or shortening the flight does not change what the LiDAR sees.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream(seed: int, purpose: str, *index: int) -> np.random.Generator:
    """A fresh generator for ``purpose`` (a short name) and integer ``index`` values."""
    key = (zlib.crc32(purpose.encode()), *(int(i) for i in index))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed), spawn_key=key)))


class NoiseBank:
    """Standard-normal noise drawn once and reused at a random offset per frame.

    Drawing 1.2 M Gaussian samples per colour frame is a large share of its noise model;
    slicing a pre-drawn bank at a random offset costs nothing and is statistically the same
    per frame (white, N(0, 1)), only correlated between frames through shifted reuse, which
    no consumer can notice.
    """

    def __init__(self, size: int, seed: int, purpose: str) -> None:
        self._size = size
        self._bank = stream(seed, purpose).standard_normal(size + _BANK_SLACK, dtype=np.float32)

    def take(self, rng: np.random.Generator) -> np.ndarray:
        """``(size,) float32`` N(0, 1) samples (a read-only view)."""
        start = int(rng.integers(0, _BANK_SLACK))
        view = self._bank[start : start + self._size]
        view.flags.writeable = False
        return view


_BANK_SLACK = 1 << 16
