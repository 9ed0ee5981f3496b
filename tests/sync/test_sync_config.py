"""Sync config: defaults, YAML mapping round trip and errors that name the key."""

from __future__ import annotations

from typing import Any

import pytest

from semfuse_cli.errors import ConfigError
from semfuse_cli.sync import StreamConfig, SyncConfig

MS = 1_000_000


def test_defaults_and_partial_sections_keep_stream_defaults() -> None:
    cfg = SyncConfig()
    assert cfg.depth.tolerance_ns == 20 * MS and cfg.rgb.tolerance_ns == 50 * MS
    built = SyncConfig.from_dict({"depth": {"offset_ns": 2 * MS}, "lidar": {"offset_ns": -5}})
    assert built.depth.tolerance_ns == 20 * MS and built.depth.offset_ns == 2 * MS
    assert built.lidar.offset_ns == -5
    assert SyncConfig.from_dict(built.to_dict()) == built
    assert SyncConfig.from_dict(None) == cfg


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"thermal": {"tolerance_ns": -1}}, r"sync\.thermal\.tolerance_ns must be >= 0"),
        ({"rgb": {"missing": "drop"}}, r"sync\.rgb\.missing must be one of keep, skip, error"),
        ({"rgb": {"tolerance": 1}}, r"sync\.rgb\.tolerance is not a known setting"),
        ({"lidar": {"image_missing": "x"}}, r"sync\.lidar\.image_missing"),
        ({"on_missing_pose": "keep"}, r"sync\.on_missing_pose must be one of skip, error"),
        ({"reorder_window_ns": 0.5}, r"sync\.reorder_window_ns must be an integer"),
        ({"histogram_bins": 0}, r"sync\.histogram_bins must be >= 1"),
        ({"imu": {}}, r"sync\.imu is not a known setting"),
        ({"rgb": 5}, r"sync\.rgb must be a mapping"),
        ("fast", r"sync must be a mapping"),
    ],
)
def test_errors_name_the_key(data: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        SyncConfig.from_dict(data)


def test_direct_construction_validates() -> None:
    with pytest.raises(ConfigError, match="offset_ns must be an integer"):
        StreamConfig(offset_ns=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"sync\.rgb must be a mapping of StreamConfig"):
        SyncConfig(rgb={"tolerance_ns": 1})  # type: ignore[arg-type]
