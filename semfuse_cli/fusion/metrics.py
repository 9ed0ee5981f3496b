"""Small measurement helpers for the fusion: IoU per class, Table II layout, label flicker.

The confusion matrix follows semantic-kitti-api (``np.add.at`` style, here one
``np.bincount``); rows are ground-truth classes, columns predictions, plus one last column
for predictions outside the scored classes (``unlabeled``), which count as misses.
Ground truth outside the scored classes is ignored.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.fusion.warp import Correspondence
from semfuse_cli.taxonomy import Taxonomy

#: The paper's Table II columns: header, fused class name.
TABLE_II_COLUMNS: tuple[tuple[str, str], ...] = (
    ("Build.", "building"),
    ("Road", "road"),
    ("Veg.", "vegetation"),
    ("Pers.", "person"),
    ("Bike", "bicycle"),
    ("Car", "car"),
    ("Obj.", "other_object"),
)


def confusion_matrix(
    predicted: NDArray[np.integer],
    truth: NDArray[np.integer],
    num_classes: int,
    mask: NDArray[np.bool_] | None = None,
) -> NDArray[np.int64]:
    """``(C, C + 1) int64`` counts of (truth, prediction); the last column: not a class.

    Args:
        predicted, truth: label arrays of one shape (any integer dtype).
        num_classes: ``C``; truth outside ``0..C-1`` is ignored.
        mask: optional bool array of the same shape selecting what to count.
    """
    p = np.asarray(predicted).ravel().astype(np.int64)
    t = np.asarray(truth).ravel().astype(np.int64)
    if p.shape != t.shape:
        raise FusionInputError(
            f"predicted and ground-truth labels differ in size: {p.size} vs {t.size}."
        )
    use = (t >= 0) & (t < num_classes)
    if mask is not None:
        m = np.asarray(mask, dtype=bool).ravel()
        if m.shape != t.shape:
            raise FusionInputError(f"the mask has {m.size} entries, the labels {t.size}.")
        use &= m
    p = np.where((p >= 0) & (p < num_classes), p, num_classes)[use]
    counts = np.bincount(t[use] * (num_classes + 1) + p, minlength=num_classes * (num_classes + 1))
    return counts.reshape(num_classes, num_classes + 1).astype(np.int64)


def iou_per_class(confusion: NDArray[np.int64]) -> NDArray[np.float64]:
    """``(C,)`` IoU ``TP / (TP + FP + FN)``; NaN for a class neither present nor predicted."""
    c = confusion.shape[0]
    tp = np.diag(confusion[:, :c]).astype(np.float64)
    fn = confusion.sum(axis=1) - tp
    fp = confusion[:, :c].sum(axis=0) - tp
    union = tp + fp + fn
    out: NDArray[np.float64] = np.divide(tp, union, out=np.full(c, np.nan), where=union > 0)
    return out


def table_ii(
    rows: Sequence[tuple[str, NDArray[np.float64]]],
    taxonomy: Taxonomy,
    columns: Sequence[tuple[str, str]] = TABLE_II_COLUMNS,
) -> str:
    """A Markdown table in the layout of the paper's Table II (IoU in percent, one decimal).

    ``rows`` are ``(method, iou (C,))``; Mean is over the shown columns, skipping NaN
    (a class absent from the data); absent classes show ``–``.
    """
    ids = [taxonomy.id_of(name) for _, name in columns]
    head = "| Segmentation Method | " + " | ".join(h for h, _ in columns) + " | Mean |"
    rule = "|---|" + "---:|" * (len(columns) + 1)
    lines = [head, rule]
    for name, iou in rows:
        values = [float(iou[i]) for i in ids]
        shown = [v for v in values if not math.isnan(v)]
        mean = sum(shown) / len(shown) if shown else math.nan
        cells = ["–" if math.isnan(v) else f"{100.0 * v:.1f}" for v in [*values, mean]]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def flicker_counts(
    prev_labels: NDArray[np.uint8],
    labels: NDArray[np.uint8],
    corr: Correspondence,
    select: NDArray[np.bool_],
) -> tuple[int, int]:
    """``(changed, compared)``: matched, selected pixels whose label differs from the one at
    the same scene point in the previous frame (nearest previous pixel).

    ``select`` is ``(H, W) bool``, e.g. pixels whose ground truth is a static class and
    equal to the previous ground truth there (the same scene point).
    """
    use = corr.valid & select
    if not use.any():
        return 0, 0
    col = np.rint(corr.map_x[use]).astype(np.intp)
    row = np.rint(corr.map_y[use]).astype(np.intp)
    changed = labels[use] != prev_labels[row, col]
    return int(np.count_nonzero(changed)), int(changed.size)


def same_point_mask(
    prev_truth: NDArray[np.uint8],
    truth: NDArray[np.uint8],
    corr: Correspondence,
    classes: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """``(H, W) bool``: matched pixels whose ground truth is one of ``classes`` (``(C,)``
    bool) and equal to the previous ground truth at the matched position."""
    h, w = truth.shape
    out = np.zeros((h, w), dtype=bool)
    use = corr.valid.copy()
    col = np.rint(corr.map_x[use]).astype(np.intp)
    row = np.rint(corr.map_y[use]).astype(np.intp)
    now = truth[use].astype(np.intp)
    known = now < classes.size
    ok = known & (prev_truth[row, col] == truth[use])
    ok[known] &= classes[now[known]]
    out[use] = ok
    return out
