"""Held-out metrics: IoU from the evaluation's confusion matrix, VOC-style average precision
at IoU 0.5.

Example::

    cm = ConfusionMatrix(15)
    cm.add(true_labels.ravel(), pred_labels.ravel())
    iou, miou = held_out_iou(cm)
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32, F64
from semfuse_cli.evaluation import ConfusionMatrix


def held_out_iou(cm: ConfusionMatrix) -> tuple[F64, float]:
    """Per-class IoU and their mean; NaN for classes absent from the held-out ground truth
    (a class the model only predicts there has no score on that data)."""
    present = cm.counts.sum(axis=1) > 0
    iou: F64 = np.where(present, cm.iou(), np.nan)
    return iou, float(np.nanmean(iou))


def box_iou(a: F32, b: F32) -> F64:
    """``(len(a), len(b))`` IoU of x0, y0, x1, y1 boxes."""
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:4], b[None, :, 2:4])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:4] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:4] - b[:, :2], axis=1)
    out: F64 = inter / np.maximum(area_a[:, None] + area_b[None] - inter, 1e-9)
    return out


def average_precision(
    detections: list[tuple[F32, F32]],
    truths: list[F32],
    iou_threshold: float = 0.5,
) -> tuple[float, int, F64, F64, F64]:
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


def ap_at_threshold(
    detections: list[tuple[F32, F32]],
    truths: list[F32],
    score_threshold: float,
) -> tuple[float, int, float, float]:
    """AP50 of one class (:func:`average_precision`), its number of ground-truth boxes,
    and the precision and recall of the detections scoring at least ``score_threshold``
    (NaN and 0 where none does)."""
    ap, n_gt, scores, precision, recall = average_precision(detections, truths)
    at = scores >= score_threshold
    if not at.any():
        return ap, n_gt, float("nan"), 0.0
    return ap, n_gt, float(precision[at][-1]), float(recall[at][-1])
