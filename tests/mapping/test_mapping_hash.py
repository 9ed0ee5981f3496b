"""The vectorised voxel hash index and the key packing, against plain Python references."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.mapping._keys import (
    INDEX_MAX,
    INDEX_MIN,
    ExtentError,
    pack,
    pack_coords,
    unpack,
    voxel_runs,
)
from semfuse_cli.mapping._voxel_hash import VoxelHashIndex


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    batches=st.lists(st.integers(0, 3000), min_size=1, max_size=6),
    spread=st.sampled_from([50, 10**6, 2**62]),
)
def test_index_agrees_with_a_dict(seed: int, batches: list[int], spread: int) -> None:
    rng = np.random.default_rng(seed)
    index = VoxelHashIndex()
    column = np.zeros(0, dtype=np.uint64)
    reference: dict[int, int] = {}
    for size in batches:
        candidates = np.unique(rng.integers(0, spread, size=size).astype(np.uint64))
        rows = index.find(candidates, column)
        for key, row in zip(candidates.tolist(), rows.tolist(), strict=True):
            assert row == reference.get(key, -1)
        new = candidates[rows < 0]
        first = column.shape[0]
        column = np.concatenate([column, new])
        index.insert(column, first)
        reference.update({int(k): first + i for i, k in enumerate(new.tolist())})
        assert index.size == len(reference)
    probe = rng.integers(0, spread, size=500).astype(np.uint64)
    expected = [reference.get(k, -1) for k in probe.tolist()]
    np.testing.assert_array_equal(index.find(probe, column), expected)
    index.rebuild(column)
    np.testing.assert_array_equal(index.find(probe, column), expected)


def test_index_load_stays_at_most_one_half() -> None:
    index = VoxelHashIndex()
    column = np.arange(100_000, dtype=np.uint64) * np.uint64(7919)
    index.insert(column, 0)
    assert index.nbytes // 4 >= 2 * 100_000
    np.testing.assert_array_equal(index.find(column[::7], column), np.arange(0, 100_000, 7))


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(int(INDEX_MIN[0]), int(INDEX_MAX[0])),
            st.integers(int(INDEX_MIN[1]), int(INDEX_MAX[1])),
            st.integers(int(INDEX_MIN[2]), int(INDEX_MAX[2])),
        ),
        min_size=1,
        max_size=50,
    )
)
def test_pack_round_trips_and_sorts_lexicographically(indices: list[tuple[int, int, int]]) -> None:
    idx = np.array(indices, dtype=np.int64)
    keys = pack(idx)
    np.testing.assert_array_equal(unpack(keys), idx)
    by_key = idx[np.argsort(keys, kind="stable")]
    by_lex = idx[np.lexsort((idx[:, 2], idx[:, 1], idx[:, 0]))]
    np.testing.assert_array_equal(by_key, by_lex)


def test_pack_coords_matches_floor_division_and_checks_the_extent() -> None:
    coords = np.array([[0.0, -0.1, 0.25, 1e3], [0.2, 0.3, -7.5, 0.0], [-0.25, 0.0, 4.0, 1.0]])
    keys = pack_coords(coords.astype(np.float32), 0.25)
    np.testing.assert_array_equal(
        unpack(keys), [[0, 0, -1], [-1, 1, 0], [1, -30, 16], [4000, 0, 4]]
    )
    far = np.array([[0.0], [0.0], [1e5]], dtype=np.float32)  # z index 400000 > 32767
    try:
        pack_coords(far, 0.25)
    except ExtentError as err:
        assert err.outside.tolist() == [True]
    else:
        raise AssertionError("expected ExtentError")


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    count=st.integers(0, 2000),
    extent=st.sampled_from([0.3, 5.0, 300.0, 4e5]),
)
def test_voxel_runs_group_points_like_unique(seed: int, count: int, extent: float) -> None:
    # Small scans take the composite-key sort; the 4e5 m ones need more than 64 bits of
    # local voxel index and point number and take the argsort of the packed keys.
    rng = np.random.default_rng(seed)
    coords = rng.uniform(-extent, extent, size=(3, count)).astype(np.float32)
    coords[2] /= 100.0  # the z range of the key is smaller
    coords[:, ::3] = coords[:, :1]  # points sharing a voxel
    runs = voxel_runs(coords, 0.25)
    keys, inverse, counts = np.unique(
        pack_coords(coords, 0.25), return_inverse=True, return_counts=True
    )
    np.testing.assert_array_equal(runs.keys, keys)
    np.testing.assert_array_equal(runs.run, inverse)
    np.testing.assert_array_equal(runs.counts, counts)


def test_voxel_runs_check_the_extent() -> None:
    coords = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1e5]], dtype=np.float32)
    try:
        voxel_runs(coords, 0.25)
    except ExtentError as err:
        assert err.outside.tolist() == [False, True]
    else:
        raise AssertionError("expected ExtentError")
