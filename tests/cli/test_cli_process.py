"""`semfuse process --overwrite` clears only a run folder semfuse made, and never one that
holds (or lies in) the input log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from semfuse_cli.cli import main
from semfuse_cli.export import RunFolder, RunFolderError
from semfuse_cli.export.run_folder import MARKER


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _old_run(root: Path) -> Path:
    run = RunFolder(root).root
    (run / "run.json").write_text('{"earlier": true}')
    return run


@pytest.mark.parametrize(
    "layout",
    ["log in the run", "log deep in the run", "link in the run", "split bag in the run"],
)
def test_a_log_inside_the_run_folder_is_never_deleted(
    tmp_path: Path, layout: str, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _old_run(tmp_path / "run")
    elsewhere = tmp_path / "elsewhere.mcap"
    elsewhere.write_bytes(b"\x89MCAP0\r\n a flight")
    logs = {
        "log in the run": [run / "flight.mcap"],
        "log deep in the run": [run / "map" / "flight.mcap"],
        "link in the run": [run / "link.mcap"],
        "split bag in the run": [tmp_path / "a.bag", run / "b.bag"],
    }[layout]
    for log in logs:
        if log.name == "link.mcap":
            log.symlink_to(elsewhere)
        else:
            log.write_bytes(b"#ROSBAG V2.0\n" if log.suffix == ".bag" else b"\x89MCAP0\r\n")
    before = _files(tmp_path)
    args = ["process", *map(str, logs), "-o", str(run), "--overwrite"]
    code, _, err = _run(args, capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("semfuse: error: the input log")
    assert f"lies inside the output folder {run}" in err
    assert _files(tmp_path) == before


def test_an_output_inside_a_bag_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "rosbag2"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    code, _, err = _run(["process", str(bag), "-o", str(bag / "run")], capsys)
    assert code == 2 and "lies inside the input log folder" in err
    code, _, err = _run(["process", str(bag), "-o", str(bag), "--overwrite"], capsys)
    assert code == 2 and "lies inside the output folder" in err
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml"]


@pytest.mark.parametrize("marker", ["", "[1]", '{"tool": "other"}', "dir"])
def test_a_marker_semfuse_did_not_write_is_no_run_folder(tmp_path: Path, marker: str) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "thesis.tex").write_text("mine")
    if marker == "dir":
        (folder / MARKER).mkdir()
    else:
        (folder / MARKER).write_text(marker)
    before = _files(tmp_path)
    with pytest.raises(RunFolderError, match="does not hold a semfuse run"):
        RunFolder(folder, overwrite=True)
    assert _files(tmp_path) == before


def test_is_run_folder_reads_the_marker(tmp_path: Path) -> None:
    from semfuse_cli.export import is_run_folder

    run = RunFolder(tmp_path / "run").root
    assert is_run_folder(run)
    assert json.loads((run / MARKER).read_text())["tool"] == "semfuse"
    (run / MARKER).write_text('{"tool": "someone"}')
    assert not is_run_folder(run) and not is_run_folder(tmp_path)
