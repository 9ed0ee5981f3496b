"""``resize: tile``: a wide frame through a square (or narrow) model input in several
overlapping tiles instead of one letterboxed copy.

The frame is scaled so that its height is the input height (aspect kept); tiles of the
input width then cover its width, the first at the left edge, the last at the right edge,
the others spaced evenly between (``ceil(W' / w)`` tiles: two for a 16:9 frame in a square
input). A letterbox shrinks the frame to fit the input's width (a 16:9 frame fills 56 % of a
square input's height); tiles keep the input's full resolution on the frame, at the cost of
one inference per tile.

* Segmentation (:func:`tiled_scores`): each tile's fused scores return to its pixels,
  overlaps are averaged, and the result is scaled to the frame.
* Detection (:func:`tiled_boxes`): each tile's boxes return to frame pixels; the caller's
  NMS then merges an object that two tiles both found in their overlap.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from semfuse_cli._arrays import F32, I64, U8
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models.manifest import ImageInputSpec

#: Threads a tiled model's tiles run on side by side (and LiteRT interpreters it keeps).
TILE_THREADS = 2

#: A detector's raw result on one tile: boxes ``(M, 4)`` in tile pixels, model class ids
#: ``(M,)`` and scores ``(M,)``.
TileBoxes = tuple[F32, I64, F32]

#: Runs a function over the tiles, results in tile order: ``map``, or an executor's ``map``.
TileMap = Callable[..., Iterable[Any]]


def tile_offsets(width: int, tile: int) -> list[int]:
    """Left edges of the tiles that cover ``width`` pixels with tiles ``tile`` wide."""
    if width <= tile:
        return [0]
    count = math.ceil(width / tile)
    return [round(i * (width - tile) / (count - 1)) for i in range(count)]


@dataclass(frozen=True, slots=True, eq=False)
class TileLayout:
    """The frame scaled to the input height, and where its tiles sit.

    Attributes:
        scaled: ``(h_in, W', ...)`` the frame's pixels at the input height.
        offsets: left edge of each tile in ``scaled``.
        scale_x, scale_y: ``scaled`` pixels per frame pixel (``scale_x`` differs where a
            frame narrower than the input is stretched to its width).
    """

    scaled: U8
    offsets: list[int]
    scale_x: float
    scale_y: float

    @classmethod
    def of(cls, pixels: U8, spec: ImageInputSpec) -> TileLayout:
        height, width = pixels.shape[:2]
        scale = spec.height / height
        scaled_w = max(spec.width, round(width * scale))
        interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        scaled = cv2.resize(pixels, (scaled_w, spec.height), interpolation=interpolation)
        offsets = tile_offsets(scaled_w, spec.width)
        return cls(np.asarray(scaled), offsets, scaled_w / width, scale)

    def tiles(self, image: ImageFrame, tile_width: int) -> Iterator[tuple[int, ImageFrame]]:
        """``(left edge, tile frame)`` of each tile, the tile ``tile_width`` wide."""
        for x0 in self.offsets:
            crop = np.ascontiguousarray(self.scaled[:, x0 : x0 + tile_width])
            yield x0, dataclasses.replace(image, pixels=crop)


def tiled_scores(
    image: ImageFrame,
    spec: ImageInputSpec,
    tile_scores: Callable[[ImageFrame], F32],
    mapper: TileMap = map,
) -> F32:
    """``(H, W, C)`` scores of ``image`` from ``tile_scores`` (a tile frame of the input size
    -> its ``(h_in, w_in, C)`` scores), averaged where tiles overlap; ``mapper`` runs
    ``tile_scores`` over the tiles (in order: an executor's ``map`` runs them at once)."""
    pixels = np.asarray(image.pixels)
    height, width = pixels.shape[:2]
    layout = TileLayout.of(pixels, spec)
    scaled_w = layout.scaled.shape[1]
    canvas: F32 | None = None
    weight = np.zeros(scaled_w, np.float32)
    tiles = list(layout.tiles(image, spec.width))
    for (x0, _), scores in zip(tiles, mapper(tile_scores, [t for _, t in tiles]), strict=True):
        if canvas is None:
            canvas = np.zeros((spec.height, scaled_w, scores.shape[2]), np.float32)
        canvas[:, x0 : x0 + spec.width] += scores
        weight[x0 : x0 + spec.width] += 1.0
    assert canvas is not None
    canvas /= weight[None, :, None]
    out = cv2.resize(canvas, (width, height), interpolation=cv2.INTER_LINEAR)
    return np.asarray(out.reshape(height, width, -1), dtype=np.float32)


def tiled_boxes(
    image: ImageFrame,
    spec: ImageInputSpec,
    tile_boxes: Callable[[ImageFrame], TileBoxes],
    mapper: TileMap = map,
) -> TileBoxes:
    """Every tile's boxes from ``tile_boxes`` (a tile frame of the input size -> its raw
    boxes), in frame pixels and clipped to the frame; not yet merged across tiles;
    ``mapper`` as in :func:`tiled_scores`."""
    pixels = np.asarray(image.pixels)
    height, width = pixels.shape[:2]
    layout = TileLayout.of(pixels, spec)
    boxes, ids, scores = [], [], []
    tiles = list(layout.tiles(image, spec.width))
    results = mapper(tile_boxes, [t for _, t in tiles])
    for (x0, _), (tile_b, tile_ids, tile_scores) in zip(tiles, results, strict=True):
        boxes.append(tile_b + np.array([x0, 0, x0, 0], np.float32))
        ids.append(tile_ids)
        scores.append(tile_scores)
    out = np.concatenate(boxes) / np.array([layout.scale_x, layout.scale_y] * 2, np.float32)
    out[:, [0, 2]] = np.clip(out[:, [0, 2]], 0.0, width)
    out[:, [1, 3]] = np.clip(out[:, [1, 3]], 0.0, height)
    return (
        out.astype(np.float32),
        np.concatenate(ids).astype(np.int64),
        np.concatenate(scores).astype(np.float32),
    )
