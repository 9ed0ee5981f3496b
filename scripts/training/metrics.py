"""Held-out metrics: confusion-matrix IoU and VOC-style average precision at IoU 0.5.

Example::

    cm = confusion(pred_labels, true_labels, 15)
    iou, miou = iou_from_confusion(cm)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def confusion(pred: NDArray[np.integer], true: NDArray[np.integer], k: int) -> NDArray[np.int64]:
    """``(k, k)`` counts, rows true, columns predicted; true labels >= k are ignored."""
    p, t = pred.reshape(-1).astype(np.int64), true.reshape(-1).astype(np.int64)
    keep = t < k
    return np.bincount(t[keep] * k + p[keep], minlength=k * k).reshape(k, k)


def iou_from_confusion(cm: NDArray[np.int64]) -> tuple[NDArray[np.float64], float]:
    """Per-class IoU (NaN for classes absent from the ground truth) and their mean."""
    tp = np.diag(cm).astype(np.float64)
    gt = cm.sum(1).astype(np.float64)
    union = gt + cm.sum(0) - tp
    iou = np.where(gt > 0, tp / np.maximum(union, 1), np.nan)
    return iou, float(np.nanmean(iou))


def box_iou(a: NDArray[np.float32], b: NDArray[np.float32]) -> NDArray[np.float64]:
    """``(len(a), len(b))`` IoU of x0, y0, x1, y1 boxes."""
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:4], b[None, :, 2:4])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:4] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:4] - b[:, :2], axis=1)
    out: NDArray[np.float64] = inter / np.maximum(area_a[:, None] + area_b[None] - inter, 1e-9)
    return out


def average_precision(
    detections: list[tuple[NDArray[np.float32], NDArray[np.float32]]],
    truths: list[NDArray[np.float32]],
    iou_threshold: float = 0.5,
) -> tuple[float, int, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """VOC all-point AP of one class over images.

    Args:
        detections: per image ``(boxes (M, 4), scores (M,))``.
        truths: per image ``(G, 4)`` ground-truth boxes.

    Returns:
        AP, number of ground-truth boxes, and the scores, precision and recall curves.
    """
    rows: list[tuple[float, bool]] = []
    n_gt = sum(len(t) for t in truths)
    for (boxes, scores), gt in zip(detections, truths, strict=True):
        order = np.argsort(-scores, kind="stable")
        used = np.zeros(len(gt), bool)
        ious = box_iou(boxes[order], gt) if len(gt) and len(boxes) else None
        for i, j in enumerate(order):
            hit = False
            if ious is not None:
                cand = np.where(~used, ious[i], -1.0)
                best = int(np.argmax(cand))
                if cand[best] >= iou_threshold:
                    used[best], hit = True, True
            rows.append((float(scores[j]), hit))
    if n_gt == 0:
        return float("nan"), 0, np.zeros(0), np.zeros(0), np.zeros(0)
    rows.sort(key=lambda r: -r[0])
    sc = np.array([r[0] for r in rows])
    tp = np.cumsum([r[1] for r in rows]).astype(np.float64)
    fp = np.cumsum([not r[1] for r in rows]).astype(np.float64)
    recall = tp / n_gt
    precision = tp / np.maximum(tp + fp, 1e-9)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    idx = np.where(mrec[1:] != mrec[:-1])[0]
    ap = float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))
    return ap, n_gt, sc, precision, recall
