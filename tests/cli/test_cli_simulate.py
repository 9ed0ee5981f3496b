"""``semfuse simulate`` writes a log that ``semfuse info`` reads with every sensor."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from semfuse_cli.cli import main


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def test_simulate_then_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "short.mcap"
    code, text, err = _run(
        ["simulate", str(out), "--duration", "0.35", "--columns", "512", "--seed", "3"], capsys
    )
    assert code == 0, err
    assert f"wrote {out}" in text and (tmp_path / "short.ply").is_file()
    code, text, err = _run(["info", str(out), "--json"], capsys)
    assert code == 0, err
    topics = {t["topic"]: t for t in json.loads(text)["topics"]}
    assert topics["/ouster/points"]["count"] == 4 and topics["/ouster/points"]["roles"] == ["lidar"]
    assert topics["/odom"]["rate_hz"] == pytest.approx(100.0)
    assert topics["/camera/color/image_raw/compressed"]["rate_hz"] == pytest.approx(30.0)
    assert topics["/thermal/image_raw"]["roles"] == ["thermal"]
    assert topics["/ground_truth/odom"]["roles"] == []


def test_simulate_name_must_fit_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["simulate", str(tmp_path / "x.mcap"), "--format", "bag"], capsys)
    assert code == 2 and "format 'bag' writes a .bag file" in err
