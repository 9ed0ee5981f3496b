"""The integration hot path's kernels against plain numpy: half floats, OpenCV planes, rows."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, _half, _planes
from semfuse_cli.mapping._store import VoxelStore
from semfuse_cli.mapping.log_bayes import log_normalize_class_major, log_scores

F32 = NDArray[np.float32]
ALL_HALVES = np.arange(1 << 16, dtype=np.uint32).astype(np.uint16).view(np.float16)
FINITE_HALVES = ALL_HALVES[np.isfinite(ALL_HALVES)]


@pytest.fixture(params=[True, False], ids=["opencv", "numpy"])
def half_path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[bool]:
    """Run a test with OpenCV's half conversion (where these bindings have one) and with the
    numpy fallback."""
    use_opencv = bool(request.param)
    if use_opencv and not _half._opencv_converts_half():
        pytest.skip("these OpenCV bindings convert no float16 arrays")
    monkeypatch.setattr(_half, "USE_OPENCV", use_opencv)
    yield use_opencv


def float32_around_halves() -> F32:
    """Every finite half, the float32 values 1 ulp beside it and the midpoints to the next
    half (the rounding ties), within the half range."""
    exact = FINITE_HALVES.astype(np.float32)
    beside = np.concatenate([np.nextafter(exact, -np.inf), np.nextafter(exact, np.inf)])
    ordered = np.sort(exact)
    ties = (ordered[:-1].astype(np.float64) + ordered[1:]) / 2
    values = np.concatenate([exact, beside, ties.astype(np.float32), [-0.0, 0.0]])
    inside: F32 = values[np.abs(values) <= 65504].astype(np.float32)
    return inside


def test_to_float16_rounds_like_astype(half_path: bool) -> None:
    values = float32_around_halves().reshape(1, -1)
    expected = values.astype(np.float16)
    np.testing.assert_array_equal(
        _half.to_float16(values).view(np.uint16), expected.view(np.uint16)
    )


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.sampled_from([1e-7, 1e-4, 1.0, 30.0, 6e4]))
def test_to_float16_of_random_planes(seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    values = np.clip(rng.normal(scale=scale, size=(15, 257)), -65504, 65504).astype(np.float32)
    default = _half.USE_OPENCV
    for use_opencv in {False, _half._opencv_converts_half()}:
        _half.USE_OPENCV = use_opencv  # hypothesis runs no function-scoped fixtures
        try:
            got = _half.to_float16(values)
        finally:
            _half.USE_OPENCV = default
        assert got.shape == values.shape and got.dtype == np.float16
        np.testing.assert_array_equal(
            got.view(np.uint16), values.astype(np.float16).view(np.uint16)
        )


def test_to_float16_leaves_its_input_alone(half_path: bool) -> None:
    values = np.array([[-1.5, -3e-6, 0.0], [2.0, -65504.0, 7e-8]], dtype=np.float32)
    before = values.copy()
    _half.to_float16(values)
    np.testing.assert_array_equal(values, before)


def test_add_float16_adds_every_half_exactly(half_path: bool) -> None:
    halves = FINITE_HALVES.reshape(1, -1)
    rng = np.random.default_rng(3)
    for acc in (np.zeros(halves.shape, np.float32), rng.normal(size=halves.shape) * 40):
        acc32 = acc.astype(np.float32)
        expected = acc32 + halves.astype(np.float32)
        _half.add_float16(acc32, halves)
        np.testing.assert_array_equal(acc32.view(np.uint32), expected.view(np.uint32))


def test_empty_halves(half_path: bool) -> None:
    assert _half.to_float16(np.zeros((15, 0), np.float32)).shape == (15, 0)
    acc = np.zeros((0, 15), np.float32)
    _half.add_float16(acc, np.zeros((0, 15), np.float16))
    assert acc.shape == (0, 15)


def test_both_half_paths_build_the_same_map(monkeypatch: pytest.MonkeyPatch) -> None:
    if not _half._opencv_converts_half():
        pytest.skip("these OpenCV bindings convert no float16 arrays")
    rng = np.random.default_rng(5)
    scans = [
        (
            rng.uniform(-2, 2, size=(500, 3)).astype(np.float32),
            rng.dirichlet(np.full(6, 0.4), size=500).astype(np.float32),
        )
        for _ in range(7)
    ]
    maps = []
    for use_opencv in (True, False):
        monkeypatch.setattr(_half, "USE_OPENCV", use_opencv)
        voxel_map = SemanticVoxelMap(6, MapConfig(horizon_scans=3))
        for k, (xyz, probs) in enumerate(scans):
            voxel_map.integrate(xyz, probs, k)
        maps.append(voxel_map)
    for horizon in ("short", "long"):
        a, b = maps[0].snapshot(horizon), maps[1].snapshot(horizon)
        np.testing.assert_array_equal(a.log_probs, b.log_probs)
    for ra, rb in zip(maps[0]._window, maps[1]._window, strict=True):
        np.testing.assert_array_equal(ra.obs.view(np.uint16), rb.obs.view(np.uint16))


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    classes=st.integers(2, 20),
    count=st.integers(1, 300),
    scale=st.sampled_from([0.1, 5.0, 300.0]),
)
def test_planes_normalise_like_log_bayes(seed: int, classes: int, count: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    c = (rng.normal(scale=scale, size=(classes, count)) - scale).astype(np.float32)
    expected = log_normalize_class_major(c)
    got = _planes.log_normalize_planes(c.copy())
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=2e-6)
    np.testing.assert_allclose(np.exp(got.astype(np.float64)).sum(axis=0), 1.0, rtol=1e-5)


def test_clamped_log_matches_log_scores() -> None:
    rng = np.random.default_rng(1)
    scores = rng.dirichlet(np.full(15, 0.3), size=4000).astype(np.float32)
    scores[::9, 4] = 0.0
    expected = log_scores(scores, 1e-6)
    got = _planes.clamped_log(scores, 1e-6)
    np.testing.assert_allclose(got, expected, rtol=0, atol=2e-6)
    assert got[0, 4] == pytest.approx(np.log(1e-6), abs=2e-6)
    bad = np.array([[np.nan, 0.5], [np.inf, 0.5]], dtype=np.float32)
    assert not np.isfinite(_planes.clamped_log(bad, 1e-6)[:, 0]).any()


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
@pytest.mark.parametrize("shape", [(15, 4), (3, 1), (1, 5), (7, 0), (0, 3)])
def test_transpose(dtype: type[np.floating], shape: tuple[int, int]) -> None:
    a = np.arange(np.prod(shape), dtype=np.float32).reshape(shape).astype(dtype)
    out = _planes.transpose(a)
    assert out.dtype == dtype and out.flags.c_contiguous
    np.testing.assert_array_equal(out, a.T)


def test_store_put_and_take_rows() -> None:
    config = MapConfig()
    store = VoxelStore(15, config)
    first = store.append(1000)
    rng = np.random.default_rng(2)
    rows = rng.permutation(np.arange(first, first + 1000))[:300]
    folded = rng.normal(size=(300, 15)).astype(np.float32)
    mean = rng.normal(size=(300, 3)).astype(np.float64)  # cast on the way in, as fancy indexing
    store.put("folded", rows, folded)
    store.put("mean", rows.astype(np.int32), mean)
    store.put("num_points", rows, np.arange(300, dtype=np.int64))
    np.testing.assert_array_equal(store.take("folded", rows), folded)
    np.testing.assert_array_equal(store["mean"][rows], mean.astype(np.float32))
    np.testing.assert_array_equal(store.take("num_points", rows), np.arange(300))
    untouched = np.setdiff1d(np.arange(1000), rows)
    assert not store["folded"][untouched].any() and not store["mean"][untouched].any()
    drop = VoxelStore(15, MapConfig(eviction="drop"))
    drop.append(10)
    drop.put("folded", np.arange(3), np.zeros((3, 0), np.float32))  # a zero-width column
    assert drop["folded"].shape == (drop.capacity, 0)


@pytest.mark.parametrize("shape", [(1, 1), (4, 1), (1, 4), (2, 1), (3, 5)])
def test_tiny_arrays_beside_a_number(shape: tuple[int, int], half_path: bool) -> None:
    """OpenCV's bindings read a (1, 1) or (4, 1) array beside a number as a Scalar (four
    values back, or nothing clamped): such arrays go to numpy (one class and one point, or
    a four-class taxonomy and one voxel)."""
    rng = np.random.default_rng(sum(shape))
    x = rng.uniform(0.01, 1.0, shape).astype(np.float32)
    x.flat[0] = 1e-9
    got = _planes.clamped_log(x, 1e-4)
    assert got.shape == shape
    np.testing.assert_allclose(got, np.log(np.maximum(x, 1e-4)), atol=1e-6)
    low = -x
    _planes.clamp_below(low, -0.5)
    np.testing.assert_array_equal(low, np.maximum(-x, np.float32(-0.5)))
    half = _half.to_float16(x)
    assert half.shape == shape
    np.testing.assert_array_equal(half.view(np.uint16), x.astype(np.float16).view(np.uint16))
