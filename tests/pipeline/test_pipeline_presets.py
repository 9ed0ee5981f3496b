"""``--preset``: named settings over the config (``pipeline/presets.py``)."""

from __future__ import annotations

from typing import Any

import pytest

from semfuse_cli.cli import main
from semfuse_cli.errors import ConfigError
from semfuse_cli.pipeline.config import ProcessConfig, apply_settings
from semfuse_cli.pipeline.presets import apply_preset


def _flat(data: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(data, dict):
        return {prefix: data}
    out: dict[str, Any] = {}
    for key, value in data.items():
        out.update(_flat(value, f"{prefix}.{key}" if prefix else key))
    return out


def test_the_paper_preset_changes_exactly_occlusion_and_the_cluster_rule() -> None:
    before = _flat(ProcessConfig().to_dict())
    after = _flat(apply_preset(ProcessConfig(), "paper").to_dict())
    changed = {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    assert changed == {
        "fusion.cloud.occlusion": ("both", "none"),
        "fusion.cloud.cluster_rule": ("nearest", "per_cluster"),
        "fusion.image.cluster_rule": ("nearest", "per_cluster"),
    }


def test_a_preset_applies_over_the_config_and_set_over_the_preset() -> None:
    cfg = apply_settings(ProcessConfig(), ["fusion.cloud.w_img=0.4"])
    cfg = apply_settings(apply_preset(cfg, "paper"), ["fusion.cloud.occlusion=depth"])
    assert cfg.fusion.cloud.w_img == 0.4
    assert cfg.fusion.cloud.occlusion == "depth"
    assert cfg.fusion.cloud.cluster_rule == "per_cluster"
    assert apply_preset(cfg, None) is cfg


def test_an_unknown_preset_names_the_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConfigError, match=r"'papr' is not a preset; choose one of: paper"):
        apply_preset(ProcessConfig(), "papr")
    with pytest.raises(SystemExit) as done:
        main(["process", "--preset", "papr", "--dump-config"])
    assert done.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "semfuse: error: --preset 'papr' is not a preset; choose one of: paper."
    ]


def test_dump_config_shows_the_preset(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["process", "--preset", "paper", "--dump-config"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "occlusion: none" in text
    assert text.count("cluster_rule: per_cluster") == 2


def test_a_bad_cluster_rule_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"fusion\.image\.cluster_rule"):
        apply_settings(ProcessConfig(), ["fusion.image.cluster_rule=literal"])
