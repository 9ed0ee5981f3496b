"""RunFolder: layout, names, overwrite protection."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from semfuse_cli.export import (
    RunFolder,
    RunFolderError,
    RunState,
    open_finished_run,
    read_marker,
    read_run_state,
    write_text_atomic,
)
from semfuse_cli.export.run_folder import MARKER, RESERVE, RESERVE_BYTES


def test_new_folder_gets_the_layout_and_a_marker(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "runs" / "flight")
    root = tmp_path / "runs" / "flight"
    assert run.root == root
    # the reserve keeps room for run.json on a disk the run fills; the run frees it
    assert sorted(p.name for p in root.iterdir()) == [RESERVE, MARKER, "clouds", "map", "videos"]
    assert (root / RESERVE).stat().st_size == RESERVE_BYTES
    assert run.release_reserve() and not (root / RESERVE).exists()
    assert not run.release_reserve()
    assert read_marker(root)["tool"] == "semfuse"
    assert run.cloud_path(123, 1_700_000_000_123_456_789) == (
        root / "clouds" / "scan_000123_1700000000123456789.ply"
    )
    assert run.cloud_path(1_234_567, 5).name == "scan_1234567_5.ply"
    assert run.video_path("fused_mask") == root / "videos" / "fused_mask.mp4"
    assert run.map_path("semantic_map.ply") == root / "map" / "semantic_map.ply"
    assert run.file("report.json") == root / "report.json"
    assert repr(run) == f"RunFolder({str(root)!r})"


def test_existing_empty_folder_is_used(tmp_path: Path) -> None:
    RunFolder(tmp_path)
    assert (tmp_path / MARKER).is_file()


def test_earlier_run_needs_overwrite_which_clears_it(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "out")
    write_text_atomic(run.cloud_path(0, 10), "old cloud")
    write_text_atomic(run.file("report.json"), "{}")
    with pytest.raises(RunFolderError, match="pass --overwrite to replace it, or choose a new"):
        RunFolder(tmp_path / "out")
    assert run.cloud_path(0, 10).exists()
    again = RunFolder(tmp_path / "out", overwrite=True)
    assert sorted(p.name for p in again.root.iterdir()) == [
        RESERVE,
        MARKER,
        "clouds",
        "map",
        "videos",
    ]
    assert list(again.clouds_dir.iterdir()) == []


def test_foreign_folder_is_never_cleared(tmp_path: Path) -> None:
    (tmp_path / "thesis.tex").write_text("precious")
    for overwrite in (False, True):
        with pytest.raises(RunFolderError, match="does not hold a semfuse run"):
            RunFolder(tmp_path, overwrite=overwrite)
    assert (tmp_path / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]


def test_a_file_is_not_a_run_folder(tmp_path: Path) -> None:
    (tmp_path / "out").write_text("")
    with pytest.raises(RunFolderError, match="is a file, not a folder"):
        RunFolder(tmp_path / "out")


def test_open_lists_finished_clouds_and_removes_partials(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "r")
    for index, stamp in [(2, 30), (0, 10), (1, 20)]:
        write_text_atomic(run.cloud_path(index, stamp), "ply")
    (run.clouds_dir / ".scan_000003_40.ply.partial").write_text("half")
    (run.videos_dir / ".fused.mp4.partial").write_text("half")
    opened = RunFolder.open(tmp_path / "r")
    assert [p.name for p in opened.cloud_files()] == [
        "scan_000000_10.ply",
        "scan_000001_20.ply",
        "scan_000002_30.ply",
    ]
    assert opened.remove_partials() == 2
    assert opened.remove_partials() == 0


def test_open_errors(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match=r"does not exist .*-o folder of a `semfuse process`"):
        RunFolder.open(tmp_path / "missing")
    with pytest.raises(RunFolderError, match="is not a semfuse run folder"):
        RunFolder.open(tmp_path)
    with pytest.raises(RunFolderError, match="cannot read the run marker"):
        read_marker(tmp_path)
    (tmp_path / MARKER).write_text("[1]")
    with pytest.raises(RunFolderError, match="is not a JSON object"):
        read_marker(tmp_path)


@pytest.mark.parametrize("name", ["../escape", "a/b", "", ".hidden"])
def test_bad_file_names(tmp_path: Path, name: str) -> None:
    run = RunFolder(tmp_path)
    with pytest.raises(RunFolderError, match="must be a plain file name"):
        run.video_path(name)


def test_bad_scan_index(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match="must be >= 0"):
        RunFolder(tmp_path).cloud_path(-1, 5)


def test_the_run_state_says_what_a_folder_holds(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "r")
    assert read_run_state(run.root) == RunState("incomplete")  # a marker, no run.json
    report = {
        "status": "interrupted",
        "signal": "SIGTERM",
        "counts": {"scans": 4},
        "input": {"files": ["f.mcap"]},
    }
    write_text_atomic(run.file("run.json"), json.dumps(report))
    assert read_run_state(run.root) == RunState("interrupted", None, "SIGTERM", 4, "f.mcap")
    # run.json of an older semfuse: no status
    for old, status in (({"error": "boom"}, "failed"), ({"interrupted": True}, "interrupted")):
        write_text_atomic(run.file("run.json"), json.dumps(old))
        assert read_run_state(run.root).status == status
    write_text_atomic(run.file("run.json"), "{not json")
    with pytest.raises(RunFolderError, match=r"cannot read the run report .*run.json"):
        read_run_state(run.root)


def test_only_finished_runs_open_for_evaluate_and_export(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "r")
    with pytest.raises(RunFolderError, match=r"holds an incomplete run: it has the \.semfuse-run"):
        open_finished_run(run.root, "evaluate")
    write_text_atomic(run.file("run.json"), json.dumps({"status": "failed", "error": "boom"}))
    with pytest.raises(RunFolderError, match=r"holds a failed run.*The run's error: boom$"):
        open_finished_run(run.root, "export map")
    write_text_atomic(run.file("run.json"), json.dumps({"status": "interrupted"}))
    folder, warning = open_finished_run(run.root, "evaluate")
    assert folder.root == run.root
    assert warning is not None and "interrupted run (a signal); `semfuse evaluate`" in warning
    write_text_atomic(run.file("run.json"), json.dumps({"status": "complete"}))
    assert open_finished_run(run.root, "evaluate")[1] is None


def test_overwrite_removes_the_run_report_and_keeps_the_marker(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "r")
    write_text_atomic(run.file("run.json"), "{}")
    (run.clouds_dir / ".scan_000001_2.ply.partial").write_text("half")
    again = RunFolder(run.root, overwrite=True)
    assert sorted(p.name for p in again.root.iterdir()) == [
        RESERVE,
        MARKER,
        "clouds",
        "map",
        "videos",
    ]
    assert read_run_state(again.root).status == "incomplete"  # until the new run.json
