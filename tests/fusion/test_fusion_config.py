"""Fusion configuration: defaults, YAML round trip, errors that name the key."""

from __future__ import annotations

import math

import pytest
import yaml

from semfuse_cli.errors import ConfigError
from semfuse_cli.fusion import (
    CloudFusionConfig,
    FusionConfig,
    FusionConfigError,
    ImageFusionConfig,
)


def test_defaults_and_round_trip() -> None:
    cfg = FusionConfig()
    assert cfg.cloud.w_img == 0.7 and cfg.cloud.quantile == 0.25 and cfg.cloud.use_clustering
    assert cfg.cloud.zbuffer and cfg.cloud.depth_check
    assert CloudFusionConfig(occlusion="none").zbuffer is False
    assert cfg.image.temporal_smoothing and dict(cfg.image.alpha) == {}
    text = yaml.safe_dump(FusionConfig.from_dict({"image": {"alpha": {"person": 0.9}}}).to_dict())
    again = FusionConfig.from_dict(yaml.safe_load(text))
    assert again.image.alpha["person"] == 0.9 and again.cloud == cfg.cloud
    assert FusionConfig.from_dict(None) == cfg
    assert math.isinf(FusionConfig.from_dict({"cloud": {}}).cloud.max_depth_m)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"cloud": {"w_img": 1.5}}, r"fusion\.cloud\.w_img must lie in \[0, 1\]"),
        ({"cloud": {"w_img": "high"}}, r"fusion\.cloud\.w_img must be a number"),
        ({"cloud": {"quantile": 0.0}}, r"fusion\.cloud\.quantile must lie in \(0, 1\]"),
        ({"cloud": {"occlusion": "zbuf"}}, r"fusion\.cloud\.occlusion must be one of none"),
        ({"cloud": {"use_clustering": "yes"}}, r"fusion\.cloud\.use_clustering must be true"),
        ({"cloud": {"cluster_min_points": 0}}, r"fusion\.cloud\.cluster_min_points must be >= 1"),
        ({"cloud": {"detection_label_smoothing": 1.0}}, r"must be below 1"),
        ({"cloud": {"min_depth_m": 5.0, "max_depth_m": 2.0}}, r"max_depth_m \(2\.0\) must be"),
        ({"cloud": {"wimg": 0.5}}, r"fusion\.cloud\.wimg is not a known setting"),
        ({"image": {"alpha": {"person": 0.0}}}, r"fusion\.image\.alpha\.person must lie in \(0"),
        ({"image": {"alpha": [0.5]}}, r"fusion\.image\.alpha must map class names"),
        ({"image": {"max_gap_ns": 0}}, r"fusion\.image\.max_gap_ns must be >= 1"),
        ({"image": {"cluster_samples": 4}}, r"fusion\.image\.cluster_samples must be >= 16"),
        ({"map": {}}, r"fusion\.map is not a known section"),
        ({"cloud": 3}, r"fusion\.cloud must be a mapping"),
    ],
)
def test_errors_name_the_key(data: dict[str, object], message: str) -> None:
    with pytest.raises(FusionConfigError, match=message) as info:
        FusionConfig.from_dict(data)
    assert isinstance(info.value, ConfigError)


def test_section_must_be_a_mapping() -> None:
    with pytest.raises(FusionConfigError, match="fusion must be a mapping"):
        FusionConfig.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(FusionConfigError, match=r"fusion\.image\.alpha keys must be class"):
        ImageFusionConfig(alpha={1: 0.5})  # type: ignore[dict-item]
