"""`semfuse process --skip-corrupt` processes what precedes the damage of a damaged log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.cli import main


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def _damage(path: Path, how: str) -> Path:
    data = bytearray(SAMPLE.read_bytes())
    cut = len(data) * 15 // 100
    if how == "truncated":
        del data[cut:]
    else:
        data[cut // 2 : cut // 2 + 4096] = bytes(4096)  # inside an early chunk
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("how", ["truncated", "zeroed"])
def test_skip_corrupt_processes_what_precedes_the_damage(
    tmp_path: Path, how: str, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _damage(tmp_path / "damaged.mcap", how)
    cfg = standin_config(tmp_path, output={"videos": False})
    args = ["process", str(log), "-o", str(tmp_path / "run"), "-c", str(cfg), "-q"]
    code, _, err = _run(args, capsys)
    assert code == 2 and err.count("\n") == 1 and "rerun with --skip-corrupt" in err
    assert not (tmp_path / "run").exists()
    code, out, err = _run([*args, "--skip-corrupt"], capsys)
    assert code == 0, err
    assert "damaged log: read up to the damage" in out
    report = json.loads((tmp_path / "run" / "run.json").read_text())
    assert report["counts"]["scans"] >= 1 and report["error"] is None
    assert any(n.startswith("damaged log: read up to the damage") for n in report["notes"])
    clouds = sorted((tmp_path / "run" / "clouds").glob("scan_*.ply"))
    assert len(clouds) == report["counts"]["scans"]
