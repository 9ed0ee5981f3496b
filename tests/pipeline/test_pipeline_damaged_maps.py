"""`export` and `evaluate` on a finished run whose map was damaged afterwards, or with
ground truth that cannot score it: one error line and exit 2, nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from fault_logs import rewrite_log
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.cli import main
from semfuse_cli.io import ply as ply_io
from semfuse_cli.io import read_ply, write_ply


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("damaged_maps")
    log = rewrite_log(SAMPLE, folder / "flight.mcap", {}, seconds=0.5)
    config = standin_config(folder)
    with pytest.raises(SystemExit) as done:
        main(
            [
                "process",
                str(log),
                "-o",
                str(folder / "run"),
                "--config",
                str(config),
                "--max-scans",
                "2",
            ]
        )
    assert done.value.code == 0
    return folder / "run"


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    code = done.value.code if isinstance(done.value.code, int) else 1
    return code, capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncated", "foreign"])
@pytest.mark.parametrize("fmt", ["npz", "ply"])
def test_export_refuses_a_damaged_map(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: str, fmt: str
) -> None:
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    npz = run / "map" / "semantic_map.npz"
    if damage == "truncated":
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    else:
        with npz.open("wb") as fh:
            np.savez(fh, points=np.zeros((3, 3)))
    out = tmp_path / f"exported.{fmt}"
    code, err = _cli(["export", "map", str(run), "--format", fmt, "-o", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith(f"semfuse: error: {npz}")
    assert not out.exists()


def _ground_truth(path: Path, labels: np.ndarray) -> Path:
    xyz = np.zeros((labels.size, 3), np.float32)
    xyz[:, 0] = np.arange(labels.size, dtype=np.float32) + 0.5
    rec = np.zeros(labels.size, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])
    rec["x"], rec["label"] = xyz[:, 0], labels
    element = ply_io.PlyElement("vertex", labels.size, ply_io.ply_properties(rec.dtype))
    write_ply(path, element, [rec])
    path.with_suffix(".yaml").write_text("voxel_size: 1.0\nlabel_set: fused\n")
    assert read_ply(path)["label"].size == labels.size
    return path


@pytest.mark.parametrize(
    ("labels", "message"),
    [
        (np.array([200, 201, 255], np.uint8), "none of its 3 voxels has a label of the taxonomy"),
        (np.zeros(0, np.uint8), "holds no voxels"),
    ],
)
def test_evaluate_refuses_ground_truth_that_scores_nothing(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], labels: np.ndarray,
    message: str,
) -> None:  # fmt: skip
    gt = _ground_truth(tmp_path / "gt.ply", labels)
    code, err = _cli(["evaluate", str(finished), "--ground-truth", str(gt)], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err
    assert not (finished / "report.md").exists()
