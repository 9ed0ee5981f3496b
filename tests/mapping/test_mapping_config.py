"""MapConfig validation and the memory model."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from semfuse_cli.errors import ConfigError
from semfuse_cli.mapping import MapConfig, MapConfigError, SemanticVoxelMap, bytes_per_voxel
from semfuse_cli.mapping.memory import (
    bytes_per_observation,
    bytes_per_voxel_by_column,
    estimate_flight_memory,
)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"voxel_size": 0.0}, "voxel_size must be > 0"),
        ({"voxel_size": float("nan")}, "voxel_size must be a finite"),
        ({"horizon_scans": -1}, r"horizon_scans must be an integer in \[0, 10_000\]"),
        ({"horizon_scans": 10_001}, r"horizon_scans must be an integer in \[0, 10_000\]"),
        ({"horizon_scans": 2.5}, "horizon_scans must be an integer"),
        ({"eviction": "forget"}, "eviction must be one of 'drop', 'fold'"),
        ({"dynamic_policy": "ignore"}, "dynamic_policy must be one of"),
        ({"point_fusion": "max"}, "point_fusion must be one of"),
        ({"deque_dtype": "float64"}, "deque_dtype must be one of"),
        ({"horizon_scans": 0, "eviction": "drop"}, "would discard every scan"),
        ({"min_probability": 0.0}, r"min_probability must lie in \(0, 1\)"),
        ({"min_probability": 1.0}, r"min_probability must lie in \(0, 1\)"),
        ({"dynamic_classes": (3, -1)}, "dynamic_classes must be non-negative integer"),
    ],
)
def test_bad_values_name_the_key(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(MapConfigError, match=match):
        MapConfig(**kwargs)


def test_config_error_is_a_config_error() -> None:
    with pytest.raises(ConfigError):
        MapConfig(voxel_size=-1.0)


def test_dynamic_classes_must_exist_when_used() -> None:
    config = MapConfig(dynamic_policy="short_only", dynamic_classes=(2, 9))
    with pytest.raises(MapConfigError, match=r"dynamic_classes \[9\] are not class ids"):
        SemanticVoxelMap(5, config)
    SemanticVoxelMap(5, MapConfig(dynamic_policy="keep", dynamic_classes=(2, 9)))
    every = MapConfig(dynamic_policy="short_only", dynamic_classes=(0, 1, 2))
    with pytest.raises(MapConfigError, match="name every class"):
        SemanticVoxelMap(3, every)


@pytest.mark.parametrize("num_classes", [1, 257])
def test_class_count_range(num_classes: int) -> None:
    with pytest.raises(MapConfigError, match=r"num_classes must lie in \[2, 256\]"):
        SemanticVoxelMap(num_classes)


def test_bytes_per_voxel_by_hand() -> None:
    c = 15
    base = 8 + 12 + 4 + 4 + 4 + 4  # key, mean, points, scans, first and last scan id
    long = 4 * c + 4  # folded float32 log-probabilities + fold count
    assert bytes_per_voxel(c, MapConfig()) == base + long == 100
    assert bytes_per_voxel(c, MapConfig(eviction="drop")) == base == 36
    assert bytes_per_voxel(c, MapConfig(horizon_scans=0)) == 100
    by_column = bytes_per_voxel_by_column(c, MapConfig(eviction="drop"))
    assert "folded" not in by_column and by_column["mean"] == 12
    # One voxel observation in the window: float16 log-probabilities, row, dynamic flag.
    assert bytes_per_observation(c, MapConfig()) == 2 * c + 4 + 1 == 35
    assert bytes_per_observation(c, MapConfig(deque_dtype="float32")) == 65
    assert bytes_per_observation(c, MapConfig(horizon_scans=0)) == 0


def test_flight_memory_model() -> None:
    estimate = estimate_flight_memory(
        15,
        MapConfig(),
        initial_voxels=1000,
        new_voxels_per_scan=10.0,
        voxels_per_scan=500.0,
        num_scans=6000,
    )
    assert estimate.num_voxels == 61_000
    assert estimate.bytes_rows == 61_000 * 100
    assert estimate.bytes_window == 10 * 500 * 35
    assert estimate.bytes_total == int(61_000 * 100 * 1.125) + 61_000 * 16 + 10 * 500 * 35


def test_map_reports_its_memory() -> None:
    voxel_map = SemanticVoxelMap(15, MapConfig(horizon_scans=3))
    rng = np.random.default_rng(0)
    for k in range(5):
        xyz = rng.uniform(0, 10, size=(2000, 3)).astype(np.float32)
        voxel_map.integrate(xyz, rng.dirichlet(np.ones(15), 2000).astype(np.float32), k)
    v = voxel_map.num_voxels
    assert voxel_map.bytes_per_voxel == 100
    # Three scans of 2000 distinct-ish voxels in the window, 35 B each.
    assert 0 < voxel_map.window_nbytes <= 3 * 2000 * 35
    assert voxel_map.nbytes >= v * 100 + voxel_map.window_nbytes + 8 * v
