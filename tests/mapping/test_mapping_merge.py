"""Merging maps equals integrating both flights, and the merge is associative."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.mapping import MapConfig, MapMergeError, SemanticVoxelMap, merge_maps
from semfuse_cli.mapping.config import Horizon

F32 = NDArray[np.float32]
Scan = tuple[F32, F32, int]
C = 4


def make_scans(seed: int, count: int, tied_stamps: bool = False) -> list[Scan]:
    rng = np.random.default_rng(seed)
    stamps = np.sort(rng.integers(0, count if tied_stamps else 10**9, size=count))
    out = []
    for k in range(count):
        xyz = rng.uniform(-0.25, 0.75, size=(30, 3)).astype(np.float32)
        probs = rng.dirichlet(np.full(C, rng.uniform(0.3, 2.0)), size=30).astype(np.float32)
        out.append((xyz, probs, int(stamps[k])))
    return out


def integrate(scans: list[Scan], config: MapConfig) -> SemanticVoxelMap:
    voxel_map = SemanticVoxelMap(C, config)
    for xyz, probs, stamp in scans:
        voxel_map.integrate(xyz, probs, stamp)
    return voxel_map


def assert_same_map(a: SemanticVoxelMap, b: SemanticVoxelMap) -> None:
    assert a.num_voxels == b.num_voxels and a.num_scans == b.num_scans
    np.testing.assert_array_equal(np.sort(a.scan_stamps_ns), np.sort(b.scan_stamps_ns))
    horizons: list[Horizon] = []
    if a.config.keeps_short:
        horizons.append("short")
    if a.config.keeps_long:
        horizons.append("long")
    for horizon in horizons:
        sa, sb = a.snapshot(horizon), b.snapshot(horizon)
        np.testing.assert_array_equal(sa.keys, sb.keys)
        np.testing.assert_array_equal(sa.counts, sb.counts)
        np.testing.assert_array_equal(sa.scan_counts, sb.scan_counts)
        np.testing.assert_array_equal(sa.first_ns, sb.first_ns)
        np.testing.assert_array_equal(sa.last_ns, sb.last_ns)
        np.testing.assert_allclose(sa.means, sb.means, atol=1e-6)
        np.testing.assert_allclose(sa.probs, sb.probs, atol=1e-5)
        np.testing.assert_allclose(sa.log_probs, sb.log_probs, rtol=1e-4, atol=1e-3)


@st.composite
def configs(draw: st.DrawFn) -> MapConfig:
    horizon = draw(st.integers(0, 3))
    return MapConfig(
        horizon_scans=horizon,
        eviction="fold" if horizon == 0 else draw(st.sampled_from(["fold", "drop"])),
        dynamic_policy=draw(st.sampled_from(["keep", "short_only"])),
        dynamic_classes=(3,),
        deque_dtype=draw(st.sampled_from(["float16", "float32"])),
    )


@settings(max_examples=30, deadline=None)
@given(
    config=configs(),
    seed=st.integers(0, 2**31 - 1),
    owners=st.lists(st.booleans(), min_size=1, max_size=8),
    tied=st.booleans(),
)
def test_merge_equals_integrating_both(
    config: MapConfig, seed: int, owners: list[bool], tied: bool
) -> None:
    scans = make_scans(seed, len(owners), tied_stamps=tied)
    in_a = [s for s, mine in zip(scans, owners, strict=True) if mine]
    in_b = [s for s, mine in zip(scans, owners, strict=True) if not mine]
    # The reference order: by stamp, a's scans first on equal stamps.
    both = sorted(
        [(s[2], 0, i, s) for i, s in enumerate(in_a)]
        + [(s[2], 1, i, s) for i, s in enumerate(in_b)],
        key=lambda item: item[:3],
    )
    merged = merge_maps(integrate(in_a, config), integrate(in_b, config))
    reference = integrate([item[3] for item in both], config)
    assert_same_map(merged, reference)
    # Same deque state, not only the same estimates: both continue identically.
    extra = make_scans(seed + 1, 2)
    for xyz, probs, _ in extra:
        stamp = 10**9 + 1
        merged.integrate(xyz, probs, stamp)
        reference.integrate(xyz, probs, stamp)
    assert_same_map(merged, reference)


@settings(max_examples=20, deadline=None)
@given(
    config=configs(),
    seed=st.integers(0, 2**31 - 1),
    split=st.tuples(st.integers(0, 3), st.integers(0, 3)),
)
def test_merge_is_associative(config: MapConfig, seed: int, split: tuple[int, int]) -> None:
    scans = make_scans(seed, 9)
    groups = [scans[0::3][: split[0] + 1], scans[1::3][: split[1] + 1], scans[2::3]]
    a, b, c = (integrate(g, config) for g in groups)
    left = merge_maps(merge_maps(a, b), c)
    right = merge_maps(a, merge_maps(b, c))
    assert_same_map(left, right)
    assert_same_map(left, a.merge(b).merge(c))


def test_merge_leaves_its_inputs_alone_and_handles_empty_maps() -> None:
    config = MapConfig(horizon_scans=2)
    scans = make_scans(5, 4)
    a = integrate(scans, config)
    before = a.snapshot("long").log_probs.copy()
    empty = SemanticVoxelMap(C, config)
    assert_same_map(merge_maps(a, empty), a)
    assert_same_map(merge_maps(empty, a), a)
    np.testing.assert_array_equal(a.snapshot("long").log_probs, before)
    assert merge_maps(empty, empty).num_voxels == 0


def test_incompatible_maps_do_not_merge() -> None:
    a = SemanticVoxelMap(C, MapConfig(voxel_size=0.25))
    with pytest.raises(MapMergeError, match=r"voxel_size: 0.25 vs 0.5"):
        merge_maps(a, SemanticVoxelMap(C, MapConfig(voxel_size=0.5)))
    with pytest.raises(MapMergeError, match="4-class map with a 5-class map"):
        merge_maps(a, SemanticVoxelMap(5, MapConfig(voxel_size=0.25)))
