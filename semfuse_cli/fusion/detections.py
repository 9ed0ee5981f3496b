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

from semfuse_cli._arrays import F32, F64, Floats, Index
from semfuse_cli.frames import Detections
from semfuse_cli.fusion.errors import FusionInputError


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


def gaussian_weights(uv: Floats, center: F64, sigma: F64, score: float) -> F64:
    """``(M,)`` detection weights of positions ``(M, 2)`` for one box (module docstring)."""
    d = (np.asarray(uv, dtype=np.float64) - center) / sigma
    out: F64 = score * np.exp(-0.5 * np.einsum("ij,ij->i", d, d))
    return out


def box_weights(uv: Floats, boxes: Boxes, k: int) -> tuple[Index, F64]:
    """The positions of ``uv (M, 2)`` inside box ``k`` (edges included), as indices, and
    their Gaussian detection weights."""
    x0, y0, x1, y1 = boxes.boxes[k]
    u, v = uv[:, 0], uv[:, 1]
    inside = np.flatnonzero((u >= x0) & (u <= x1) & (v >= y0) & (v <= y1))
    center = 0.5 * (boxes.boxes[k, :2] + boxes.boxes[k, 2:])
    sigma = 0.5 * (boxes.boxes[k, 2:] - boxes.boxes[k, :2])
    return inside, gaussian_weights(uv[inside], center, sigma, float(boxes.scores[k]))


def grid_weights(rows: Index, cols: Index, boxes: Boxes, k: int) -> F64:
    """Box ``k``'s Gaussian on the pixel grid ``rows x cols``, row by row (flat).

    Separable, ``s g(v) g(u)``: one exponential per row and column instead of one per
    pixel; within rounding of :func:`gaussian_weights` at the same positions.
    """
    center = 0.5 * (boxes.boxes[k, :2] + boxes.boxes[k, 2:])
    sigma = 0.5 * (boxes.boxes[k, 2:] - boxes.boxes[k, :2])
    gx = np.exp(-0.5 * ((cols - center[0]) / sigma[0]) ** 2)
    gy = np.exp(-0.5 * ((rows - center[1]) / sigma[1]) ** 2)
    out: F64 = (boxes.scores[k] * gy[:, None] * gx[None, :]).ravel()
    return out


def points_in_boxes(uv: Floats, boxes: Boxes) -> tuple[Index, Index, F64]:
    """Every (position, box) pair with the position inside the box (edges included).

    Returns:
        ``(point (P,), box (P,), weight (P,))``: indices into ``uv`` and ``boxes`` and the
        Gaussian detection weight of each pair, grouped by box.
    """
    points: list[Index] = []
    owners: list[Index] = []
    weights: list[F64] = []
    for k in range(len(boxes)):  # K boxes, each vectorized
        inside, w = box_weights(uv, boxes, k)
        points.append(inside)
        owners.append(np.full(inside.size, k, dtype=np.intp))
        weights.append(w)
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

    def apply(self, scores: F32) -> None:
        """``scores[t] = (1 - W) scores[t] + W c_det`` for ``(M, C)`` scores, in place."""
        if self.targets.size == 0:
            return
        w = self.weight[:, None].astype(np.float32)
        mixed = (1.0 - w) * scores[self.targets] + w * self.c_det.astype(np.float32)
        scores[self.targets] = mixed


@dataclass(frozen=True, slots=True, eq=False)
class CompactVotes:
    """The pairs with a positive weight, on the targets they touch (so the sums run over
    those, not all ``H * W`` pixels).

    Attributes:
        touched: ``(T,) intp`` sorted, distinct targets with a vote.
        local: ``(P,) intp`` per pair, its target's position in ``touched``.
        class_ids: ``(P,) intp`` per pair, its box class.
        weights: ``(P,) float64`` per pair, its weight clipped to 1.
        weight: ``(T,) float64`` the combined ``W = 1 - prod(1 - w_k)`` per target.
        total: ``(T,) float64`` ``sum w_k`` per target.
    """

    touched: Index
    local: Index
    class_ids: Index
    weights: F64
    weight: F64
    total: F64

    def shares(self, num_classes: int, label_smoothing: float = 0.0) -> list[tuple[int, F64]]:
        """``(class, c_det[:, class] (T,))`` for every class with a vote (every class with
        label smoothing, ``c_det = (1 - e) c_det + e / C``).

        Each column is one ``bincount`` of that class's pairs, in input order, over
        ``total``; with one class and no smoothing that is exactly 1.
        """
        n, e = self.touched.size, label_smoothing
        voted = np.flatnonzero(np.bincount(self.class_ids, minlength=num_classes))
        out: list[tuple[int, F64]] = []
        for cls in range(num_classes) if e > 0.0 else voted.tolist():
            share: F64 = np.zeros(n)
            if e == 0.0 and voted.size == 1:
                share = np.ones(n)
            elif cls in voted:
                mine = self.class_ids == cls
                sums = np.bincount(self.local[mine], weights=self.weights[mine], minlength=n)
                share = sums.astype(np.float64, copy=False) / self.total
            if e > 0.0:
                share = (1.0 - e) * share + e / num_classes
            out.append((cls, share))
        return out


def compact_votes(
    targets: Index,
    class_ids: Index,
    weights: F64,
    num_targets: int,
) -> CompactVotes | None:
    """The pairs with a positive weight on the targets they touch; None when none has."""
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
    return CompactVotes(
        touched, local, k, w.astype(np.float64, copy=False), -np.expm1(log_keep), total
    )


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
    shares = compact.shares(num_classes, label_smoothing)
    c_det: F64 = np.zeros((compact.touched.size, num_classes))
    for cls, share in shares:
        c_det[:, cls] = share
    classes = np.array([cls for cls, _ in shares], dtype=np.intp)
    return DetectionVotes(compact.touched, compact.weight, c_det, classes)
