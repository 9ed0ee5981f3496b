"""Integrating scans into the voxel map: conventions, statistics, queries and errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.mapping import (
    MapConfig,
    MapHorizonError,
    MapInputError,
    SemanticVoxelMap,
)

F32 = NDArray[np.float32]


def pts(*rows: tuple[float, float, float]) -> F32:
    return np.array(rows, dtype=np.float32)


def scores(*rows: tuple[float, ...]) -> F32:
    return np.array(rows, dtype=np.float32)


def normalized(log_values: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = np.exp(log_values - np.logaddexp.reduce(log_values))
    return out


def test_voxel_index_centre_and_mean_follow_the_grid_convention() -> None:
    voxel_map = SemanticVoxelMap(2, MapConfig(voxel_size=0.5))
    voxel_map.integrate(
        pts((0.1, 0.2, 0.3), (0.3, 0.4, 0.1), (-0.1, 0.0, 0.0), (1.0, -0.5, 0.49)),
        scores((0.9, 0.1), (0.8, 0.2), (0.3, 0.7), (0.5, 0.5)),
        stamp_ns=7,
    )
    snap = voxel_map.snapshot("long")
    # floor(xyz / 0.5); a coordinate on a face belongs to the upper voxel; sorted by index.
    np.testing.assert_array_equal(snap.keys, [[-1, 0, 0], [0, 0, 0], [2, -1, 0]])
    np.testing.assert_allclose(snap.centers, [[-0.25, 0.25, 0.25], [0.25] * 3, [1.25, -0.25, 0.25]])
    np.testing.assert_allclose(snap.means[1], [0.2, 0.3, 0.2], rtol=1e-6)
    np.testing.assert_array_equal(snap.counts, [1, 2, 1])
    np.testing.assert_array_equal(snap.scan_counts, [1, 1, 1])
    np.testing.assert_array_equal(snap.first_ns, [7, 7, 7])
    # Two points in one voxel multiply (point_fusion="product"): 0.72 : 0.02.
    np.testing.assert_allclose(snap.probs[1], [0.72 / 0.74, 0.02 / 0.74], rtol=1e-3)
    np.testing.assert_array_equal(snap.labels, [1, 0, 0])
    assert voxel_map.num_voxels == 3 and voxel_map.num_scans == 1


def test_mean_point_fusion_is_one_vote_per_scan() -> None:
    config = MapConfig(point_fusion="mean", deque_dtype="float32")
    voxel_map = SemanticVoxelMap(2, config)
    voxel_map.integrate(pts((0.1, 0.1, 0.1), (0.2, 0.1, 0.1)), scores((0.9, 0.1), (0.8, 0.2)), 0)
    probs, _ = voxel_map.query(pts((0.05, 0.05, 0.05)), "short")
    # Geometric mean sqrt(0.72) : sqrt(0.02).
    np.testing.assert_allclose(probs[0], normalized(0.5 * np.log([0.72, 0.02])), rtol=1e-5)


def test_statistics_accumulate_over_scans() -> None:
    voxel_map = SemanticVoxelMap(3, MapConfig())
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((1.0, 0.0, 0.0)), 100)
    voxel_map.integrate(pts((0.2, 0.2, 0.2), (0.2, 0.2, 0.0)), scores((1, 0, 0), (1, 0, 0)), 250)
    snap = voxel_map.snapshot("short")
    np.testing.assert_allclose(snap.means, [[0.5 / 3, 0.5 / 3, 0.1]], rtol=1e-6)
    np.testing.assert_array_equal(snap.counts, [3])
    np.testing.assert_array_equal(snap.scan_counts, [2])
    np.testing.assert_array_equal(snap.first_ns, [100])
    np.testing.assert_array_equal(snap.last_ns, [250])
    assert snap.entropy[0] < 1e-4


def test_query_reports_found_and_leaves_unknown_voxels_empty() -> None:
    voxel_map = SemanticVoxelMap(2, MapConfig(deque_dtype="float32"))
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.25, 0.75)), 0)
    probs, found = voxel_map.query(
        pts((0.2, 0.2, 0.2), (5.0, 5.0, 5.0), (np.nan, 0.0, 0.0), (1e12, 0.0, 0.0)), "long"
    )
    np.testing.assert_array_equal(found, [True, False, False, False])
    np.testing.assert_allclose(probs[0], [0.25, 0.75], rtol=1e-6)
    np.testing.assert_array_equal(probs[1:], 0.0)
    assert probs.dtype == np.float32


def test_non_finite_points_are_skipped() -> None:
    voxel_map = SemanticVoxelMap(2)
    voxel_map.integrate(
        pts((np.nan, 0.0, 0.0), (0.1, 0.1, 0.1), (np.inf, 1.0, 1.0)),
        scores((0.5, 0.5), (0.9, 0.1), (0.5, 0.5)),
        0,
    )
    assert voxel_map.num_voxels == 1
    np.testing.assert_array_equal(voxel_map.snapshot("long").counts, [1])


def test_empty_scan_is_recorded() -> None:
    voxel_map = SemanticVoxelMap(4)
    voxel_map.integrate(np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32), 5)
    assert voxel_map.num_voxels == 0 and voxel_map.num_scans == 1
    assert voxel_map.snapshot("long").num_voxels == 0


def test_dynamic_classes_stay_out_of_the_long_horizon() -> None:
    person = 2
    config = MapConfig(
        horizon_scans=1,
        dynamic_policy="short_only",
        dynamic_classes=(person,),
        deque_dtype="float32",
    )
    keep = MapConfig(horizon_scans=1, deque_dtype="float32")
    road, person_scan, car = (0.7, 0.2, 0.1), (0.1, 0.1, 0.8), (0.2, 0.6, 0.2)
    maps = {name: SemanticVoxelMap(3, cfg) for name, cfg in (("dyn", config), ("keep", keep))}
    voxel, elsewhere = pts((0.1, 0.1, 0.1)), pts((3.1, 0.1, 0.1))
    for voxel_map in maps.values():
        voxel_map.integrate(voxel, scores(road), 0)
        voxel_map.integrate(np.vstack([voxel, elsewhere]), scores(person_scan, person_scan), 1)
    dyn = maps["dyn"]
    short, _ = dyn.query(voxel, "short")
    long, _ = dyn.query(voxel, "long")
    np.testing.assert_allclose(short[0], person_scan, rtol=1e-5)  # the person is visible now
    np.testing.assert_allclose(long[0], road, rtol=1e-5)  # but not in the long-term map
    _, found_long = dyn.query(elsewhere, "long")
    assert not found_long[0]  # a voxel only persons occupied has no long-term evidence
    assert dyn.snapshot("long").num_voxels == 1 and dyn.snapshot("short").num_voxels == 2

    for voxel_map in maps.values():  # the person scan leaves the window
        voxel_map.integrate(voxel, scores(car), 2)
    assert dyn.snapshot("short").num_voxels == 1  # the person's other voxel is gone from it
    logs = np.log(np.array([road, person_scan, car]))
    dyn_long, _ = dyn.query(voxel, "long")
    keep_long, _ = maps["keep"].query(voxel, "long")
    np.testing.assert_allclose(dyn_long[0], normalized(logs[0] + logs[2]), rtol=1e-5)
    np.testing.assert_allclose(keep_long[0], normalized(logs.sum(axis=0)), rtol=1e-5)


def test_drop_mode_forgets_evicted_scans() -> None:
    voxel_map = SemanticVoxelMap(2, MapConfig(horizon_scans=2, eviction="drop"))
    voxel = pts((0.1, 0.1, 0.1))
    for k, s in enumerate([(0.99, 0.01), (0.3, 0.7), (0.4, 0.6)]):
        voxel_map.integrate(voxel, scores(s), k)
    probs, _ = voxel_map.query(voxel, "short")
    np.testing.assert_allclose(probs[0], normalized(np.log([0.12, 0.42])), rtol=2e-3)
    with pytest.raises(MapHorizonError, match="keeps no infinite-horizon estimate"):
        voxel_map.query(voxel, "long")
    with pytest.raises(MapHorizonError, match="eviction='fold'"):
        voxel_map.snapshot("long")


def test_long_only_map_has_no_short_horizon() -> None:
    voxel_map = SemanticVoxelMap(2, MapConfig(horizon_scans=0))
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.6, 0.4)), 0)
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.6, 0.4)), 1)
    probs, _ = voxel_map.query(pts((0.1, 0.1, 0.1)), "long")
    np.testing.assert_allclose(probs[0], [0.36 / 0.52, 0.16 / 0.52], rtol=1e-5)
    with pytest.raises(MapHorizonError, match="keeps no short horizon"):
        voxel_map.snapshot("short")


def test_unknown_horizon() -> None:
    with pytest.raises(MapHorizonError, match="horizon must be 'short' or 'long'"):
        SemanticVoxelMap(2).query(pts((0.0, 0.0, 0.0)), "medium")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("points", "class_scores", "match"),
    [
        (np.zeros((4, 2), np.float32), np.zeros((4, 3), np.float32), r"shape \(N, 3\)"),
        (np.zeros((4, 3), np.float32), np.zeros((4, 2), np.float32), r"shape \(4, 3\)"),
        (np.zeros((4, 3), np.float32), np.zeros((5, 3), np.float32), r"shape \(4, 3\)"),
        (np.zeros((4, 3), np.int32), np.zeros((4, 3), np.float32), "floating point"),
        (
            np.zeros((2, 3), np.float32),
            np.array([[0.5, np.nan, 0.5], [1, 0, 0]], np.float32),
            "NaN or infinite class scores",
        ),
        (np.array([[1e9, 0, 0]], np.float32), np.ones((1, 3), np.float32), "beyond the map's"),
    ],
)
def test_bad_scans_raise_and_leave_the_map_unchanged(
    points: F32, class_scores: F32, match: str
) -> None:
    voxel_map = SemanticVoxelMap(3)
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.2, 0.3, 0.5)), 0)
    before = voxel_map.snapshot("long")
    with pytest.raises(MapInputError, match=match):
        voxel_map.integrate(points, class_scores, 1)
    after = voxel_map.snapshot("long")
    assert voxel_map.num_scans == 1 and after.num_voxels == before.num_voxels
    np.testing.assert_array_equal(after.log_probs, before.log_probs)


def test_stamps_must_not_decrease() -> None:
    voxel_map = SemanticVoxelMap(2)
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.5, 0.5)), 10)
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.5, 0.5)), 10)
    with pytest.raises(MapInputError, match="precedes the last integrated scan"):
        voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.5, 0.5)), 9)
    with pytest.raises(MapInputError, match="stamp_ns must be an int"):
        voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.5, 0.5)), 11.0)  # type: ignore[arg-type]


def test_query_shape_error() -> None:
    with pytest.raises(MapInputError, match=r"query points must have shape \(M, 3\)"):
        SemanticVoxelMap(2).query(np.zeros((3, 2), np.float32), "long")


def test_growth_keeps_every_voxel_findable() -> None:
    rng = np.random.default_rng(4)
    voxel_map = SemanticVoxelMap(4, MapConfig(voxel_size=1.0, horizon_scans=2))
    seen = []
    for k in range(6):
        points = rng.uniform(-40, 40, size=(3000, 3)).astype(np.float32)
        voxel_map.integrate(points, rng.dirichlet(np.ones(4), 3000).astype(np.float32), k)
        seen.append(points)
    everything = np.vstack(seen)
    _, found = voxel_map.query(everything, "long")
    assert found.all()
    expected = np.unique(np.floor(everything / 1.0).astype(np.int64), axis=0).shape[0]
    assert voxel_map.num_voxels == expected
    assert voxel_map.nbytes >= expected * voxel_map.bytes_per_voxel


def test_an_empty_scan_can_fill_the_window() -> None:
    voxel_map = SemanticVoxelMap(2, MapConfig(horizon_scans=1))
    voxel_map.integrate(pts((0.1, 0.1, 0.1)), scores((0.7, 0.3)), 0)
    voxel_map.integrate(np.zeros((0, 3), np.float32), np.zeros((0, 2), np.float32), 1)
    assert voxel_map.snapshot("short").num_voxels == 0
    probs, found = voxel_map.query(pts((0.1, 0.1, 0.1)), "long")
    assert found[0]
    np.testing.assert_allclose(probs[0], [0.7, 0.3], rtol=1e-3)
