"""Detection boxes as class evidence (paper Eq. 3 and 5): box weights and their combination.

A point or pixel at ``(u, v)`` inside a box of score ``s`` gets the weight

    w_det = s * exp(-((u - u_c)^2 / (2 sx^2) + (v - v_c)^2 / (2 sy^2)))

with ``(u_c, v_c)`` the box centre and ``sx, sy`` half the box width and height (so the
weight at the middle of an edge is ``s * e^-0.5``, at a corner ``s * e^-1``).

Several boxes on one target (overlapping boxes, or RGB and thermal seeing one person) are
combined, not applied one after another: with weights ``w_k`` and class vectors ``d_k``

    W = 1 - prod_k (1 - w_k),    c_det = sum_k w_k d_k / sum_k w_k,
    c <- (1 - W) c + W c_det                                                  (Eq. 3 / 5)

One box gives Eq. 3 exactly; boxes of one class give exactly what applying Eq. 3 once per
box does, in any order; boxes of different classes share the evidence in proportion to
their weights, and the result does not depend on the order the detector listed them in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import Detections
from semfuse_cli.fusion.errors import FusionInputError

F64 = NDArray[np.float64]
Index = NDArray[np.intp]


@dataclass(frozen=True, slots=True, eq=False)
class Boxes:
    """Validated boxes of one camera with a positive area.

    Attributes:
        boxes: ``(K, 4) float64`` ``x_min, y_min, x_max, y_max`` in pixels.
        class_ids: ``(K,) intp`` fused class ids.
        scores: ``(K,) float64`` detector scores in ``[0, 1]``.
    """

    boxes: F64
    class_ids: Index
    scores: F64

    def __len__(self) -> int:
        return int(self.boxes.shape[0])

    @property
    def centers(self) -> F64:
        """``(K, 2)`` box centres."""
        return 0.5 * (self.boxes[:, :2] + self.boxes[:, 2:])

    @property
    def sigmas(self) -> F64:
        """``(K, 2)`` half widths and half heights (the Gaussian's standard deviations)."""
        return 0.5 * (self.boxes[:, 2:] - self.boxes[:, :2])


def validated_boxes(detections: Detections | None, num_classes: int, where: str) -> Boxes:
    """The boxes of ``detections`` as float64, checked; boxes without area are dropped.

    Raises:
        FusionInputError: wrong shapes, non-finite or inverted boxes, class ids outside
            ``0..C-1`` or scores outside ``[0, 1]``.
    """
    if detections is None or len(detections) == 0:
        return Boxes(np.zeros((0, 4)), np.zeros(0, dtype=np.intp), np.zeros(0))
    boxes = np.asarray(detections.boxes, dtype=np.float64)
    ids = np.asarray(detections.class_ids)
    scores = np.asarray(detections.scores, dtype=np.float64)
    k = boxes.shape[0] if boxes.ndim == 2 else -1
    if boxes.ndim != 2 or boxes.shape[1] != 4 or ids.shape != (k,) or scores.shape != (k,):
        raise FusionInputError(
            f"{where}: detections need boxes (K, 4), class_ids (K,) and scores (K,); got "
            f"{boxes.shape}, {ids.shape} and {scores.shape}."
        )
    if not np.all(np.isfinite(boxes)) or np.any(boxes[:, 2:] < boxes[:, :2]):
        raise FusionInputError(
            f"{where}: every box must be finite with x_max >= x_min and y_max >= y_min "
            "(x_min, y_min, x_max, y_max in pixels); check the detector's box decoder."
        )
    if ids.dtype.kind not in "iu" or np.any((ids < 0) | (ids >= num_classes)):
        raise FusionInputError(
            f"{where}: detection class ids must be fused ids in 0..{num_classes - 1}, got "
            f"{sorted(set(ids.tolist()))}; map the detector's labels with its label map."
        )
    if not np.all(np.isfinite(scores)) or np.any((scores < 0.0) | (scores > 1.0)):
        raise FusionInputError(f"{where}: detection scores must lie in [0, 1].")
    keep = np.all(boxes[:, 2:] > boxes[:, :2], axis=1) & (scores > 0.0)
    return Boxes(boxes[keep], ids[keep].astype(np.intp), scores[keep])


def gaussian_weights(uv: NDArray[np.floating], center: F64, sigma: F64, score: float) -> F64:
    """``(M,)`` detection weights of positions ``(M, 2)`` for one box (module docstring)."""
    d = (np.asarray(uv, dtype=np.float64) - center) / sigma
    out: F64 = score * np.exp(-0.5 * np.einsum("ij,ij->i", d, d))
    return out


def points_in_boxes(uv: NDArray[np.floating], boxes: Boxes) -> tuple[Index, Index, F64]:
    """Every (position, box) pair with the position inside the box (edges included).

    Returns:
        ``(point (P,), box (P,), weight (P,))``: indices into ``uv`` and ``boxes`` and the
        Gaussian detection weight of each pair, grouped by box.
    """
    u, v = uv[:, 0], uv[:, 1]
    points: list[Index] = []
    owners: list[Index] = []
    weights: list[F64] = []
    centers, sigmas = boxes.centers, boxes.sigmas
    for k, (x0, y0, x1, y1) in enumerate(boxes.boxes):  # K boxes, each vectorized
        inside = np.flatnonzero((u >= x0) & (u <= x1) & (v >= y0) & (v <= y1))
        points.append(inside)
        owners.append(np.full(inside.size, k, dtype=np.intp))
        weights.append(gaussian_weights(uv[inside], centers[k], sigmas[k], boxes.scores[k]))
    if not points:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0)
    return np.concatenate(points), np.concatenate(owners), np.concatenate(weights)


@dataclass(frozen=True, slots=True, eq=False)
class DetectionVotes:
    """The combined detection evidence on the targets (points or pixels) it touches.

    Attributes:
        targets: ``(T,) intp`` sorted, distinct target indices.
        weight: ``(T,) float64`` the combined ``W = 1 - prod(1 - w_k)``.
        c_det: ``(T, C) float64`` the weighted mean class vector of the boxes.
        classes: ``(U,) intp`` the classes with any vote (columns of ``c_det`` that are not
            all zero), or None (found from ``c_det``).
    """

    targets: Index
    weight: F64
    c_det: F64
    classes: Index | None = None

    def between(self, start: int, stop: int) -> DetectionVotes:
        """The votes on targets ``start <= t < stop``, renumbered from ``start``."""
        lo, hi = np.searchsorted(self.targets, [start, stop])
        return DetectionVotes(
            self.targets[lo:hi] - start, self.weight[lo:hi], self.c_det[lo:hi], self.classes
        )

    def apply(self, scores: NDArray[np.float32]) -> None:
        """``scores[t] = (1 - W) scores[t] + W c_det`` for ``(M, C)`` scores, in place."""
        if self.targets.size == 0:
            return
        w = self.weight[:, None].astype(np.float32)
        mixed = (1.0 - w) * scores[self.targets] + w * self.c_det.astype(np.float32)
        scores[self.targets] = mixed


def compact_votes(
    targets: NDArray[np.intp],
    class_ids: NDArray[np.intp],
    weights: NDArray[np.float64],
    num_targets: int,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], F64, F64, F64] | None:
    """The pairs with a positive weight, on the targets they touch (so the sums run over
    those, not all ``H * W`` pixels): ``(touched, local, class_ids, weights, log_keep,
    total)``, where ``local`` indexes ``touched`` per pair, ``log_keep = sum log(1 - w)``
    and ``total = sum w`` per touched target; None when no pair has weight."""
    use = weights > 0.0
    t, k, w = targets[use], class_ids[use], np.minimum(weights[use], 1.0)
    if t.size == 0:
        return None
    hit = np.zeros(num_targets, dtype=bool)
    hit[t] = True
    touched = np.flatnonzero(hit)
    slot = np.empty(num_targets, dtype=np.intp)
    slot[touched] = np.arange(touched.size)
    local = slot[t]
    n = touched.size
    with np.errstate(divide="ignore"):  # a weight of exactly 1 leaves nothing: log 0
        log_keep: F64 = np.bincount(local, weights=np.log1p(-w), minlength=n).astype(
            np.float64, copy=False
        )
    total: F64 = np.bincount(local, weights=w, minlength=n).astype(np.float64, copy=False)
    return touched, local, k, w.astype(np.float64, copy=False), log_keep, total


def combine_votes(
    targets: Index,
    class_ids: Index,
    weights: F64,
    *,
    num_targets: int,
    num_classes: int,
    label_smoothing: float = 0.0,
) -> DetectionVotes:
    """Combine per-(target, box) weights into :class:`DetectionVotes` (module docstring).

    Args:
        targets: ``(P,)`` target index of each pair, in ``[0, num_targets)``.
        class_ids: ``(P,)`` the pair's box class.
        weights: ``(P,)`` the pair's detection weight in ``[0, 1]``.
        num_targets: number of points or pixels.
        num_classes: ``C``.
        label_smoothing: ``c_det = (1 - e) one_hot + e / C``.
    """
    compact = compact_votes(targets, class_ids, weights, num_targets)
    if compact is None:
        return DetectionVotes(np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros((0, num_classes)))
    touched, local, k, w, log_keep, total = compact
    n = touched.size
    # One bincount over (target, class) bins; each bin sums in input order, as per class.
    sums = np.bincount(local * num_classes + k, weights=w, minlength=n * num_classes)
    c_det: F64 = sums.reshape(n, num_classes).astype(np.float64, copy=False)
    c_det /= total[:, None]
    classes = np.flatnonzero(np.bincount(k, minlength=num_classes))
    if label_smoothing > 0.0:
        c_det = (1.0 - label_smoothing) * c_det + label_smoothing / num_classes
        classes = np.arange(num_classes)
    return DetectionVotes(touched, -np.expm1(log_keep), c_det, classes)
