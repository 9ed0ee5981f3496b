"""2-D ground-truth boxes of persons, bicycles, cars and trucks from per-pixel instances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import I64, U8, U32
from semfuse_cli.frames import Detections


@dataclass(frozen=True, slots=True, eq=False)
class Boxes:
    """Ground-truth boxes of one image: ``detections`` (score 1), and per box the object's
    ``instance_ids (K,) uint32`` and ``pixels (K,) int64`` visible pixel count."""

    detections: Detections
    instance_ids: U32
    pixels: I64


def boxes_from_instances(
    stamp_ns: int,
    frame_id: str,
    instance: U32,
    instance_class: U8,
    *,
    boxed: tuple[int, ...],
    min_pixels: int,
) -> Boxes:
    """Tight boxes around the visible pixels of every boxed object.

    Args:
        instance: ``(H, W) uint32`` instance id per pixel (0 = none).
        instance_class: ``(I,) uint8`` class of each instance id.
        boxed: the class ids that get boxes (fused ids: person, bicycle, car, truck).
        min_pixels: objects with fewer visible pixels get no box.

    Returns:
        Boxes sorted by instance id, ``x_min, y_min, x_max, y_max`` in pixel-edge
        coordinates (a box around columns ``c0..c1`` spans ``[c0, c1 + 1)``, as detectors
        report them), fused class ids, score 1.
    """
    flat = instance.ravel()
    cls = instance_class[np.minimum(flat, instance_class.shape[0] - 1)]
    sel = np.flatnonzero((flat > 0) & np.isin(cls, np.asarray(boxed, np.uint8)))
    empty = Detections(
        stamp_ns,
        frame_id,
        np.zeros((0, 4), np.float32),
        np.zeros(0, np.int32),
        np.zeros(0, np.float32),
    )
    if sel.size == 0:
        return Boxes(empty, np.zeros(0, np.uint32), np.zeros(0, np.int64))
    w = instance.shape[1]
    rows, cols = sel // w, sel % w
    ids, inverse, counts = np.unique(flat[sel], return_inverse=True, return_counts=True)
    k = ids.shape[0]
    x0 = np.full(k, np.iinfo(np.int64).max)
    y0 = np.full(k, np.iinfo(np.int64).max)
    x1 = np.full(k, -1)
    y1 = np.full(k, -1)
    np.minimum.at(x0, inverse, cols)
    np.minimum.at(y0, inverse, rows)
    np.maximum.at(x1, inverse, cols)
    np.maximum.at(y1, inverse, rows)
    keep = counts >= min_pixels
    if not np.any(keep):
        return Boxes(empty, np.zeros(0, np.uint32), np.zeros(0, np.int64))
    boxes = np.stack([x0, y0, x1 + 1, y1 + 1], 1)[keep].astype(np.float32)
    det = Detections(
        stamp_ns,
        frame_id,
        boxes,
        instance_class[ids[keep]].astype(np.int32),
        np.ones(int(keep.sum()), np.float32),
    )
    return Boxes(det, ids[keep].astype(np.uint32), counts[keep].astype(np.int64))
