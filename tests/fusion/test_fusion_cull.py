"""The fast paths: the motion-slack cull is a superset, combined votes equal Eq. 3."""

from __future__ import annotations

import numpy as np

from semfuse_cli.fusion import combine_votes
from semfuse_cli.fusion.visibility import frustum_candidates, swept_frustum_candidates


def test_swept_cull_keeps_every_point_that_moves_into_the_cone() -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform(-20.0, 20.0, (5000, 3)).astype(np.float32)
    shift = rng.normal(0.0, 1.0, (5000, 3))
    shift *= (0.4 / np.linalg.norm(shift, axis=1))[:, None]  # every point moves 0.4 m
    moved = points.astype(np.float64) + shift
    exact = set(frustum_candidates(moved, (1.0, 0.6), 0.1, 50.0).tolist())
    slack = np.full(5000, 0.4 + 1e-3, np.float32)
    kept = swept_frustum_candidates(
        points, np.eye(4), (1.0, 0.6), min_depth_m=0.1, max_depth_m=50.0, slack=slack
    )
    assert exact <= set(kept.tolist())
    assert kept.size < 5000 // 2  # still a cull
    none = swept_frustum_candidates(
        points, np.eye(4), (1.0, 0.6), min_depth_m=0.1, max_depth_m=50.0, slack=slack * 0
    )
    assert set(none.tolist()) == set(
        frustum_candidates(points.astype(np.float64), (1.0, 0.6), 0.1, 50.0).tolist()
    )


def test_combined_votes_are_eq3_by_hand() -> None:
    # Pixel 1: one person box (w 0.5); pixel 2: person 0.5 and car 0.25 -> W = 1 - 0.5*0.75.
    votes = combine_votes(
        np.array([1, 2, 2]),
        np.array([0, 0, 2]),
        np.array([0.5, 0.5, 0.25]),
        num_targets=4,
        num_classes=3,
    )
    w2 = 1.0 - 0.5 * 0.75
    expected = np.full((3, 4), 1.0 / 3.0)
    expected[:, 1] = [0.5 / 3 + 0.5, 0.5 / 3, 0.5 / 3]
    c_det = np.array([0.5, 0.0, 0.25]) / 0.75
    expected[:, 2] = (1 - w2) / 3 + w2 * c_det
    scores = np.full((4, 3), 1.0 / 3.0, np.float32)
    votes.apply(scores)
    np.testing.assert_allclose(scores, expected.T, atol=1e-6)
