"""``semfuse models list`` and ``check`` on a tiny segmenter built in the test."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph, write_manifest

from semfuse_cli.cli import main


def _segmenter(folder: Path) -> Path:
    conv1x1_graph(folder / "seg.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 16)
    return write_manifest(
        folder / "seg.manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 16, height: 8}
        label_map: {0: road, 1: building, 2: person}
        """,
    )


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def test_models_list_and_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _segmenter(tmp_path)
    code, out, err = _run(["models", "list", "--model", str(tmp_path)], capsys)
    assert code == 0, err
    (row,) = [line for line in out.splitlines() if "configured" in line]
    assert row.split()[1:5] == ["configured", "image_segmentation", "16x8", "rgb"]
    code, out, err = _run(["models", "check", str(tmp_path / "seg.onnx"), "--runs", "2"], capsys)
    assert code == 0, err
    assert "model: seg (image_segmentation)" in out
    assert "result: scores [8, 16, 15] float32" in out
    assert "inputs:\n  input: [1, 3, 8, 16]" in out


def test_models_check_missing_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    conv1x1_graph(
        tmp_path / "bare.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 16
    )
    code, _, err = _run(["models", "check", str(tmp_path / "bare.onnx")], capsys)
    assert code == 2
    assert err.startswith("semfuse: error:") and "has no manifest beside it" in err
    assert len(err.strip().splitlines()) == 1
