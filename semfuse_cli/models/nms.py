"""Non-maximum suppression (OpenCV's ``cv2.dnn`` NMS, class-aware or class-agnostic)."""

from __future__ import annotations

from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray


def nms(
    boxes: NDArray[np.float32],
    scores: NDArray[np.float32],
    class_ids: NDArray[np.int64],
    *,
    iou_threshold: float,
    max_detections: int,
    class_agnostic: bool = False,
) -> NDArray[np.int64]:
    """Indices of the boxes NMS keeps, best score first.

    A box is suppressed when its IoU with a higher-scoring kept box (of the same class,
    unless ``class_agnostic``) exceeds ``iou_threshold``.

    Args:
        boxes: ``(M, 4)`` as ``x_min, y_min, x_max, y_max``.
        scores: ``(M,)``.
        class_ids: ``(M,)``.
        iou_threshold: IoU above which a box is suppressed.
        max_detections: keep at most this many.
        class_agnostic: suppress across classes.

    Returns:
        ``(k,) int64`` indices into the inputs, ``k <= max_detections``.
    """
    if boxes.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    # OpenCV wants (x, y, w, h); float64 keeps large pixel coordinates exact.
    xywh = np.empty((boxes.shape[0], 4), dtype=np.float64)
    xywh[:, :2] = boxes[:, :2]
    xywh[:, 2:] = np.maximum(boxes[:, 2:] - boxes[:, :2], 0.0)
    scores32 = np.ascontiguousarray(scores, dtype=np.float32)
    if class_agnostic:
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
    return order[:max_detections]
