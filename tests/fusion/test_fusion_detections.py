"""Detection weights (Gaussian of the box offset) and the combination of boxes (Eq. 3)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from fusion_scenes import CAR, PERSON, C, detections, one_hot
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.fusion import (
    Boxes,
    FusionInputError,
    combine_votes,
    gaussian_weights,
    points_in_boxes,
    validated_boxes,
)


def boxes_of(*rows: tuple[float, float, float, float, int, float]) -> Boxes:
    return validated_boxes(
        detections([r[:4] for r in rows], [r[4] for r in rows], [r[5] for r in rows]), C, "t"
    )


def test_gaussian_weight_centre_edge_corner() -> None:
    # Box 20 px wide, 40 px tall around (30, 50): sigma = (10, 20).
    boxes = boxes_of((20.0, 30.0, 40.0, 70.0, PERSON, 0.8))
    uv = np.array([[30.0, 50.0], [40.0, 50.0], [30.0, 30.0], [40.0, 70.0], [35.0, 60.0]])
    w = gaussian_weights(uv, boxes.centers[0], boxes.sigmas[0], 0.8)
    expected = [
        0.8,
        0.8 * math.exp(-0.5),
        0.8 * math.exp(-0.5),
        0.8 * math.exp(-1.0),
        0.8 * math.exp(-0.5 * (0.25 + 0.25)),
    ]
    np.testing.assert_allclose(w, expected, rtol=1e-12)


def test_points_in_boxes_includes_edges_only() -> None:
    boxes = boxes_of((10.0, 10.0, 20.0, 20.0, PERSON, 1.0), (15.0, 15.0, 30.0, 30.0, CAR, 0.5))
    uv = np.array([[10.0, 10.0], [20.0, 20.0], [20.01, 15.0], [25.0, 25.0], [5.0, 5.0]])
    point, box, weight = points_in_boxes(uv, boxes)
    assert list(zip(point.tolist(), box.tolist(), strict=True)) == [
        (0, 0),
        (1, 0),
        (1, 1),
        (2, 1),
        (3, 1),
    ]
    assert weight[0] == pytest.approx(math.exp(-1.0))  # a corner of box 0, score 1


def test_single_box_is_equation_3() -> None:
    c = one_hot(2, 3, 0.7).astype(np.float32)  # building 0.7 on three points
    before = c.copy()
    votes = combine_votes(
        np.array([0, 2]),
        np.array([PERSON, PERSON]),
        np.array([0.6, 0.25]),
        num_targets=3,
        num_classes=C,
    )
    votes.apply(c)
    e = np.eye(C)[PERSON]
    np.testing.assert_allclose(c[0], 0.4 * before[0] + 0.6 * e, atol=1e-7)
    np.testing.assert_allclose(c[2], 0.75 * before[2] + 0.25 * e, atol=1e-7)
    np.testing.assert_array_equal(c[1], before[1])
    assert votes.targets.tolist() == [0, 2]


def test_same_class_boxes_equal_sequential_application() -> None:
    c0 = one_hot(2, 1, 0.9).astype(np.float64)
    e = np.eye(C)[PERSON]
    seq = c0[0].copy()
    for w in (0.3, 0.5, 0.2):
        seq = (1 - w) * seq + w * e
    votes = combine_votes(
        np.zeros(3, np.intp),
        np.full(3, PERSON),
        np.array([0.3, 0.5, 0.2]),
        num_targets=1,
        num_classes=C,
    )
    assert votes.weight[0] == pytest.approx(1 - 0.7 * 0.5 * 0.8)
    combined = c0.astype(np.float32)
    votes.apply(combined)
    np.testing.assert_allclose(combined[0], seq, atol=1e-6)


def test_different_classes_share_by_weight() -> None:
    # w = 0.5 person and 0.5 car: W = 0.75, c_det = (0.5, 0.5).
    c = one_hot(2, 1, 1.0)
    votes = combine_votes(
        np.zeros(2, np.intp),
        np.array([PERSON, CAR]),
        np.array([0.5, 0.5]),
        num_targets=1,
        num_classes=C,
    )
    votes.apply(c)
    assert c[0, 2] == pytest.approx(0.25)
    assert c[0, PERSON] == pytest.approx(0.375)
    assert c[0, CAR] == pytest.approx(0.375)


def test_label_smoothing_and_full_weight() -> None:
    c = one_hot(2, 1, 1.0)
    votes = combine_votes(
        np.zeros(1, np.intp),
        np.array([PERSON]),
        np.array([1.0]),
        num_targets=1,
        num_classes=C,
        label_smoothing=0.15,
    )
    votes.apply(c)
    assert votes.weight[0] == 1.0
    assert c[0, PERSON] == pytest.approx(0.85 + 0.01)
    assert c[0, 2] == pytest.approx(0.01)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 4), st.integers(0, C - 1), st.floats(0.0, 1.0)),
        min_size=1,
        max_size=12,
    ),
    st.randoms(use_true_random=False),
)
def test_combination_is_order_free_and_keeps_distributions(
    pairs: list[tuple[int, int, float]], rnd: random.Random
) -> None:
    t = np.array([p[0] for p in pairs], dtype=np.intp)
    k = np.array([p[1] for p in pairs], dtype=np.intp)
    w = np.array([p[2] for p in pairs])
    perm = list(range(len(pairs)))
    rnd.shuffle(perm)
    base = np.random.default_rng(1).dirichlet(np.ones(C), size=5).astype(np.float32)
    a, b = base.copy(), base.copy()
    combine_votes(t, k, w, num_targets=5, num_classes=C).apply(a)
    combine_votes(t[perm], k[perm], w[perm], num_targets=5, num_classes=C).apply(b)
    np.testing.assert_allclose(a, b, atol=1e-6)
    np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-5)
    assert np.all(a >= 0.0)


def test_validated_boxes_drops_empty_and_rejects_bad_input() -> None:
    ok = validated_boxes(
        detections(
            [[0, 0, 10, 10], [5, 5, 5, 9], [1, 1, 4, 4]], [PERSON, PERSON, CAR], [0.9, 0.9, 0.0]
        ),
        C,
        "rgb",
    )
    assert len(ok) == 1 and ok.class_ids.tolist() == [PERSON]
    assert len(validated_boxes(None, C, "rgb")) == 0
    with pytest.raises(FusionInputError, match="x_max >= x_min"):
        validated_boxes(detections([[10, 0, 0, 10]], [PERSON], [0.5]), C, "rgb")
    with pytest.raises(FusionInputError, match=r"fused ids in 0\.\.14, got \[15\]"):
        validated_boxes(detections([[0, 0, 10, 10]], [15], [0.5]), C, "rgb")
    with pytest.raises(FusionInputError, match=r"scores must lie in \[0, 1\]"):
        validated_boxes(detections([[0, 0, 10, 10]], [PERSON], [1.5]), C, "rgb")
    with pytest.raises(FusionInputError, match=r"boxes \(K, 4\)"):
        bad = detections([[0, 0, 10, 10]], [PERSON], [0.5])
        object.__setattr__(bad, "scores", np.zeros(2, np.float32))
        validated_boxes(bad, C, "rgb")
