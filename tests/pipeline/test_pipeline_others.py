"""Logs recorded by others (issue 17): each processes with `semfuse process LOG` alone, or
with the one flag semfuse's own message names, and gives correct output."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from others_logs import write_ouster_img_node_mcap

from semfuse_cli.cli import main


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    code = done.value.code
    return int(code) if isinstance(code, int) else 1, out.out, out.err


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text(encoding="utf-8"))
    return data


def test_ouster_img_node_mcap_runs_lidar_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = write_ouster_img_node_mcap(tmp_path / "os1_64.mcap")
    code, out, err = _cli(["info", str(log)], capsys)
    assert code == 0, err
    assert "/img_node/range_image: a LiDAR image" in out
    assert "lidar_image" in out  # the role column
    run = tmp_path / "run"
    code, out, err = _cli(["process", str(log), "-o", str(run), "-q", "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    assert report["topics"]["lidar"] == "/os_cloud_node/points"
    assert report["topics"]["rgb"] is None and report["topics"]["thermal"] is None
    assert report["counts"]["scans"] == 3
    assert report["counts"]["valid_points"] > 3 * 20_000
    frozen = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
    assert frozen["topics"]["lidar"] == "/os_cloud_node/points"
    assert frozen["topics"]["rgb"] == "none" and frozen["topics"]["odometry"] == "none"
