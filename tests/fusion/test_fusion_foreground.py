"""The depth foreground of a box: 1-D clustering and the distance quantile."""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.fusion import CloudFusionConfig, ImageFusionConfig, foreground_limits
from semfuse_cli.fusion.foreground import cluster_ranges, foreground_mask, in_ranges
from semfuse_cli.fusion.image_detections import _keep_foreground

PERSON = [5.0, 5.1, 5.2, 5.3]
WALL = [10.0, 10.1, 10.2, 10.3, 10.4, 10.5]


def limits(groups: list[list[float]], **kw: Any) -> list[float]:
    depth = np.concatenate([np.array(g, dtype=np.float64) for g in groups])
    group = np.concatenate([np.full(len(g), i, dtype=np.intp) for i, g in enumerate(groups)])
    opts: dict[str, Any] = {"quantile": 0.25, "gap_m": 0.5, "gap_rel": 0.0, "min_points": 1}
    out: list[float] = foreground_limits(depth, group, len(groups), **(opts | kw)).tolist()
    return out


def test_person_in_front_of_a_wall() -> None:
    # n = 10, the floor(0.25 * 9) = 2nd nearest point is the person's: the person cluster.
    assert limits([PERSON + WALL]) == [5.3]


def test_a_twig_in_front_joins_the_person() -> None:
    # n = 11: the 2nd nearest point is still on the person, so twig and person are kept.
    assert limits([[2.0, *PERSON, *WALL]]) == [5.3]


def test_a_tiny_foreground_keeps_the_next_cluster_too() -> None:
    # One point in front of nine wall points: the quantile point lies on the wall.
    assert limits([[3.0, *np.linspace(10.0, 10.8, 9).tolist()]]) == [10.8]


def test_relative_gap_and_min_points_and_quantile_one() -> None:
    # At 20 m a 5 % relative gap (1 m) joins 20.0 and 20.9; the 0.5 m gap alone does not.
    assert limits([[20.0, 20.9, 30.0]], gap_m=0.5, gap_rel=0.05) == [20.9]
    assert limits([[20.0, 20.9, 30.0]], gap_m=0.5, gap_rel=0.0) == [20.0]
    assert limits([[5.0, 9.0]], min_points=3) == [math.inf]
    assert limits([PERSON + WALL], quantile=1.0) == [10.5]
    assert limits([[], PERSON]) == [math.inf, 5.3]


def reference(depth: list[float], q: float, gap: float) -> float:
    d = sorted(depth)
    clusters = [[d[0]]]
    for a, b in itertools.pairwise(d):
        if b - a > gap:
            clusters.append([])
        clusters[-1].append(b)
    target = d[math.floor(q * (len(d) - 1))]
    return next(c[-1] for c in clusters if c[0] <= target <= c[-1])


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.lists(st.floats(0.5, 40.0), min_size=1, max_size=30), min_size=1, max_size=5),
    st.floats(0.05, 1.0),
)
def test_vectorized_matches_a_per_box_loop(groups: list[list[float]], q: float) -> None:
    got = limits(groups, quantile=q, gap_m=0.7)
    assert got == [reference(g, q, 0.7) for g in groups]


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.lists(st.floats(0.5, 40.0), min_size=1, max_size=30), min_size=1, max_size=5),
    st.floats(0.05, 1.0),
    st.integers(0, 2**31 - 1),
)
def test_pairs_in_any_order(groups: list[list[float]], q: float, seed: int) -> None:
    # The cloud lists (point, box) pairs point by point, not box by box.
    depth = np.concatenate([np.array(g, dtype=np.float64) for g in groups])
    group = np.concatenate([np.full(len(g), i, dtype=np.intp) for i, g in enumerate(groups)])
    order = np.random.default_rng(seed).permutation(depth.size)
    opts: dict[str, Any] = {"quantile": q, "gap_m": 0.7, "gap_rel": 0.0, "min_points": 1}
    shuffled = foreground_limits(depth[order], group[order], len(groups), **opts)
    assert shuffled.tolist() == [reference(g, q, 0.7) for g in groups]


# --------------------------------------------------------------------------- per_cluster
def _cfg(**kw: Any) -> CloudFusionConfig:
    """A cloud config with the tests' clustering: gaps of 0.5 m, no minimum box size."""
    opts: dict[str, Any] = {"cluster_gap_rel": 0.0, "cluster_min_points": 1} | kw
    return CloudFusionConfig(**opts)


def masks(groups: list[list[float]], rule: str, **kw: Any) -> list[bool]:
    """``foreground_mask`` under ``rule`` for boxes of the given depths."""
    depth = np.concatenate([np.array(g, dtype=np.float64) for g in groups])
    group = np.concatenate([np.full(len(g), i, dtype=np.intp) for i, g in enumerate(groups)])
    mask = foreground_mask(depth, group, len(groups), _cfg(cluster_rule=rule, **kw))
    out: list[bool] = mask.tolist()
    return out


def test_per_cluster_keeps_each_clusters_own_nearest_quarter() -> None:
    # Person (4 points): floor(0.25 * 3) = 0, its nearest point; wall (6 points):
    # floor(0.25 * 5) = 1, its two nearest. The nearest rule keeps the person whole.
    assert masks([PERSON + WALL], "per_cluster") == [True] + [False] * 3 + [True] * 2 + [False] * 4
    assert masks([PERSON + WALL], "nearest") == [True] * 4 + [False] * 6


def test_per_cluster_works_in_any_order_and_per_box() -> None:
    shuffled = [10.3, 5.2, 10.0, 5.0, 10.1]  # wall (3 points) and person (2 points)
    assert masks([shuffled, PERSON], "per_cluster") == [
        False,
        False,
        True,
        True,
        False,
        True,
        False,
        False,
        False,
    ]


def test_per_cluster_fuses_small_boxes_whole_and_ignores_nan() -> None:
    assert masks([PERSON + WALL], "per_cluster", cluster_min_points=11) == [True] * 10
    depth = np.array([1.0, np.nan, 1.1, 8.0])
    group = np.zeros(4, dtype=np.intp)
    ranges = cluster_ranges(depth, group, 1, _cfg(cluster_rule="per_cluster", quantile=1.0))
    assert ranges[0] is not None and ranges[0].tolist() == [[1.0, 1.1], [8.0, 8.0]]
    assert in_ranges(depth, group, ranges).tolist() == [True, False, True, True]


def test_the_image_path_takes_the_rule_on_its_sampled_depths() -> None:
    box = np.array(PERSON + WALL + [np.nan])  # the last pixel has no depth
    cfg = ImageFusionConfig(cluster_gap_rel=0.0, cluster_min_points=1)
    paper_cfg = dataclasses.replace(cfg, cluster_rule="per_cluster")
    nearest = _keep_foreground([np.arange(11)], [box], cfg)[0].tolist()
    paper = _keep_foreground([np.arange(11)], [box], paper_cfg)[0].tolist()
    assert nearest == [True] * 4 + [False] * 7
    assert paper == [True, False, False, False, True, True] + [False] * 5
