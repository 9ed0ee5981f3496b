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

``cluster_rule: per_cluster`` (the ``paper`` preset) takes the sentence literally instead:
every cluster keeps its own nearest ``quantile`` fraction of points, the background's
clusters included (:func:`cluster_ranges`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from semfuse_cli._arrays import F64, Bool, Floats, Index


class ClusterSettings(Protocol):
    """The clustering keys shared by ``fusion.cloud`` and ``fusion.image``."""

    @property
    def quantile(self) -> float: ...
    @property
    def cluster_gap_m(self) -> float: ...
    @property
    def cluster_gap_rel(self) -> float: ...
    @property
    def cluster_min_points(self) -> int: ...
    @property
    def cluster_rule(self) -> str: ...


def foreground_mask(depth: Floats, group: Index, num_groups: int, cfg: ClusterSettings) -> Bool:
    """``(P,)`` which (point, box) pairs are foreground under ``cfg.cluster_rule``:
    ``nearest`` (:func:`foreground_limits`) or ``per_cluster`` (:func:`cluster_ranges`)."""
    if cfg.cluster_rule == "nearest":
        limits = foreground_limits(
            depth,
            group,
            num_groups,
            quantile=cfg.quantile,
            gap_m=cfg.cluster_gap_m,
            gap_rel=cfg.cluster_gap_rel,
            min_points=cfg.cluster_min_points,
        )
        with np.errstate(invalid="ignore"):
            return np.asarray(depth <= limits[group])
    ranges = cluster_ranges(depth, group, num_groups, cfg)
    return in_ranges(depth, group, ranges)


def foreground_limits(
    depth: Floats,
    group: Index,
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


def _sorted_by_box(depth: F64, group: Index, num_groups: int) -> tuple[F64, Index, Index]:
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


#: Per box, the ``(J, 2)`` depth ranges ``[first, quantile depth]`` of its clusters, in
#: depth order; None for a box fused whole (fewer than ``cluster_min_points`` pairs).
Ranges = list[F64 | None]


def cluster_ranges(depth: Floats, group: Index, num_groups: int, cfg: ClusterSettings) -> Ranges:
    """The paper's rule read literally: per box, each depth cluster (split as in
    :func:`foreground_limits`) keeps the depths from its nearest point to its own
    ``floor(quantile * (m - 1))``-th nearest of ``m``."""
    out: Ranges = [None] * num_groups
    finite = np.isfinite(depth)
    d, g, counts = _sorted_by_box(
        np.asarray(depth, dtype=np.float64)[finite], group[finite], num_groups
    )
    if d.size == 0:
        return out
    gap = np.maximum(cfg.cluster_gap_m, cfg.cluster_gap_rel * d[:-1])
    breaks = (g[1:] != g[:-1]) | (d[1:] - d[:-1] > gap)
    first = np.concatenate([[0], np.flatnonzero(breaks) + 1])  # each cluster's first pair
    size = np.diff(np.append(first, d.size))
    last = first + np.floor(cfg.quantile * (size - 1)).astype(np.intp)
    box = g[first]
    for k in np.flatnonzero(counts >= max(cfg.cluster_min_points, 1)).tolist():
        mine = box == k
        out[k] = np.stack([d[first[mine]], d[last[mine]]], axis=1)
    return out


def in_ranges(depth: Floats, group: Index, ranges: Ranges) -> Bool:
    """``(P,)`` whether each pair's depth lies in one of its box's ranges (a box without
    ranges keeps all of its pairs; a NaN depth none)."""
    keep = np.ones(depth.shape, dtype=bool)
    for k, box_ranges in enumerate(ranges):
        if box_ranges is None:
            continue
        mine = np.flatnonzero(group == k)
        d = depth[mine]
        at = np.searchsorted(box_ranges[:, 0], d, side="right") - 1
        inside = at >= 0
        with np.errstate(invalid="ignore"):
            inside[inside] &= d[inside] <= box_ranges[at[inside], 1]
        keep[mine] = inside
    return keep
