"""`semfuse export` writes nothing into a run folder and replaces a file only with
--overwrite."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.cli import main
from semfuse_cli.export import RunFolder, write_json_atomic
from semfuse_cli.mapping import SemanticVoxelMap


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


@pytest.fixture
def run(tmp_path: Path) -> Path:
    """A run folder with a small lossless map."""
    folder = RunFolder(tmp_path / "run")
    voxel_map = SemanticVoxelMap(15)
    xyz = np.array([[0.1, 0.1, 0.1], [2.0, 0.0, 0.0]], np.float32)
    scores = np.full((2, 15), 1 / 15, np.float32)
    scores[:, 2] = 0.5
    voxel_map.integrate(xyz, scores / scores.sum(axis=1, keepdims=True), 1_000)
    voxel_map.save_npz(folder.map_path("semantic_map.npz"))
    write_json_atomic(folder.file("run.json"), {"status": "complete"})  # a finished run
    return folder.root


@pytest.mark.parametrize(
    ("fmt", "target"),
    [
        ("ply", "map/semantic_map.npz"),  # the run's lossless map
        ("npz", "map/semantic_map.npz"),
        ("ply", "map/new.ply"),
        ("ply", "exported.ply"),
        ("npz", "."),
    ],
)
def test_no_output_inside_a_run_folder(
    run: Path, fmt: str, target: str, capsys: pytest.CaptureFixture[str]
) -> None:
    npz = run / "map" / "semantic_map.npz"
    before = npz.read_bytes()
    listing = sorted(p.relative_to(run) for p in run.rglob("*"))
    out = run / target
    code, _, err = _run(["export", "map", str(run), "--format", fmt, "-o", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("semfuse: error: ") and f"inside the run folder {run}" in err
    code, _, err = _run(
        ["export", "map", str(run), "--format", fmt, "-o", str(out), "--overwrite"], capsys
    )
    assert code == 2 and "inside the run folder" in err
    assert npz.read_bytes() == before
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == listing


@pytest.mark.parametrize("fmt", ["ply", "npz", "npz-plain", "las", "laz"])
def test_an_existing_file_needs_overwrite(
    run: Path, tmp_path: Path, fmt: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / f"mine.{fmt}"
    out.write_bytes(b"the user's file")
    args = ["export", "map", str(run), "--format", fmt, "-o", str(out)]
    code, _, err = _run(args, capsys)
    assert code == 2 and "already exists; pass --overwrite to replace it" in err
    assert out.read_bytes() == b"the user's file"
    code, text, err = _run([*args, "--overwrite"], capsys)
    assert code == 0, err
    assert f"wrote {out}" in text and out.read_bytes() != b"the user's file"
    if fmt == "npz":
        assert out.read_bytes() == (run / "map" / "semantic_map.npz").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine." + fmt, "run"]


def test_a_folder_is_no_output_file(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "maps").mkdir()
    code, _, err = _run(
        ["export", "map", str(run), "-o", str(tmp_path / "maps"), "--overwrite"], capsys
    )
    assert code == 2 and "is a folder; give -o a file name" in err


def test_bad_map_options_name_the_choices(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["export", "map", str(run), "--format", "xyz", "-o", "m.xyz"], capsys)
    assert code == 2 and "--format must be ply or npz or npz-plain or las or laz" in err
    code, _, err = _run(["export", "objects", str(run), "--horizon", "mid", "-o", "o"], capsys)
    assert code == 2 and "--horizon must be long or short, got 'mid'" in err
