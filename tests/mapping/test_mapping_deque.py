"""The window of the last n scans against a brute-force reference, and order independence."""

from __future__ import annotations

from collections import deque

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, VoxelSnapshot

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
Scan = tuple[F32, F32, int]
Key = tuple[int, ...]
C = 4
DYNAMIC = (3,)


def make_scans(seed: int, count: int, points: int = 40, extent: float = 1.0) -> list[Scan]:
    """Scans over a few dozen voxels (0.25 m): voxels are revisited, and some drop out of
    the window while others stay."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        xyz = rng.uniform(0.0, extent, size=(points, 3)).astype(np.float32)
        alpha = rng.uniform(0.2, 2.0)
        probs = rng.dirichlet(np.full(C, alpha), size=points).astype(np.float32)
        out.append((xyz, probs, 1_000 * (k + 1)))
    return out


def normalize(v: F64) -> F64:
    out: F64 = v - np.logaddexp.reduce(v)
    return out


def is_dynamic(obs: F64, config: MapConfig) -> bool:
    if config.dynamic_policy != "short_only":
        return False
    dyn = [c in config.dynamic_classes for c in range(C)]
    return bool(obs[dyn].max() > obs[[not d for d in dyn]].max())


def observations(xyz: F32, probs: F32, config: MapConfig) -> dict[Key, F64]:
    """One scan's observation per voxel, one voxel at a time, in float64."""
    idx = np.floor(xyz.astype(np.float64) / config.voxel_size).astype(np.int64)
    out = {}
    for key in set(map(tuple, idx.tolist())):
        inside = (idx == np.array(key)).all(axis=1)
        logs = np.log(np.maximum(probs[inside].astype(np.float64), config.min_probability))
        obs = normalize(logs.sum(axis=0) if config.point_fusion == "product" else logs.mean(0))
        if config.horizon_scans > 0:  # the window stores what its dtype can hold
            obs = obs.astype(np.float32).astype(config.deque_dtype).astype(np.float64)
        out[key] = obs
    return out


def brute_force(scans: list[Scan], config: MapConfig) -> tuple[dict[Key, F64], dict[Key, F64]]:
    """Short and long log-posteriors per voxel from an explicit deque of whole scans."""
    window: deque[dict[Key, F64]] = deque()
    folded: dict[Key, list[F64]] = {}
    for xyz, probs, _stamp in scans:
        window.append(observations(xyz, probs, config))
        if len(window) > config.horizon_scans:
            leaving = window.popleft()
            if config.eviction == "fold":
                for key, obs in leaving.items():
                    if not is_dynamic(obs, config):
                        folded.setdefault(key, []).append(obs)
    short: dict[Key, list[F64]] = {}
    long: dict[Key, list[F64]] = {k: list(v) for k, v in folded.items()}
    for scan in window:
        for key, obs in scan.items():
            short.setdefault(key, []).append(obs)
            if not is_dynamic(obs, config):
                long.setdefault(key, []).append(obs)
    return (
        {k: normalize(np.sum(v, axis=0)) for k, v in short.items()},
        {k: normalize(np.sum(v, axis=0)) for k, v in long.items()},
    )


def integrate_all(scans: list[Scan], config: MapConfig) -> SemanticVoxelMap:
    voxel_map = SemanticVoxelMap(C, config)
    for xyz, probs, stamp in scans:
        voxel_map.integrate(xyz, probs, stamp)
    return voxel_map


def assert_matches(
    snapshot: VoxelSnapshot, reference: dict[tuple[int, ...], F64], atol: float
) -> None:
    keys = [tuple(k) for k in snapshot.keys.tolist()]
    assert keys == sorted(reference)
    expected = np.array([reference[k] for k in keys]).reshape(-1, C)
    np.testing.assert_allclose(snapshot.probs, np.exp(expected), atol=atol)
    np.testing.assert_allclose(snapshot.log_probs, expected, rtol=2e-4, atol=2e-3)


@st.composite
def configs(draw: st.DrawFn) -> MapConfig:
    horizon = draw(st.integers(0, 4))
    return MapConfig(
        horizon_scans=horizon,
        eviction="fold" if horizon == 0 else draw(st.sampled_from(["fold", "drop"])),
        dynamic_policy=draw(st.sampled_from(["keep", "short_only"])),
        dynamic_classes=DYNAMIC,
        point_fusion=draw(st.sampled_from(["product", "mean"])),
        deque_dtype="float32",
    )


@settings(max_examples=30, deadline=None)
@given(config=configs(), seed=st.integers(0, 2**31 - 1), count=st.integers(1, 9))
def test_eviction_matches_brute_force(config: MapConfig, seed: int, count: int) -> None:
    scans = make_scans(seed, count)
    voxel_map = integrate_all(scans, config)
    short, long = brute_force(scans, config)
    if config.keeps_short:
        assert_matches(voxel_map.snapshot("short"), short, atol=1e-5)
    if config.keeps_long:
        assert_matches(voxel_map.snapshot("long"), long, atol=1e-5)


def test_float16_deque_matches_brute_force_within_its_precision() -> None:
    config = MapConfig(horizon_scans=3, deque_dtype="float16")
    scans = make_scans(11, 9)
    voxel_map = integrate_all(scans, config)
    short, long = brute_force(scans, config)
    assert_matches(voxel_map.snapshot("short"), short, atol=2e-3)
    assert_matches(voxel_map.snapshot("long"), long, atol=2e-3)


def test_eviction_by_hand() -> None:
    # n = 2: after three scans the first has left the short horizon but not the long one.
    config = MapConfig(horizon_scans=2, deque_dtype="float32")
    voxel_map = SemanticVoxelMap(2, config)
    point = np.array([[0.1, 0.1, 0.1]], dtype=np.float32)
    for k, p in enumerate([0.9, 0.2, 0.3]):
        voxel_map.integrate(point, np.array([[p, 1 - p]], np.float32), k)
    short, _ = voxel_map.query(point, "short")
    long, _ = voxel_map.query(point, "long")
    np.testing.assert_allclose(short[0], np.array([0.06, 0.56]) / 0.62, rtol=1e-5)
    np.testing.assert_allclose(long[0], np.array([0.054, 0.056]) / 0.110, rtol=1e-5)


def test_a_scan_leaves_every_voxel_after_n_newer_scans() -> None:
    # The window counts the run's scans, not a voxel's observations: a voxel seen once and
    # then out of view leaves the short horizon n scans later and stays in the long one.
    voxel_map = SemanticVoxelMap(2, MapConfig(horizon_scans=3))
    here, there = np.array([[0.1, 0.1, 0.1]], np.float32), np.array([[5.1, 0.1, 0.1]], np.float32)
    voxel_map.integrate(here, np.array([[0.8, 0.2]], np.float32), 0)
    for k in range(1, 4):
        voxel_map.integrate(there, np.array([[0.5, 0.5]], np.float32), k)
        _, found = voxel_map.query(here, "short")
        assert found[0] == (k < 3)
    probs, found = voxel_map.query(here, "long")
    assert found[0]
    np.testing.assert_allclose(probs[0], [0.8, 0.2], rtol=1e-3)
    assert voxel_map.snapshot("short").num_voxels == 1
    assert voxel_map.snapshot("long").num_voxels == 2


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    horizon=st.integers(1, 6),
    dtype=st.sampled_from(["float16", "float32"]),
    data=st.data(),
)
def test_fusion_is_order_independent_within_the_horizon(
    seed: int, horizon: int, dtype: str, data: st.DataObject
) -> None:
    config = MapConfig(horizon_scans=horizon, deque_dtype=dtype)  # type: ignore[arg-type]
    scans = make_scans(seed, horizon)
    order = data.draw(st.permutations(range(horizon)))
    shuffled = [(scans[i][0], scans[i][1], 1_000 * (k + 1)) for k, i in enumerate(order)]
    a, b = integrate_all(scans, config), integrate_all(shuffled, config)
    for horizon_name in ("short", "long"):
        sa, sb = a.snapshot(horizon_name), b.snapshot(horizon_name)
        np.testing.assert_array_equal(sa.keys, sb.keys)
        np.testing.assert_array_equal(sa.counts, sb.counts)
        np.testing.assert_allclose(sa.probs, sb.probs, atol=1e-6)
        np.testing.assert_allclose(sa.means, sb.means, atol=1e-6)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), data=st.data())
def test_infinite_horizon_is_order_independent_beyond_the_deque(
    seed: int, data: st.DataObject
) -> None:
    config = MapConfig(horizon_scans=2, deque_dtype="float16")
    scans = make_scans(seed, 7)
    order = data.draw(st.permutations(range(7)))
    shuffled = [(scans[i][0], scans[i][1], 1_000 * (k + 1)) for k, i in enumerate(order)]
    la = integrate_all(scans, config).snapshot("long")
    lb = integrate_all(shuffled, config).snapshot("long")
    np.testing.assert_allclose(la.probs, lb.probs, atol=1e-5)
