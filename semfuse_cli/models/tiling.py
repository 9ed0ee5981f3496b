"""``resize: tile``: a wide frame through a square (or narrow) segmentation input in
several overlapping tiles instead of one letterboxed copy.

The frame is scaled so that its height is the input height (aspect kept); tiles of the
input width then cover its width, the first at the left edge, the last at the right edge,
the others spaced evenly between (``ceil(W' / w)`` tiles: two for a 16:9 frame in a square
input). Each tile's fused scores return to its pixels, overlaps are averaged, and the
result is scaled to the frame. A letterbox shrinks the frame to fit the input's width (a
16:9 frame fills 56 % of a square input's height); tiles keep the input's full resolution on
the frame, at the cost of one inference per tile.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models.manifest import ImageInputSpec


def tile_offsets(width: int, tile: int) -> list[int]:
    """Left edges of the tiles that cover ``width`` pixels with tiles ``tile`` wide."""
    if width <= tile:
        return [0]
    count = math.ceil(width / tile)
    return [round(i * (width - tile) / (count - 1)) for i in range(count)]


def tiled_scores(
    image: ImageFrame,
    spec: ImageInputSpec,
    tile_scores: Callable[[ImageFrame], NDArray[np.float32]],
) -> NDArray[np.float32]:
    """``(H, W, C)`` scores of ``image`` from ``tile_scores`` (a tile frame of the input size
    -> its ``(h_in, w_in, C)`` scores), averaged where tiles overlap."""
    pixels = np.asarray(image.pixels)
    height, width = pixels.shape[:2]
    scale = spec.height / height
    scaled_w = max(spec.width, round(width * scale))
    interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    scaled = cv2.resize(pixels, (scaled_w, spec.height), interpolation=interpolation)
    offsets = tile_offsets(scaled_w, spec.width)
    canvas: NDArray[np.float32] | None = None
    weight = np.zeros(scaled_w, np.float32)
    for x0 in offsets:
        crop = np.ascontiguousarray(scaled[:, x0 : x0 + spec.width])
        scores = tile_scores(dataclasses.replace(image, pixels=crop))
        if canvas is None:
            canvas = np.zeros((spec.height, scaled_w, scores.shape[2]), np.float32)
        canvas[:, x0 : x0 + spec.width] += scores
        weight[x0 : x0 + spec.width] += 1.0
    assert canvas is not None
    canvas /= weight[None, :, None]
    out = cv2.resize(canvas, (width, height), interpolation=cv2.INTER_LINEAR)
    return np.asarray(out.reshape(height, width, -1), dtype=np.float32)
