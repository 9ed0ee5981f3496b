"""Instance paste: the rare-class points of one training image, pasted into another.

Persons and bicycles are a few pixels of a few images, always in the places the cameras
saw them. Pasting them into other scans shows the network the object itself in many
contexts instead of the street around it, the instance-level augmentation of LiDAR
segmentation (PolarMix's rotate-pasting, the ground-truth sampling of LiDAR detectors),
here with pseudo-labels:

1. the bank: every training image with at least ``min_pixels`` pixels of a rare class
   (:func:`rare_classes`: less than ``rare_share`` of all labeled pixels);
2. a batch image, with probability ``prob``, takes the rare-class pixels of a bank image,
   turned about the sensor's z axis by a random number of columns (:func:`turn`), in the
   same rows: each keeps its range, elevation and height, so it is a point the sensor could
   have seen at that azimuth;
3. a pasted pixel replaces the image's own where the image has none there or where the
   pasted point is nearer (it occludes what was behind it); the pixel's label becomes its
   pseudo-label.

Example::

    bank = InstanceBank.of(data.class_pixels, rare_classes(data.class_pixels, 0.02), 10)
    paste_instances(xb, yb, vb, data, bank, rng=rng, prob=0.5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from semfuse_cli._arrays import F32, I64, U8, Bool
from semfuse_cli.models.manifest import LIDAR_CHANNELS

_RANGE = LIDAR_CHANNELS.index("range")
_X, _Y = LIDAR_CHANNELS.index("x"), LIDAR_CHANNELS.index("y")


class Images(Protocol):
    """The training images (a :class:`~semfuse_cli.adaptation.dataset.TrainingSet`)."""

    @property
    def x(self) -> F32: ...

    @property
    def y(self) -> U8: ...


def rare_classes(class_pixels: I64, rare_share: float) -> Bool:
    """``(C,)`` the classes with labeled pixels but less than ``rare_share`` of them."""
    total = class_pixels.sum(axis=0)
    share = total / max(int(total.sum()), 1)
    return np.asarray((total > 0) & (share < rare_share))


def turn(x: F32, k: int) -> F32:
    """``(5, h, w)`` raw channels turned about z by ``k`` columns: column ``u`` looks at
    azimuth ``pi (1 - 2 u / w)``, so rolling by ``k`` turns the scan by ``-2 pi k / w``
    and ``x``/``y`` turn with it."""
    phi = -2.0 * math.pi * k / x.shape[-1]
    c, s = math.cos(phi), math.sin(phi)
    out = np.roll(x, k, axis=-1)
    px, py = out[_X].copy(), out[_Y].copy()
    out[_X], out[_Y] = c * px - s * py, s * px + c * py
    return out


@dataclass(frozen=True, slots=True)
class InstanceBank:
    """The images to paste from (their indices) and which classes are pasted."""

    images: I64
    rare: Bool

    @classmethod
    def of(cls, class_pixels: I64, rare: Bool, min_pixels: int) -> InstanceBank:
        has = (class_pixels[:, rare] >= min_pixels).any(axis=1)
        return cls(np.flatnonzero(has).astype(np.int64), rare)


def paste_instances(
    x: F32,
    y: U8,
    valid: Bool,
    data: Images,
    bank: InstanceBank,
    *,
    rng: np.random.Generator,
    prob: float,
) -> int:
    """Paste into a batch of raw images, in place (module doc); returns the pixels pasted."""
    if bank.images.size == 0 or prob <= 0:
        return 0
    c = bank.rare.shape[0]
    pasted = 0
    for i in range(x.shape[0]):
        if rng.random() >= prob:
            continue
        j = int(bank.images[rng.integers(bank.images.size)])
        k = int(rng.integers(x.shape[-1]))
        src_y = np.roll(data.y[j], k, axis=-1)
        mask = (src_y < c) & bank.rare[np.minimum(src_y, c - 1)]
        src_x = turn(np.asarray(data.x[j]), k)
        put = mask & (~valid[i] | (src_x[_RANGE] < x[i, _RANGE]))
        x[i][:, put] = src_x[:, put]
        y[i][put] = src_y[put]
        valid[i][put] = True
        pasted += int(put.sum())
    return pasted
