"""Non-maximum suppression (OpenCV's ``cv2.dnn`` NMS, class-aware or class-agnostic)."""

from __future__ import annotations

from typing import Any, Protocol, cast

import cv2
import numpy as np

from semfuse_cli._arrays import F32, I64


class NmsSettings(Protocol):
    """The NMS thresholds, as a manifest's ``postprocess`` and a decoder's context carry them."""

    @property
    def nms_iou_threshold(self) -> float: ...

    @property
    def max_detections(self) -> int: ...

    @property
    def class_agnostic_nms(self) -> bool: ...


def nms(boxes: F32, scores: F32, class_ids: I64, *, settings: NmsSettings) -> I64:
    """Indices of the boxes NMS keeps, best score first.

    A box is suppressed when its IoU with a higher-scoring kept box (of the same class,
    unless ``settings.class_agnostic_nms``) exceeds ``settings.nms_iou_threshold``; at most
    ``settings.max_detections`` are kept.

    Args:
        boxes: ``(M, 4)`` as ``x_min, y_min, x_max, y_max``.
        scores: ``(M,)``.
        class_ids: ``(M,)``.
        settings: the thresholds.

    Returns:
        ``(k,) int64`` indices into the inputs, ``k <= settings.max_detections``.
    """
    if boxes.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    # OpenCV wants (x, y, w, h); float64 keeps large pixel coordinates exact.
    xywh = np.empty((boxes.shape[0], 4), dtype=np.float64)
    xywh[:, :2] = boxes[:, :2]
    xywh[:, 2:] = np.maximum(boxes[:, 2:] - boxes[:, :2], 0.0)
    scores32 = np.ascontiguousarray(scores, dtype=np.float32)
    iou_threshold = settings.nms_iou_threshold
    if settings.class_agnostic_nms:
        kept = cv2.dnn.NMSBoxes(cast(Any, xywh), cast(Any, scores32), 0.0, iou_threshold)
    else:
        kept = cv2.dnn.NMSBoxesBatched(
            cast(Any, xywh),
            cast(Any, scores32),
            cast(Any, class_ids.astype(np.int32)),
            0.0,
            iou_threshold,
        )
    order = np.asarray(kept, dtype=np.int64).reshape(-1)
    # OpenCV returns them by descending score already; make ties deterministic anyway.
    order = order[np.argsort(-scores32[order], kind="stable")]
    return order[: settings.max_detections]
