"""Geometry config: defaults, YAML mapping round trip and errors that name the key."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from semfuse_cli.errors import ConfigError
from semfuse_cli.geometry import (
    ExtrinsicOverride,
    GeometryConfig,
    ProjectionConfig,
    TrajectoryConfig,
)


def test_defaults_and_round_trip() -> None:
    cfg = GeometryConfig()
    assert cfg.trajectory.interpolation == "auto"
    assert cfg.trajectory.max_extrapolation_ns == 0
    data = {
        "trajectory": {"interpolation": "linear", "max_extrapolation_ns": 5_000_000},
        "tf": {
            "extrinsics": [
                {
                    "parent": "base_link",
                    "child": "cam",
                    "translation": [0.1, 0, 0],
                    "rotation_xyzw": [0, 0, 0, 1],
                }
            ]
        },
        "projection": {"occlusion": True},
    }
    built = GeometryConfig.from_dict(data)
    assert built.trajectory.max_extrapolation_ns == 5_000_000
    assert built.projection.occlusion and built.projection.deskew
    ov = built.tf.extrinsics[0]
    np.testing.assert_allclose(ov.matrix[:3, 3], [0.1, 0, 0])
    assert GeometryConfig.from_dict(built.to_dict()) == built
    assert GeometryConfig.from_dict(None) == GeometryConfig()


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"trajectory": {"interpolation": "cubic"}}, r"geometry\.trajectory\.interpolation"),
        ({"trajectory": {"max_gap_ns": -1}}, r"geometry\.trajectory\.max_gap_ns must be >= 0"),
        ({"trajectory": {"max_gap_ns": 0.5}}, r"max_gap_ns must be an integer"),
        ({"trajectory": {"max_gap": 1}}, r"geometry\.trajectory\.max_gap is not a known"),
        ({"camera": {}}, r"geometry\.camera is not a known section"),
        ({"projection": {"min_depth_m": "near"}}, r"geometry\.projection\.min_depth_m"),
        ({"projection": {"min_depth_m": 5.0, "max_depth_m": 1.0}}, r"max_depth_m \(1\.0\)"),
        ({"projection": {"deskew": "yes"}}, r"geometry\.projection\.deskew must be true"),
        ({"tf": {"extrinsics": [{"parent": "a"}]}}, r"geometry\.tf\.extrinsics"),
        ({"tf": {"extrinsics": ["a->b"]}}, r"entries must be mappings"),
        (
            {"tf": {"extrinsics": [{"parent": "a", "child": "b", "rotation_xyzw": [0, 0, 0, 2]}]}},
            r"rotation_xyzw must be a unit quaternion",
        ),
        (
            {"tf": {"extrinsics": [{"parent": "a", "child": "b", "translation": [0, 0]}]}},
            r"translation must be a list of 3",
        ),
        ({"tf": {"extrinsics": [{"parent": "a", "child": "a"}]}}, r"both 'a'"),
        ([1, 2], r"geometry must be a mapping"),
        ({"trajectory": [1]}, r"geometry\.trajectory must be a mapping"),
    ],
)
def test_errors_name_the_key(data: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        GeometryConfig.from_dict(data)


def test_direct_construction_validates() -> None:
    with pytest.raises(ConfigError, match="occlusion_radius_px"):
        ProjectionConfig(occlusion_radius_px=-1)
    with pytest.raises(ConfigError, match="max_extrapolation_ns"):
        TrajectoryConfig(max_extrapolation_ns=True)
    with pytest.raises(ConfigError, match="non-empty frame id"):
        ExtrinsicOverride("", "b")
