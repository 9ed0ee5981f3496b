"""The validation's scores and the reliability prior's precision, on hand-made labels."""

from __future__ import annotations

import numpy as np
import pytest

from semfuse_cli.adaptation.evaluate import _Scorer, reliability_prior
from semfuse_cli.adaptation.pseudo_labels import IGNORE


def _u8(*v: int) -> np.ndarray:
    return np.array(v, np.uint8)


def test_the_precision_is_measured_against_the_pseudo_labels_when_there_are_any() -> None:
    truth, pred, fov = _u8(0, 0, 1, 1), _u8(0, 1, 1, 1), np.array([True, True, False, False])
    pseudo = _u8(0, IGNORE, 0, 1)  # point 1 has no pseudo-label, point 2 the wrong one
    scorer = _Scorer(3)
    scorer.add(truth, pred, fov, pseudo)
    got = scorer.result([0, 1])
    assert got.precision_reference == "pseudo-labels"
    assert got.predicted.tolist() == [1, 2, 0] and got.correct.tolist() == [1, 1, 0]
    assert got.precision[:2].tolist() == [1.0, 0.5] and np.isnan(got.precision[2])
    # the IoUs are still the map's: road 1/2, sidewalk 2/3
    assert got.all_points.iou[:2] == pytest.approx([0.5, 2 / 3])
    assert got.subsets["outside_fov"].iou[1] == pytest.approx(1.0)


def test_without_pseudo_labels_the_map_is_the_precision_reference() -> None:
    scorer = _Scorer(3)
    scorer.add(_u8(0, 0, 1, 1), _u8(0, 1, 1, 1), np.ones(4, bool))
    got = scorer.result([0, 1])
    assert got.precision_reference == "annotated map"
    assert got.predicted.tolist() == [1, 3, 0] and got.correct.tolist() == [1, 2, 0]


def test_the_prior_is_the_precision_shrunk_by_its_evidence() -> None:
    prior = reliability_prior(np.array([900, 0, 50]), np.array([1000, 0, 100]), 1000.0)
    assert prior.tolist() == pytest.approx([0.45, 0.0, 50 / 1100])
