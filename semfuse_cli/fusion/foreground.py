"""The foreground of a detection box by depth clustering (paper Sec. III-C, Fig. 7).

A box is a rectangle, so projecting it paints the background seen around the object too.
The paper clusters the points in a box "w.r.t. their distance in the camera frame" and
includes "only points within the 25 % quantile of distances per cluster". We read it as:

1. sort the depths (camera-frame ``z``) of the box's points; a gap larger than
   ``max(gap_m, gap_rel * depth)`` between consecutive depths starts a new cluster;
2. a cluster is foreground when it holds any of the box's nearest ``quantile`` fraction of
   points (the ``floor(q (n - 1))``-th nearest point and everything nearer);
3. foreground clusters are fused whole, every other cluster not at all.

So the whole person is labeled, as in the paper's Fig. 7 (c), and a wall or the ground
far behind them is not; a few stray points in front (a twig) join the foreground instead
of replacing it, because the quantile counts points, not clusters. Because clusters are
contiguous in depth, the rule is a depth limit per box: the last depth of the cluster that
holds the quantile point. ``quantile = 1`` keeps every cluster (no clustering).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


def foreground_limits(
    depth: NDArray[np.floating],
    group: NDArray[np.intp],
    num_groups: int,
    *,
    quantile: float,
    gap_m: float,
    gap_rel: float,
    min_points: int = 1,
) -> F64:
    """``(K,)`` depth limit per box: its points with ``depth <= limit`` are foreground.

    Args:
        depth: ``(P,)`` finite depths of the (point, box) pairs.
        group: ``(P,)`` box index of each pair, in ``[0, num_groups)``.
        num_groups: ``K``.
        quantile: the foreground reaches the ``floor(quantile * (n - 1))``-th nearest point.
        gap_m, gap_rel: the cluster-splitting gap, ``max(gap_m, gap_rel * depth)``.
        min_points: boxes with fewer pairs get ``inf`` (fused whole).

    Returns:
        ``(K,) float64`` limits; ``inf`` for boxes with fewer than ``min_points`` pairs.
    """
    limits = np.full(num_groups, np.inf)
    if depth.size == 0:
        return limits
    d, g, counts = _sorted_by_box(np.asarray(depth, dtype=np.float64), group, num_groups)
    starts = np.cumsum(counts) - counts
    gap = np.maximum(gap_m, gap_rel * d[:-1])
    breaks = (g[1:] != g[:-1]) | (d[1:] - d[:-1] > gap)
    cluster = np.concatenate([[0], np.cumsum(breaks)])  # non-decreasing
    boxes = np.flatnonzero(counts >= max(min_points, 1))
    position = starts[boxes] + np.floor(quantile * (counts[boxes] - 1)).astype(np.intp)
    last = np.searchsorted(cluster, cluster[position], side="right") - 1
    limits[boxes] = d[last]
    return limits


def _sorted_by_box(
    depth: F64, group: NDArray[np.intp], num_groups: int
) -> tuple[F64, NDArray[np.intp], NDArray[np.intp]]:
    """The depths sorted by box, then by depth; their boxes; the pairs per box.

    The values ``np.lexsort((depth, group))`` puts in this order, 3x faster: a stable
    sort by box (skipped when the pairs come grouped), then ``np.sort`` (SIMD) per box.
    """
    if group.size > 1 and np.any(group[1:] < group[:-1]):
        by_box = np.argsort(group, kind="stable")
        depth, group = depth[by_box], group[by_box]
    counts = np.bincount(group, minlength=num_groups)
    ends = np.cumsum(counts)
    out = np.empty_like(depth)
    for k in np.flatnonzero(counts).tolist():
        start, stop = int(ends[k] - counts[k]), int(ends[k])
        out[start:stop] = np.sort(depth[start:stop])
    return out, group, counts
