"""Confusion matrix and IoU on hand-computed examples and a property against set counting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.evaluation import ConfusionMatrix, EvaluationError, iou_from_counts, mean_iou

# gt 255 is ignored; pred 255 and 7 (no class of C = 3) land in the no-prediction column.
GT = np.array([0, 0, 0, 1, 1, 2, 255, 0, 255], dtype=np.uint8)
PRED = np.array([0, 0, 1, 1, 255, 2, 2, 7, 0], dtype=np.uint8)


def test_counts_by_hand() -> None:
    cm = ConfusionMatrix(3)
    cm.add(GT, PRED)
    expected = np.array(
        [
            [2, 1, 0, 1],  # gt 0: pred 0, 0, 1, and one no-prediction (7)
            [0, 1, 0, 1],  # gt 1: pred 1 and one unlabeled (255)
            [0, 0, 1, 0],  # gt 2: pred 2
        ]
    )
    np.testing.assert_array_equal(cm.counts, expected)
    assert cm.total == 7  # the two ignored-gt points are not counted


def test_iou_by_hand() -> None:
    cm = ConfusionMatrix(3)
    cm.add(GT, PRED)
    # TP = (2, 1, 1); FP = (0, 1, 0); FN = (2, 1, 0): the ignored gt-255 point predicted 2
    # is no false positive of class 2, so class 2 stays at 1/1.
    np.testing.assert_allclose(cm.iou(), [2 / 4, 1 / 3, 1.0])
    assert cm.miou() == pytest.approx((0.5 + 1 / 3 + 1.0) / 3)
    assert cm.miou([0, 2]) == pytest.approx(0.75)


def test_absent_class_is_nan_and_excluded() -> None:
    cm = ConfusionMatrix(5)
    cm.add(GT, PRED)
    iou = cm.iou()
    assert math.isnan(iou[3]) and math.isnan(iou[4])
    assert cm.miou() == pytest.approx((0.5 + 1 / 3 + 1.0) / 3)
    assert math.isnan(cm.miou([3, 4]))


def test_class_predicted_but_absent_from_gt_is_zero() -> None:
    cm = ConfusionMatrix(4)
    cm.add(np.array([0, 0]), np.array([0, 3]))
    np.testing.assert_allclose(cm.iou(), [0.5, np.nan, np.nan, 0.0])
    assert cm.miou() == pytest.approx(0.25)


def test_only_ignored_points_give_all_nan() -> None:
    cm = ConfusionMatrix(3)
    cm.add(np.array([255, 255]), np.array([0, 1]))
    assert cm.total == 0
    assert np.all(np.isnan(cm.iou()))
    assert math.isnan(cm.miou())


def test_streaming_equals_one_batch_and_merge() -> None:
    rng = np.random.default_rng(1)
    gt = rng.integers(0, 6, 1000)
    pred = rng.integers(0, 6, 1000)
    whole = ConfusionMatrix(5)
    whole.add(gt, pred)
    parts = ConfusionMatrix(5)
    for lo in range(0, 1000, 137):
        parts.add(gt[lo : lo + 137], pred[lo : lo + 137])
    np.testing.assert_array_equal(parts.counts, whole.counts)
    merged = ConfusionMatrix.from_counts(whole.counts)
    merged.merge(parts)
    np.testing.assert_array_equal(merged.counts, 2 * whole.counts)
    np.testing.assert_allclose(merged.iou(), whole.iou())


def test_iou_from_counts_and_mean() -> None:
    counts = np.array([[3, 1, 0], [1, 0, 0]])  # C = 2, no-prediction column last
    # class 0: TP 3, FP 1, FN 1; class 1: TP 0, FP 1, FN 1
    np.testing.assert_allclose(iou_from_counts(counts), [3 / 5, 0.0])
    assert mean_iou([0.5, np.nan, 1.0]) == pytest.approx(0.75)
    assert mean_iou([0.5, np.nan, 1.0], classes=[1, 2]) == pytest.approx(1.0)


def test_counts_copy_is_detached() -> None:
    cm = ConfusionMatrix(2)
    cm.add(np.array([0]), np.array([0]))
    copy = cm.counts
    copy[0, 0] = 99
    assert cm.counts[0, 0] == 1


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: ConfusionMatrix(0), "num_classes must be a positive integer"),
        (lambda: ConfusionMatrix(2).add(np.zeros(3, int), np.zeros(2, int)), "equal length"),
        (lambda: ConfusionMatrix(2).add(np.zeros(2), np.zeros(2)), "must be integer ids"),
        (lambda: ConfusionMatrix.from_counts(np.zeros((2, 2), int)), r"shape \(C, C\+1\)"),
        (lambda: ConfusionMatrix.from_counts(-np.ones((1, 2), int)), "non-negative"),
        (lambda: iou_from_counts(np.zeros((3, 3))), r"shape \(C, C\+1\)"),
        (lambda: ConfusionMatrix(2).merge(ConfusionMatrix(3)), "cannot merge a 3-class"),
    ],
)
def test_errors(call: object, match: str) -> None:
    assert callable(call)
    with pytest.raises(EvaluationError, match=match):
        call()


ids = st.lists(st.sampled_from([0, 1, 2, 3, 255, 9]), min_size=0, max_size=60)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_iou_matches_counting_per_class(data: st.DataObject) -> None:
    gt = np.array(data.draw(ids), dtype=np.int64)
    pred = np.array(
        data.draw(
            st.lists(st.sampled_from([0, 1, 2, 3, 255, 9]), min_size=len(gt), max_size=len(gt))
        ),
        dtype=np.int64,
    )
    c = 4
    cm = ConfusionMatrix(c)
    cut = data.draw(st.integers(0, len(gt)))
    cm.add(gt[:cut], pred[:cut])
    cm.add(gt[cut:], pred[cut:])
    valid = (gt >= 0) & (gt < c)
    for k in range(c):
        tp = np.sum((gt == k) & (pred == k))
        fp = np.sum(valid & (gt != k) & (pred == k))
        fn = np.sum((gt == k) & (pred != k))
        got = cm.iou()[k]
        if tp + fp + fn == 0:
            assert math.isnan(got)
        else:
            assert got == pytest.approx(tp / (tp + fp + fn))
    assert cm.total == int(valid.sum())
