"""Confusion matrix and IoU (paper Sec. IV-B): ``IoU_c = TP_c / (TP_c + FP_c + FN_c)``.

Rows are ground-truth classes ``0..C-1``, columns the predicted classes ``0..C-1`` plus a
last "no prediction" column for points whose prediction is unlabeled (a source that did not
label the point, e.g. image labels outside the camera's view). Points whose ground truth is
not a scored class are ignored, as in semantic-kitti-api: their predictions are no false
positives. A point predicted as unlabeled is a false negative of its true class.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64, I64, Bool, Ints
from semfuse_cli.evaluation.errors import EvaluationError


def confusion_codes(gt: Ints, pred: Ints, num_classes: int) -> tuple[I64, Bool]:
    """Flat cell index ``gt * (C + 1) + pred_column`` of each point, and which points count.

    ``pred_column`` is the predicted class, or ``C`` for a prediction outside ``0..C-1``.
    Points whose ``gt`` is outside ``0..C-1`` do not count (their code is 0, masked out).
    """
    g = gt.astype(np.int64, copy=False)
    p = pred.astype(np.int64, copy=False)
    counted = (g >= 0) & (g < num_classes)
    column = np.where((p >= 0) & (p < num_classes), p, num_classes)
    return np.where(counted, g * (num_classes + 1) + column, 0), counted


def confusion_matrix(
    predicted: Ints,
    truth: Ints,
    num_classes: int,
    mask: Bool | None = None,
) -> I64:
    """``(C, C + 1) int64`` counts of (truth, prediction) of two label arrays of one shape.

    Args:
        predicted, truth: label arrays of one shape (any integer dtype, e.g. images).
        num_classes: ``C``; truth outside ``0..C-1`` is ignored, a prediction outside it
            counts in the no-prediction column.
        mask: optional bool array of the same shape selecting what to count.
    """
    p = np.asarray(predicted).ravel()
    t = np.asarray(truth).ravel()
    if p.shape != t.shape:
        raise EvaluationError(
            f"predicted and ground-truth labels differ in size: {p.size} vs {t.size}."
        )
    codes, counted = confusion_codes(t, p, num_classes)
    if mask is not None:
        m = np.asarray(mask, dtype=bool).ravel()
        if m.shape != t.shape:
            raise EvaluationError(f"the mask has {m.size} entries, the labels {t.size}.")
        counted &= m
    cells = num_classes * (num_classes + 1)
    counts = np.bincount(codes[counted], minlength=cells)
    return counts.reshape(num_classes, num_classes + 1).astype(np.int64)


def iou_from_counts(counts: ArrayLike) -> F64:
    """Per-class IoU of a ``(C, C+1)`` confusion matrix (rows ground truth).

    ``TP_c`` is the diagonal, ``FP_c`` the rest of predicted column ``c``, ``FN_c`` the rest
    of row ``c`` including the no-prediction column. Classes with ``TP + FP + FN = 0``
    (absent from both ground truth and prediction) are NaN.

    Returns:
        ``(C,) float64`` IoU in ``[0, 1]`` or NaN.
    """
    cm = np.asarray(counts, dtype=np.float64)
    if cm.ndim != 2 or cm.shape[1] != cm.shape[0] + 1:
        raise EvaluationError(
            f"a confusion matrix must have shape (C, C+1) (ground truth x prediction plus a "
            f"no-prediction column), got {cm.shape}."
        )
    c = cm.shape[0]
    tp = np.diagonal(cm[:, :c])
    fp = cm[:, :c].sum(axis=0) - tp
    fn = cm.sum(axis=1) - tp
    union = tp + fp + fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, tp / np.where(union > 0, union, 1.0), np.nan)


def mean_iou(iou: ArrayLike, classes: Sequence[int] | None = None) -> float:
    """Mean of the non-NaN IoUs, over ``classes`` (ids) or all; NaN when none is defined."""
    values = np.asarray(iou, dtype=np.float64)
    if classes is not None:
        values = values[np.asarray(classes, dtype=np.int64)]
    defined = values[~np.isnan(values)]
    return float(defined.mean()) if defined.size else float("nan")


class ConfusionMatrix:
    """A streaming ``(C, C+1) int64`` confusion matrix; memory does not grow with the data.

    Example::

        cm = ConfusionMatrix(15)
        for gt, pred in clouds:             # (N,) fused ids each, 255 = unlabeled
            cm.add(gt, pred)
        cm.iou(), cm.miou()
    """

    def __init__(self, num_classes: int) -> None:
        if isinstance(num_classes, bool) or not isinstance(num_classes, int) or num_classes < 1:
            raise EvaluationError(f"num_classes must be a positive integer, got {num_classes!r}.")
        self._c = num_classes
        self._counts = np.zeros((num_classes, num_classes + 1), dtype=np.int64)

    @classmethod
    def from_counts(cls, counts: ArrayLike) -> ConfusionMatrix:
        """A matrix holding given ``(C, C+1)`` non-negative integer counts."""
        arr = np.asarray(counts)
        if arr.ndim != 2 or arr.shape[1] != arr.shape[0] + 1 or arr.shape[0] < 1:
            raise EvaluationError(f"counts must have shape (C, C+1), got {arr.shape}.")
        if arr.dtype.kind not in "iu" or (arr.size and arr.min() < 0):
            raise EvaluationError("counts must be non-negative integers.")
        cm = cls(int(arr.shape[0]))
        cm._counts += arr.astype(np.int64)
        return cm

    @property
    def num_classes(self) -> int:
        """``C``."""
        return self._c

    @property
    def counts(self) -> I64:
        """A copy of the ``(C, C+1)`` counts: rows ground truth, last column no prediction."""
        return self._counts.copy()

    @property
    def total(self) -> int:
        """Number of points counted (ground truth in ``0..C-1``)."""
        return int(self._counts.sum())

    def add(self, gt: ArrayLike, pred: ArrayLike) -> None:
        """Count points: ``gt`` and ``pred`` are equal-length integer id arrays.

        Ground truth outside ``0..C-1`` is ignored; a prediction outside it counts in the
        no-prediction column.
        """
        g, p = np.asarray(gt), np.asarray(pred)
        if g.shape != p.shape or g.ndim != 1:
            raise EvaluationError(
                f"gt and pred must be 1-D arrays of equal length, got {g.shape} and {p.shape}."
            )
        if g.size and (g.dtype.kind not in "iu" or p.dtype.kind not in "iu"):
            raise EvaluationError(f"gt and pred must be integer ids, got {g.dtype} and {p.dtype}.")
        self._counts += confusion_matrix(p, g, self._c)

    def merge(self, other: ConfusionMatrix) -> None:
        """Add the counts of another matrix with the same number of classes."""
        if other.num_classes != self._c:
            raise EvaluationError(
                f"cannot merge a {other.num_classes}-class confusion matrix into a "
                f"{self._c}-class one."
            )
        self._counts += other._counts

    def iou(self) -> F64:
        """``(C,) float64`` IoU per class, NaN for classes absent from GT and prediction."""
        return iou_from_counts(self._counts)

    def miou(self, classes: Sequence[int] | None = None) -> float:
        """Mean IoU over ``classes`` (default all), NaN classes excluded."""
        return mean_iou(self.iou(), classes)
