"""Every YAML file a user writes is read strictly: a key given twice is an error that names
the file, the key and the line, wherever the file is read."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from semfuse_cli.cli import main
from semfuse_cli.errors import ConfigError
from semfuse_cli.evaluation import EvaluationError, load_annotated_map
from semfuse_cli.io.strict_yaml import DuplicateKeyError, describe_yaml_error, load_yaml
from semfuse_cli.pipeline.config import load_process_config

DUPLICATED = """\
fusion:
  cloud:
    w_img: 0.5
mapping:
  horizon_scans: 5
fusion:
  cloud:
    w_img: 0.9
"""


def test_a_duplicate_key_names_both_lines() -> None:
    with pytest.raises(DuplicateKeyError) as info:
        load_yaml(DUPLICATED)
    assert describe_yaml_error(info.value) == (
        "at line 6, column 1: found duplicate key 'fusion' (first on line 1); a key may "
        "appear once per mapping"
    )


def test_nested_and_flow_mappings_are_checked_too() -> None:
    with pytest.raises(DuplicateKeyError, match="duplicate key 'w_img'"):
        load_yaml("fusion:\n  cloud: {w_img: 0.5, w_img: 0.7}\n")
    with pytest.raises(DuplicateKeyError, match="duplicate key 1 "):
        load_yaml("labels:\n  1: car\n  2: road\n  1: person\n")


def test_merge_keys_may_be_overridden() -> None:
    text = "base: &b {a: 1, b: 2}\nderived:\n  <<: *b\n  b: 3\n"
    assert load_yaml(text) == {"base": {"a": 1, "b": 2}, "derived": {"a": 1, "b": 3}}


def test_yaml_without_duplicates_reads_as_safe_load_does() -> None:
    text = "a: [1, 2.5, null, true]\nb: {c: 'x', d: 2021-06-09}\n"
    assert load_yaml(text) == yaml.safe_load(text)
    with pytest.raises(yaml.YAMLError):
        load_yaml("a: !!python/object/apply:os.system ['true']\n")


def test_process_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "config.yaml"
    path.write_text(DUPLICATED)
    with pytest.raises(ConfigError, match=rf"{path} is not valid YAML at line 6, column 1: "):
        load_process_config(path)
    with pytest.raises(SystemExit) as done:
        main(["process", "--dump-config", "--config", str(path)])
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.count("\n") == 1
    assert "found duplicate key 'fusion' (first on line 1)" in err


def test_annotated_map_sidecar(tmp_path: Path) -> None:
    ply = tmp_path / "map.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 0\nend_header\n")
    (tmp_path / "map.yaml").write_text("voxel_size: 0.25\nlabel_set: fused\nvoxel_size: 0.5\n")
    with pytest.raises(
        EvaluationError, match=r"sidecar .*map\.yaml is not valid YAML at line 3.*'voxel_size'"
    ):
        load_annotated_map(ply)


def test_simulator_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "sim.yaml"
    config.write_text("lidar:\n  columns: 256\nlidar:\n  columns: 512\n")
    with pytest.raises(SystemExit) as done:
        main(["simulate", str(tmp_path / "out.mcap"), "--config", str(config)])
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.count("\n") == 1
    assert f"{config}: the simulator config is not valid YAML at line 3" in err
    assert not (tmp_path / "out.mcap").exists()
