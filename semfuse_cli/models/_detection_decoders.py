"""Built-in detection decoders.

* ``ssd_tf``: TensorFlow Object Detection API SSD exports (also MobileDet): post-NMS
  ``detection_boxes (1, N, 4)`` as normalized ``y_min, x_min, y_max, x_max``,
  ``detection_classes (1, N)`` (float class ids, 1-based COCO ids for COCO models),
  ``detection_scores (1, N)`` and ``num_detections (1,)``.
* ``torchvision``: torchvision detection exports (Faster R-CNN, RetinaNet, SSD, FCOS):
  post-NMS ``boxes (N, 4)`` as ``x_min, y_min, x_max, y_max`` in input pixels,
  ``labels (N,) int64``, ``scores (N,)``.
* ``yolov5``: raw ``(1, N, 5 + K)`` rows ``cx, cy, w, h, objectness, class scores...``;
  the score is ``objectness * class score``; NMS here.
* ``yolov8``: raw ``(1, 4 + K, N)`` columns ``cx, cy, w, h, class scores...`` (Ultralytics
  v8/v11 layout; the transposed ``(1, N, 4 + K)`` is recognized too); NMS here.
* ``yolox``: Megvii YOLOX exports ``(1, N, 5 + K)`` rows ``x, y, w, h, objectness, class
  scores...`` over the levels ``strides`` (default 8, 16, 32; cells row-major per level).
  ``decoded: false`` (default, the raw export): ``cx, cy = (x, y + cell) * stride`` and
  ``w, h = exp(w, h) * stride``; ``decoded: true``: rows are already ``cx, cy, w, h`` in
  input pixels. The score is ``objectness * class score``; NMS here.
* ``nanodet``: NanoDet (GFL head) exports, per level ``(1, N, K)`` class scores and
  ``(1, N, 4 * (reg_max + 1))`` distributions of the distances to the box sides, in strides
  from each cell's prior point; NMS here.

Params common to all: output names (see each function), ``normalized`` (boxes in ``[0, 1]``
of the input size rather than pixels) and ``class_offset`` (added to class ids, so the label
map sees the ids it is keyed by).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64
from semfuse_cli.models.decoding import (
    BoxDetections,
    DecodeContext,
    drop_batch,
    empty_detections,
    pick_output,
)
from semfuse_cli.models.errors import DecoderError
from semfuse_cli.models.nms import nms


def _scale_boxes(boxes: F32, context: DecodeContext, normalized: bool) -> F32:
    if not normalized:
        return boxes
    scale = np.array(
        [context.input_width, context.input_height, context.input_width, context.input_height],
        dtype=np.float32,
    )
    return boxes * scale


def _class_ids(classes: NDArray[Any], context: DecodeContext) -> I64:
    offset = int(context.params.get("class_offset", 0))
    return np.asarray(np.rint(classes), dtype=np.int64) + offset


def ssd_tf(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """TF Object Detection API SSD outputs (params ``boxes``, ``classes``, ``scores``,
    ``count`` name the outputs; ``box_order`` ``yxyx`` (default) or ``xyxy``; ``normalized``
    default true)."""
    boxes = drop_batch(
        pick_output(outputs, context, "boxes", ("detection_boxes",), 0),
        2,
        "detection_boxes",
        context,
    ).astype(np.float32)
    classes = drop_batch(
        pick_output(outputs, context, "classes", ("detection_classes",), 1),
        1,
        "detection_classes",
        context,
    )
    scores = drop_batch(
        pick_output(outputs, context, "scores", ("detection_scores",), 2),
        1,
        "detection_scores",
        context,
    ).astype(np.float32)
    count = boxes.shape[0]
    if "num_detections" in outputs or "count" in context.params:
        count_value = pick_output(outputs, context, "count", ("num_detections",), 3)
        count = min(count, int(np.asarray(count_value).reshape(-1)[0]))
    order = context.params.get("box_order", "yxyx")
    if order == "yxyx":
        boxes = boxes[:, [1, 0, 3, 2]]
    elif order != "xyxy":
        raise DecoderError(
            f"{context.manifest_path}: decoder.params.box_order '{order}' is not yxyx or xyxy."
        )
    boxes = _scale_boxes(boxes[:count], context, bool(context.params.get("normalized", True)))
    return BoxDetections(boxes, _class_ids(classes[:count], context), scores[:count])


def torchvision(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """torchvision detection outputs (params ``boxes``, ``labels``, ``scores`` name the
    outputs; default by those names, else graph order boxes, labels, scores)."""
    boxes = drop_batch(pick_output(outputs, context, "boxes", ("boxes",), 0), 2, "boxes", context)
    labels = drop_batch(
        pick_output(outputs, context, "labels", ("labels",), 1), 1, "labels", context
    )
    scores = drop_batch(
        pick_output(outputs, context, "scores", ("scores",), 2), 1, "scores", context
    )
    boxes = _scale_boxes(
        boxes.astype(np.float32), context, bool(context.params.get("normalized", False))
    )
    return BoxDetections(boxes, _class_ids(labels, context), scores.astype(np.float32))


def _rows(outputs: Mapping[str, NDArray[Any]], context: DecodeContext, extra: int) -> F32:
    """The raw YOLO output as ``(N, extra + K)`` rows, whichever axis holds the attributes."""
    raw = drop_batch(pick_output(outputs, context, "output"), 2, "the YOLO output", context)
    attributes = extra + context.num_classes
    transpose = context.params.get("transpose")
    if transpose is None:
        if raw.shape[1] == attributes:
            transpose = False
        elif raw.shape[0] == attributes:
            transpose = True
        else:  # the class count is unknown: attributes are the short axis (84 vs 8400)
            transpose = raw.shape[0] < raw.shape[1]
    rows = raw.T if transpose else raw
    if rows.shape[1] <= extra:
        raise DecoderError(
            f"{context.manifest_path}: YOLO output has shape {tuple(raw.shape)}; expected "
            f"{extra} box values plus class scores per candidate."
        )
    if rows.shape[1] - extra != context.num_classes:
        raise DecoderError(
            f"{context.manifest_path}: the model scores {rows.shape[1] - extra} classes (output "
            f"{tuple(raw.shape)}), but its label map covers {context.num_classes}; pick the "
            "label map of the model's training set (coco_contiguous or coco_detection for "
            "COCO's 80), or map every class in an inline label_map."
        )
    return np.asarray(rows, dtype=np.float32)


def _yolo(rows: F32, class_scores: F32, context: DecodeContext) -> BoxDetections:
    class_ids = class_scores.argmax(axis=1)
    scores = np.take_along_axis(class_scores, class_ids[:, None], axis=1)[:, 0]
    keep = scores >= context.score_threshold
    if not keep.any():
        return empty_detections()
    rows, class_ids, scores = rows[keep], class_ids[keep], scores[keep]
    half = rows[:, 2:4] / 2.0
    boxes = np.concatenate([rows[:, 0:2] - half, rows[:, 0:2] + half], axis=1)
    boxes = _scale_boxes(
        boxes.astype(np.float32), context, bool(context.params.get("normalized", False))
    )
    kept = nms(boxes, scores, class_ids, settings=context)
    return BoxDetections(
        boxes[kept], _class_ids(class_ids[kept], context), scores[kept].astype(np.float32)
    )


def yolov5(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """Raw YOLOv5-layout output (param ``output`` names it; ``transpose`` forces the axis)."""
    rows = _rows(outputs, context, extra=5)
    return _yolo(rows, rows[:, 5:] * rows[:, 4:5], context)


def yolov8(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """Raw YOLOv8-layout output (param ``output`` names it; ``transpose`` forces the axis)."""
    rows = _rows(outputs, context, extra=4)
    return _yolo(rows, rows[:, 4:], context)


def _yolox_grid(context: DecodeContext, n: int) -> tuple[F32, F32]:
    """Cell ``(N, 2)`` x, y indices and ``(N, 1)`` strides of the levels, row-major."""
    strides = [int(s) for s in context.params.get("strides", (8, 16, 32))]
    grids, steps = [], []
    for s in strides:
        h, w = context.input_height // s, context.input_width // s
        yy, xx = np.mgrid[0:h, 0:w]
        grids.append(np.stack([xx.reshape(-1), yy.reshape(-1)], axis=1))
        steps.append(np.full(h * w, s))
    total = sum(len(g) for g in grids)
    if total != n:
        raise DecoderError(
            f"{context.manifest_path}: the YOLOX output has {n} candidates, but strides "
            f"{strides} at {context.input_width} x {context.input_height} give {total}; set "
            "decoder.params.strides to the model's levels (or decoded: true)."
        )
    grid = np.concatenate(grids).astype(np.float32)
    return grid, np.concatenate(steps).astype(np.float32)[:, None]


def yolox(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """YOLOX output (params ``output`` names it; ``strides``, ``decoded``, ``transpose``)."""
    rows = _rows(outputs, context, extra=5)
    if not bool(context.params.get("decoded", False)):
        grid, stride = _yolox_grid(context, rows.shape[0])
        xy = (rows[:, 0:2] + grid) * stride
        wh = np.exp(np.minimum(rows[:, 2:4], 20.0)) * stride
        rows = np.concatenate([xy, wh, rows[:, 4:]], axis=1)
    return _yolo(rows, rows[:, 5:] * rows[:, 4:5], context)


def _nanodet_levels(
    outputs: Mapping[str, NDArray[Any]], context: DecodeContext, bins: int
) -> tuple[list[NDArray[Any]], list[NDArray[Any]]]:
    """Per-level class scores ``(N_l, K)`` and box distributions ``(N_l, 4 * bins)``, finest
    level first: the outputs named in ``params.scores`` / ``params.boxes``, else every
    output recognized by its last axis (K classes, 4 * bins bin logits)."""

    def named(param: str) -> list[NDArray[Any]] | None:
        names = context.params.get(param)
        if names is None:
            return None
        missing = [n for n in names if n not in outputs]
        if missing:
            raise DecoderError(
                f"{context.manifest_path}: decoder.params.{param} names {missing}, but the "
                f"model's outputs are {', '.join(outputs)}."
            )
        return [drop_batch(outputs[n], 2, n, context) for n in names]

    scores, boxes = named("scores"), named("boxes")
    if scores is None or boxes is None:
        flat = [np.asarray(v).reshape(-1, np.asarray(v).shape[-1]) for v in outputs.values()]
        scores = scores or [v for v in flat if v.shape[1] == context.num_classes]
        boxes = boxes or [v for v in flat if v.shape[1] == 4 * bins]
        scores.sort(key=len, reverse=True)
        boxes.sort(key=len, reverse=True)
    if not scores or len(scores) != len(boxes):
        shapes = ", ".join(f"{k} {tuple(v.shape)}" for k, v in outputs.items())
        raise DecoderError(
            f"{context.manifest_path}: NanoDet needs one class-score output (last axis "
            f"{context.num_classes}) and one box output (last axis {4 * bins}) per level; the "
            f"model has {shapes}. Name them in decoder.params.scores and decoder.params.boxes."
        )
    return scores, boxes


def nanodet(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> BoxDetections:
    """NanoDet (GFL head) outputs: per level ``(1, N, K)`` class scores and ``(1, N, 4 *
    (reg_max + 1))`` side distributions (params ``scores``, ``boxes`` name them; ``strides``
    default 8, 16, 32; ``reg_max`` 7; ``center_offset`` 0.5 cell for NanoDet-m's priors, 0 for
    NanoDet-Plus; ``sigmoid`` true when the scores are logits). Each side's distance is the
    expectation of its soft-maxed bins, in strides, from the cell's prior point."""
    reg_max = int(context.params.get("reg_max", 7))
    bins = reg_max + 1
    strides = [int(s) for s in context.params.get("strides", (8, 16, 32))]
    offset = float(context.params.get("center_offset", 0.5))
    scores, dists = _nanodet_levels(outputs, context, bins)
    if len(strides) != len(scores):
        raise DecoderError(
            f"{context.manifest_path}: the model has {len(scores)} levels but "
            f"decoder.params.strides lists {len(strides)}."
        )
    points, steps = [], []
    for stride, level in zip(strides, scores, strict=True):
        w = -(-context.input_width // stride)
        h = level.shape[0] // w
        if h * w != level.shape[0]:
            raise DecoderError(
                f"{context.manifest_path}: a NanoDet level of {level.shape[0]} cells does not "
                f"tile the {context.input_width} px wide input at stride {stride}."
            )
        yy, xx = np.mgrid[0:h, 0:w]
        points.append((np.stack([xx.ravel(), yy.ravel()], axis=1) + offset) * stride)
        steps.append(np.full(h * w, stride, np.float32))
    class_scores = np.concatenate(scores).astype(np.float32)
    if context.params.get("sigmoid", False):
        class_scores = (1.0 / (1.0 + np.exp(-class_scores))).astype(np.float32)
    logits = np.concatenate(dists).astype(np.float32).reshape(-1, 4, bins)
    logits -= logits.max(axis=2, keepdims=True)
    weights = np.exp(logits)
    weights /= weights.sum(axis=2, keepdims=True)
    sides = (weights @ np.arange(bins, dtype=np.float32)) * np.concatenate(steps)[:, None]
    centre = np.concatenate(points).astype(np.float32)
    lo, hi = centre - sides[:, 0:2], centre + sides[:, 2:4]
    rows = np.concatenate([(lo + hi) / 2.0, hi - lo], axis=1)
    return _yolo(rows, class_scores, context)
