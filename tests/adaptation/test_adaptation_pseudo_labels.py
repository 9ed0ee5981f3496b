"""Pseudo-label selection and map propagation on hand-made clouds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.propagation import PropagationConfig, VoxelVotes
from semfuse_cli.adaptation.pseudo_labels import (
    IGNORE,
    SelectionRule,
    image_confidence_bound,
    select_pseudo_labels,
)
from semfuse_cli.adaptation.runs import CloudRecord
from semfuse_cli.fusion._scores import labels_and_entropy

C = 15


def _scores(rows: list[dict[int, float]]) -> NDArray[np.float32]:
    """Scores with the given mass per class, the rest spread over the other classes."""
    out = np.zeros((len(rows), C), np.float32)
    for i, row in enumerate(rows):
        rest = (1.0 - sum(row.values())) / (C - len(row))
        out[i] = rest
        for k, v in row.items():
            out[i, k] = v
    return out


def _record(
    scores: NDArray[np.float32],
    *,
    lidar: list[int],
    image: list[int],
    fov: list[bool],
    with_scores: bool = True,
) -> CloudRecord:
    labels, entropy = labels_and_entropy(scores)
    n = scores.shape[0]
    return CloudRecord(
        xyz=np.zeros((n, 3), np.float32),
        labels=labels,
        label_lidar=np.array(lidar, np.uint8),
        label_image=np.array(image, np.uint8),
        entropy=entropy,
        in_fov=np.array(fov),
        range_m=np.ones(n, np.float32),
        scores=scores if with_scores else None,
        frame_id="map",
    )


def test_selection_follows_each_rule() -> None:
    # Eq. 2 with w_img = 0.7: c = 0.3 c_lidar + 0.7 c_img.
    rows = [
        {0: 1.0},  # 0: both confident road: agreed
        {0: 1.0},  # 1: the same, out of the cameras' view: no
        {2: 0.7, 0: 0.3},  # 2: image sure building, LiDAR sure road: image alone (bound 0.79)
        {2: 0.4, 0: 0.3, 1: 0.3},  # 3: both say building, but 1 - H = 0.6: not confident
        {2: 0.95},  # 4: confident, but the image said road: no
        {9: 0.75, 0: 0.25},  # 5: person, LiDAR disagrees; bound (0.75-0.15)/0.7 = 0.857
        {9: 0.6, 0: 0.4},  # 6: person, bound (0.6 - 0.15) / 0.7 = 0.64 < 0.7: no
        # 7: a sure image, a LiDAR unsure by design (0.7 e_k + 0.3 u): 1 - H is 0.51, but
        # the image's bound (0.72 - 0.15) / 0.7 = 0.81 selects it
        {11: 0.7 + 0.3 / 15},
    ]
    scores = _scores(rows)
    record = _record(
        scores,
        lidar=[0, 0, 0, 2, 2, 0, 0, 0],
        image=[0, 0, 2, 2, 0, 9, 9, 11],
        fov=[True, False, True, True, True, True, True, True],
    )
    h = record.entropy
    # normalized entropies: 0.75/0.25 (row 5) and 0.6/0.4 (row 6) are confident enough,
    # 0.4/0.3/0.3 is not: the bound decides row 6
    assert h[0] < 1e-4 and max(h[5], h[6]) < 0.3 < h[3]
    assert 1 - h[7] == pytest.approx(0.51, abs=0.01)
    sel = select_pseudo_labels(record, SelectionRule(min_confidence=0.7, w_img=0.7))
    assert sel.labels.tolist() == [0, IGNORE, 2, IGNORE, IGNORE, 9, IGNORE, 11]
    assert sel.agreed.tolist() == [True, False, False, False, False, False, False, False]
    assert sel.image_only.tolist() == [False, False, True, False, False, True, False, True]


def test_the_image_bound_uses_the_lidar_mass_it_can_have() -> None:
    scores = _scores([{2: 0.7, 0: 0.3}, {2: 0.9}])
    labels = np.array([2, 2], np.uint8)
    # LiDAR disagrees: it holds at most 0.5 of class 2 -> (0.7 - 0.3 * 0.5) / 0.7
    # LiDAR agrees: at most 1 -> (0.9 - 0.3) / 0.7
    bound = image_confidence_bound(scores, labels, np.array([False, True]), 0.7)
    assert bound == pytest.approx([0.55 / 0.7, 0.6 / 0.7], abs=1e-6)


def test_without_scores_only_agreement_selects() -> None:
    scores = _scores([{0: 1.0}, {2: 0.7, 0: 0.3}])
    record = _record(scores, lidar=[0, 0], image=[0, 2], fov=[True, True], with_scores=False)
    sel = select_pseudo_labels(record, SelectionRule(0.7, 0.7))
    assert sel.labels.tolist() == [0, IGNORE]


def test_a_run_without_image_labels_is_refused() -> None:
    record = _record(_scores([{0: 1.0}]), lidar=[0], image=[0], fov=[True])
    bare = dataclasses.replace(record, label_image=None)
    with pytest.raises(AdaptationError, match="no label_image"):
        select_pseudo_labels(bare, SelectionRule())


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_min_confidence_must_be_a_probability(value: float) -> None:
    with pytest.raises(AdaptationError, match="--min-confidence must be between 0 and 1"):
        SelectionRule(min_confidence=value)


def _pts(*xyz: tuple[float, float, float]) -> NDArray[np.float32]:
    return np.array(xyz, np.float32)


def test_static_votes_label_later_points_out_of_view() -> None:
    votes = VoxelVotes(PropagationConfig(min_votes=2, min_purity=0.8), C)
    # voxel (0, 0, 0): three road votes; voxel (4, 0, 0) at x = 1.0..1.25: 2 road, 1 building
    votes.add(_pts((0.1, 0.1, 0.1), (0.2, 0.1, 0.1)), np.array([0, 0], np.uint8), 0)
    votes.add(_pts((0.1, 0.2, 0.1), (1.1, 0.1, 0.1)), np.array([0, 0], np.uint8), 10**9)
    votes.add(_pts((1.1, 0.2, 0.1), (1.1, 0.1, 0.2)), np.array([0, 2], np.uint8), 2 * 10**9)
    votes.add(_pts((5.0, 5.0, 5.0)), np.array([IGNORE], np.uint8), 0)  # no vote
    votes.freeze()
    query = _pts((0.15, 0.15, 0.15), (1.2, 0.2, 0.2), (5.0, 5.0, 5.0), (0.15, 0.15, 0.2))
    where = np.array([True, True, True, False])
    got = votes.propagate(query, 100 * 10**9, where)  # long after: static still counts
    # voxel 0: 3/3 road; voxel 4: 2/3 road < 80 %; the far voxel: no votes; last: not asked
    assert got.tolist() == [0, IGNORE, IGNORE, IGNORE]


def test_dynamic_votes_count_only_within_the_window() -> None:
    cfg = PropagationConfig(min_votes=2, min_purity=0.8, dynamic_window_ns=300_000_000)
    votes = VoxelVotes(cfg, C)
    person = np.array([9, 9], np.uint8)
    votes.add(_pts((0.1, 0.1, 1.0), (0.2, 0.2, 1.1)), person, 1_000_000_000)
    votes.freeze()
    query = _pts((0.1, 0.1, 1.05))
    where = np.array([True])
    assert votes.propagate(query, 1_200_000_000, where).tolist() == [9]
    assert votes.propagate(query, 800_000_000, where).tolist() == [9]
    assert votes.propagate(query, 1_400_000_000, where).tolist() == [IGNORE]


def test_static_and_dynamic_votes_mix_in_one_voxel() -> None:
    votes = VoxelVotes(PropagationConfig(min_votes=1, min_purity=0.6), C)
    votes.add(_pts((0.1, 0.1, 0.1)), np.array([1], np.uint8), 0)  # sidewalk
    votes.add(_pts((0.1, 0.1, 0.1), (0.1, 0.1, 0.1)), np.array([9, 9], np.uint8), 5 * 10**9)
    votes.freeze()
    q, w = _pts((0.1, 0.1, 0.1)), np.array([True])
    assert votes.propagate(q, 5 * 10**9, w).tolist() == [9]  # 2 person + 1 sidewalk
    assert votes.propagate(q, 0, w).tolist() == [1]  # the person was not there yet


def test_votes_must_be_frozen_before_propagating() -> None:
    votes = VoxelVotes(PropagationConfig(), C)
    with pytest.raises(AdaptationError, match="freeze"):
        votes.propagate(_pts((0, 0, 0)), 0, np.array([True]))
    votes.freeze()
    with pytest.raises(AdaptationError, match="frozen"):
        votes.add(_pts((0, 0, 0)), np.array([0], np.uint8), 0)


def test_dynamic_labels_on_what_the_map_knows_as_static_are_vetoed() -> None:
    votes = VoxelVotes(PropagationConfig(min_votes=1, min_purity=0.6, static_veto_votes=2), C)
    # voxel (0, 0, 0): sidewalk seen twice; the person stood on it and above it at t = 5 s
    votes.add(_pts((0.1, 0.1, 0.1), (0.2, 0.1, 0.1)), np.array([1, 1], np.uint8), 0)
    person_at = _pts((0.1, 0.2, 0.1), (0.1, 0.1, 1.1), (0.2, 0.2, 1.1))
    votes.add(person_at, np.array([9, 9, 9], np.uint8), 5 * 10**9)
    votes.freeze()
    labels = np.array([9, 9, 1], np.uint8)
    query = _pts((0.1, 0.2, 0.1), (0.1, 0.1, 1.1), (0.1, 0.1, 0.1))
    assert votes.vetoed(query, labels).tolist() == [True, False, False]
    # the vetoed vote is gone: the ground voxel stays sidewalk at the person's time
    got = votes.propagate(query, 5 * 10**9, np.ones(3, bool))
    assert got.tolist() == [1, 9, 1]


def test_the_veto_needs_enough_static_votes_and_can_be_off() -> None:
    for veto, want in ((3, [False]), (0, [False]), (1, [True])):
        votes = VoxelVotes(PropagationConfig(static_veto_votes=veto), C)
        votes.add(_pts((0.1, 0.1, 0.1), (0.2, 0.1, 0.1)), np.array([0, 0], np.uint8), 0)
        votes.freeze()
        got = votes.vetoed(_pts((0.1, 0.1, 0.1)), np.array([11], np.uint8))  # a car
        assert got.tolist() == want, veto
    with pytest.raises(AdaptationError, match="static_veto_votes must be >= 0"):
        PropagationConfig(static_veto_votes=-1)
    with pytest.raises(AdaptationError, match="freeze"):
        VoxelVotes(PropagationConfig(), C).vetoed(_pts((0, 0, 0)), np.array([9], np.uint8))
