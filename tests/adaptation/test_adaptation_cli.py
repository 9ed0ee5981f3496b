"""``semfuse adapt`` end to end on tiny hand-made runs, and each error path (one
``semfuse: error:`` line, exit 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from adapt_testdata import T0, tiny_manifest, write_log, write_run, write_truth

from semfuse_cli.cli import main
from semfuse_cli.models import load_lidar_segmentation_model

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

__all__ = ["tiny_manifest"]  # the fixture
SCANS = 4


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def _error(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    code, _, err = _run([*args, "-q"], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("semfuse: error: ")
    return lines[0]


@pytest.fixture
def runs(tmp_path: Path) -> dict[str, Path]:
    """Two training runs and a validation run (with an annotated map beside its log)."""
    out = {}
    for name in ("f1", "f2", "f3"):
        log = write_log(tmp_path / f"{name}.mcap", SCANS)
        out[name] = write_run(tmp_path / "runs" / name, log, SCANS)
    write_truth(tmp_path / "f3.ply", SCANS)
    return out


def test_adapt_writes_a_model_process_can_load(
    runs: dict[str, Path], tiny_manifest: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write_truth(tmp_path / "f1.ply", SCANS)  # beside f1's log: its pseudo-labels are checked
    out = tmp_path / "model"
    args = ["adapt", str(runs["f1"]), str(runs["f2"]), "-o", str(out), "--base"]
    args += [str(tiny_manifest), "--epochs", "2", "--val", str(runs["f3"]), "-q"]
    code, stdout, err = _run(args, capsys)
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        ".semfuse-adapt", "model.onnx", "manifest.yaml", "MODEL_CARD.md", "adapt.json"
    }  # fmt: skip
    assert "use it: models.lidar_segmentation:" in stdout
    model = load_lidar_segmentation_model(out / "manifest.yaml")
    assert model.spec.adapt_normalization and (model.spec.height, model.spec.width) == (16, 64)
    assert model.reliability is not None
    report = json.loads((out / "adapt.json").read_text())
    # in the camera's view (columns 24-39) the fused labels are the truth, so the
    # pseudo-labels there are right (boundary voxels of the map may hold another class)
    pl = report["pseudo_labels"]
    assert pl["with_truth"] is True
    for name in ("road", "building", "person"):
        row = pl["classes"][name]
        assert row["total"] > 0
        in_view = [row["precision"][k] for k in ("agreed", "image_only")]
        assert any(v is not None for v in in_view), name
        assert all(v is None or v > 0.9 for v in in_view), (name, in_view)
    assert [r["scans_used"] for r in report["runs"]] == [SCANS, SCANS]
    assert report["training"]["images"] == 2 * SCANS  # 16 x 64 scans: one phase each
    assert len(report["training"]["curve"]) == 2
    assert report["validation"]["reference"].startswith("annotated map")
    assert set(report["validation"]["sources"]) == {"base", "adapted", "adapted+prior"}
    # the map scores; the prior is the precision against the val run's pseudo-labels
    assert (
        report["reliability_source"] == f"the --val run {runs['f3']}, against its own pseudo-labels"
    )
    # the training runs' range statistics are the manifest's (both runs are alike)
    assert report["normalization"]["mean"][0] == pytest.approx(
        report["runs"][0]["statistics"]["mean"][0], rel=1e-4
    )
    card = (out / "MODEL_CARD.md").read_text()
    assert "## Pseudo-labels" in card and "## Before / after" in card
    assert "| person | " in card and "semfuse adapt" in card
    # an existing output needs --overwrite
    assert "already holds a semfuse adapt output" in _error(args, capsys)


def test_without_torch_adapt_says_how_to_install_it(
    runs: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch raises ImportError
    line = _error(["adapt", str(runs["f1"]), "-o", str(tmp_path / "m")], capsys)
    assert "pip install 'semfuse[train]'" in line
    assert not (tmp_path / "m").exists()


def test_a_run_without_camera_points_is_refused(
    tmp_path: Path, tiny_manifest: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = write_log(tmp_path / "lidar_only.mcap", SCANS)
    run = write_run(tmp_path / "run", log, SCANS, with_fov=False)
    line = _error(
        ["adapt", str(run), "-o", str(tmp_path / "m"), "--base", str(tiny_manifest)], capsys
    )
    assert "has no point a camera saw" in line and "points_in_camera_fov is 0" in line
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize(("beams", "columns"), [(8, 64), (16, 32)])
def test_runs_of_different_lidars_are_refused(
    tmp_path: Path,
    tiny_manifest: Path,
    beams: int,
    columns: int,
    capsys: pytest.CaptureFixture[str],
) -> None:
    a = write_run(tmp_path / "a", write_log(tmp_path / "a.mcap", SCANS), SCANS)
    log_b = write_log(tmp_path / "b.mcap", SCANS, beams=beams, columns=columns)
    b = write_run(tmp_path / "b", log_b, SCANS, beams=beams, columns=columns)
    line = _error(
        ["adapt", str(a), str(b), "-o", str(tmp_path / "m"), "--base", str(tiny_manifest)], capsys
    )
    assert "differ in beams or columns" in line
    assert "16 beams x 64 columns" in line and f"{beams} beams x {columns} columns" in line


@pytest.mark.parametrize(
    ("status", "message"),
    [("incomplete", "holds an incomplete run"), ("failed", "holds a failed run")],
)
def test_an_unfinished_run_is_refused(
    tmp_path: Path, status: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    run = write_run(tmp_path / "run", write_log(tmp_path / "f.mcap", SCANS), SCANS, status=status)
    line = _error(["adapt", str(run), "-o", str(tmp_path / "m")], capsys)
    assert message in line and "semfuse adapt" in line


def test_clouds_that_do_not_match_their_scans_are_refused(
    runs: dict[str, Path], tmp_path: Path, tiny_manifest: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = write_log(tmp_path / "other.mcap", SCANS, beams=8)  # same stamps, other scans
    report = json.loads((runs["f1"] / "run.json").read_text())
    report["input"]["files"] = [str(other)]
    (runs["f1"] / "run.json").write_text(json.dumps(report))
    line = _error(
        ["adapt", str(runs["f1"]), "-o", str(tmp_path / "m"), "--base", str(tiny_manifest)], capsys
    )
    assert "the cloud does not hold that scan's valid returns" in line


def test_a_log_without_the_clouds_stamps_is_refused(
    runs: dict[str, Path], tmp_path: Path, tiny_manifest: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for cloud in (runs["f1"] / "clouds").glob("*.ply"):
        cloud.rename(cloud.with_name(cloud.name.replace(str(T0), str(T0 + 7))))
    line = _error(
        ["adapt", str(runs["f1"]), "-o", str(tmp_path / "m"), "--base", str(tiny_manifest)], capsys
    )
    assert "have no scan with their stamp" in line


def test_the_output_must_not_be_a_run_folder_or_a_foreign_folder(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inside = runs["f2"] / "model"
    line = _error(["adapt", str(runs["f1"]), "-o", str(inside)], capsys)
    assert "lies inside the run folder" in line and not inside.exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    line = _error(["adapt", str(runs["f1"]), "-o", str(foreign), "--overwrite"], capsys)
    assert "holds no semfuse adapt output" in line
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_the_validation_run_must_not_be_trained_on(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _error(
        ["adapt", str(runs["f1"]), "-o", str(tmp_path / "m"), "--val", str(runs["f1"])], capsys
    )
    assert "is also a training run" in line


@pytest.mark.parametrize(
    "case",
    [
        ("--min-confidence", "1.5", "--min-confidence must be between 0 and 1"),
        ("--epochs", "0", "--epochs must be >= 1"),
    ],
)
def test_bad_option_values_are_refused(
    runs: dict[str, Path],
    tmp_path: Path,
    case: tuple[str, str, str],
    capsys: pytest.CaptureFixture[str],
) -> None:
    option, value, message = case
    line = _error(["adapt", str(runs["f1"]), "-o", str(tmp_path / "m"), option, value], capsys)
    assert message in line


def test_a_base_of_another_kind_is_refused(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from models_testdata import conv1x1_graph, write_manifest

    onnx = conv1x1_graph(
        tmp_path / "b" / "model.onnx", np.ones((3, 5), np.float32), np.zeros(3, np.float32), 16, 64
    )
    manifest = write_manifest(
        onnx.parent / "manifest.yaml",
        """\
        role: lidar_segmentation
        input: {width: 64, height: 16}
        label_map: {0: road, 1: building, 2: person}
        """,
    )
    line = _error(
        ["adapt", str(runs["f1"]), "-o", str(tmp_path / "m"), "--base", str(manifest)], capsys
    )
    assert "is not a model semfuse adapt can fine-tune" in line and "not the fused classes" in line


def test_overwrite_replaces_only_the_outputs_files(tmp_path: Path) -> None:
    from semfuse_cli.adaptation.output import MARKER, check_output_dir, start_output_dir

    out = tmp_path / "model"
    check_output_dir(out, overwrite=False)  # a new folder is fine
    start_output_dir(out)
    (out / "model.onnx").write_bytes(b"old")
    (out / "notes.md").write_text("mine")
    check_output_dir(out, overwrite=True)
    start_output_dir(out)
    assert not (out / "model.onnx").exists()  # the earlier output's files are gone
    assert (out / "notes.md").read_text() == "mine"  # anything else stays
    assert json.loads((out / MARKER).read_text())["tool"] == "semfuse adapt"
