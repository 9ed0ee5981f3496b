"""A run folder is complete or says what it is; what a run drops is loud (issue 15).

Bad inputs checked before the run folder exists create nothing; any error after that
writes run.json with ``status: failed`` and what was finished; a run that drops most of
its scans or labels nothing fails; ``evaluate`` and ``export`` refuse failed and killed
runs and warn about interrupted ones. Every case goes through the CLI in-process (exit
code, the stderr line) and reads run.json back.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pipeline_testdata import SAMPLE, SAMPLE_MAP, rewrite_sample, standin_config, with_stamp

from semfuse_cli.cli import main
from semfuse_cli.export.run_folder import MARKER
from semfuse_cli.logs.records import LogMessage
from semfuse_cli.mapping import SemanticVoxelMap
from semfuse_cli.pipeline.config import load_process_config
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.run import ProcessOptions, process_log
from semfuse_cli.pipeline.scan_stage import ScanStage

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

LIDAR = "/ouster/points"
ODOM_START_NS = 1_623_240_000_000_000_000  # the sample's first odometry stamp
TEN_YEARS_NS = 10 * 365 * 86_400 * 1_000_000_000
SECONDS = 0.95  # of the sample flight, in the logs these tests damage: 10 scans


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The stand-in models, no adaptation (pass 1 then decodes no scan), no videos."""
    folder = tmp_path_factory.mktemp("config")
    return standin_config(folder, models={"adaptation_scans": 0}, output={"videos": False})


def _cli(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    code = done.value.code
    return code if isinstance(code, int) else 0, out, err


def _process(
    capsys: pytest.CaptureFixture[str], log: Path, run: Path, config: Path, *extra: str
) -> tuple[int, str, str]:
    return _cli(capsys, "process", log, "-o", run, "-c", config, "-q", *extra)


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text())
    return data


def _clouds(run: Path) -> int:
    return len(list((run / "clouds").glob("scan_*.ply")))


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("semfuse: error: "), err
    return lines[0]


# ---------------------------------------------------------------- nothing created


def _without_tf(msg: LogMessage) -> Any:
    return None if msg.topic == "/tf_static" else msg.data


def _nan_camera_info(msg: LogMessage) -> Any:
    if msg.topic != "/camera/color/camera_info":
        return msg.data
    k = np.array(msg.data.k, dtype=np.float64)
    k[0] = np.nan
    return dataclasses.replace(msg.data, k=k)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_without_tf, "is not in the TF tree"),
        (_nan_camera_info, r"topic /camera/color/camera_info: K holds non-finite values"),
    ],
    ids=["no-tf", "nan-camera-info"],
)
def test_a_bad_log_fails_before_the_run_folder_exists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path, change: Any, message: str
) -> None:
    log = rewrite_sample(tmp_path / "bad.mcap", change, seconds=SECONDS)
    code, _, err = _process(capsys, log, tmp_path / "run", config)
    assert code == 2
    assert re.search(message, _one_error_line(err))
    assert not (tmp_path / "run").exists()


def test_an_unknown_class_in_the_config_creates_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = standin_config(tmp_path, fusion={"image": {"alpha": {"unicorn": 0.5}}})
    code, _, err = _process(capsys, SAMPLE, tmp_path / "run", config)
    assert code == 2
    assert "fusion.image.alpha.unicorn: no such class" in _one_error_line(err)
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------- loud drops


@pytest.mark.parametrize(
    ("stamp_ns", "shown"),
    [(0, "cloud stamps 0.0 .. 0.0 s"), (ODOM_START_NS + TEN_YEARS_NS, "cloud stamps 1938")],
    ids=["zero", "ten-years-ahead"],
)
def test_scans_without_a_pose_fail_the_run_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path, stamp_ns: int, shown: str
) -> None:
    def restamp(msg: LogMessage) -> Any:
        return with_stamp(msg.data, stamp_ns) if msg.topic == LIDAR else msg.data

    log = rewrite_sample(tmp_path / "stamps.mcap", restamp, seconds=SECONDS)
    run = tmp_path / "run"
    code, _, err = _process(capsys, log, run, config)
    assert code == 2
    line = _one_error_line(err)
    assert "10 of 10 scans were dropped: their sweeps lie outside the odometry (" in line
    assert shown in line and "odometry 1623240000.0 .. 1623240001.0 s)" in line
    assert "check the header stamps" in line and f"run folder {run} keeps what it made" in line
    report = _report(run)
    assert report["status"] == "failed" and report["error"].startswith("10 of 10 scans")
    assert report["dropped"]["scans"] == {"no_pose": 10}
    assert report["completed"]["scans"] == 0 and _clouds(run) == 0


def _all_nan_points(msg: LogMessage) -> Any:
    data = msg.data
    if msg.topic != LIDAR:
        return data
    raw = np.frombuffer(bytes(data.data), np.uint8).copy().reshape(-1, data.point_step)
    nan = np.frombuffer(np.float32(np.nan).tobytes(), np.uint8)
    for f in data.fields:
        if f.name in ("x", "y", "z"):
            raw[:, f.offset : f.offset + 4] = nan
    return dataclasses.replace(data, data=raw.ravel())


def _truncated_clouds(msg: LogMessage) -> Any:
    data = msg.data
    return dataclasses.replace(data, data=data.data[:100]) if msg.topic == LIDAR else data


@pytest.mark.parametrize(
    "case",
    [
        (
            _all_nan_points,
            "no_valid_points",
            "10 of 10 scans were dropped: no valid point in the scan; every return was NaN",
        ),
        (
            _truncated_clouds,
            "undecodable",
            "10 of 10 scans were dropped: their PointCloud2 messages do not decode (first: "
            "/ouster/points: topic /ouster/points at ",
        ),
    ],
    ids=["all-nan", "undecodable"],
)
def test_scans_that_give_no_points_fail_the_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    case: tuple[Any, str, str],
) -> None:
    change, reason, message = case
    log = rewrite_sample(tmp_path / "bad.mcap", change, seconds=SECONDS)
    run = tmp_path / "run"
    code, _, err = _process(capsys, log, run, config)
    assert code == 2
    assert message in _one_error_line(err)
    report = _report(run)
    assert report["status"] == "failed"
    assert report["dropped"]["scans"][reason] >= 9
    assert report["dropped"]["scans_seen"] == 10


def test_undecodable_camera_frames_are_printed_at_the_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path
) -> None:
    def damage(msg: LogMessage) -> Any:
        data = msg.data
        if msg.topic in ("/camera/aligned_depth_to_color/image_raw", "/thermal/image_raw"):
            return dataclasses.replace(data, data=data.data[:10])
        return data

    log = rewrite_sample(tmp_path / "frames.mcap", damage, seconds=SECONDS)
    run = tmp_path / "run"
    code, out, _ = _process(capsys, log, run, config)
    assert code == 0  # the scans are labeled by the LiDAR model all the same
    frames = _report(run)["dropped"]["frames"]
    assert frames["depth"]["undecodable"] > 0 and frames["thermal"]["undecodable"] > 0
    assert "dropped: 1 of 10 scans (outside the odometry: 1)" in out
    for kind in ("depth", "thermal"):
        n = frames[kind]["undecodable"]
        assert f"dropped: {n} {kind} frames (undecodable: {n})" in out
    assert "first undecodable message: /camera/aligned_depth_to_color/image_raw" in out


def test_undecodable_jpeg_frames_are_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path
) -> None:
    def garbage(msg: LogMessage) -> Any:
        if msg.topic != "/camera/color/image_raw/compressed":
            return msg.data
        return dataclasses.replace(msg.data, data=np.frombuffer(b"not a jpeg" * 7, np.uint8))

    log = rewrite_sample(tmp_path / "jpeg.mcap", garbage, seconds=SECONDS)
    code, out, _ = _process(capsys, log, tmp_path / "run", config)
    assert code == 0
    assert "dropped: 10 rgb frames (undecodable: 10)" in out
    assert _report(tmp_path / "run")["counts"]["scans_with_rgb"] == 0


def test_a_run_that_labels_no_point_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    off = dict.fromkeys(
        ("lidar_segmentation", "rgb_segmentation", "rgb_detection", "thermal_detection")
    )
    config = standin_config(tmp_path, models=off, output={"videos": False})
    run = tmp_path / "run"
    code, _, err = _process(capsys, SAMPLE, run, config)
    assert code == 2
    line = _one_error_line(err)
    assert "none of the 143376 points of the 19 scans got a label other than unlabeled" in line
    assert "no model that labels points ran" in line
    report = _report(run)
    assert report["status"] == "failed" and _clouds(run) == 19  # the outputs are kept
    assert report["completed"]["map_complete"] is True


# ---------------------------------------------------------------- errors mid-run


def _fail_third_scan(monkeypatch: pytest.MonkeyPatch, error: Exception) -> None:
    original = Perception.lidar_scores
    calls = []

    def scores(self: Perception, *args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        if len(calls) == 3:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Perception, "lidar_scores", scores)


def test_an_unexpected_error_in_a_stage_thread_is_one_line_and_a_failed_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _fail_third_scan(monkeypatch, ValueError("operands could not be broadcast"))
    run = tmp_path / "run"
    code, _, err = _process(capsys, SAMPLE, run, config)
    assert code == 2
    line = _one_error_line(err)
    assert "unexpected ValueError: operands could not be broadcast. This is a bug" in line
    report = _report(run)
    assert report["status"] == "failed"
    assert report["error"] == "ValueError: operands could not be broadcast"
    assert "Traceback" in report["traceback"][0] and "lidar_scores" in "".join(report["traceback"])
    done = report["completed"]
    # The two scans before the error: stored, written and mapped.
    assert done["scans"] == done["clouds_written"] == done["map_scans"] == _clouds(run) == 2
    assert done["clouds_missing"] == 0 and done["map_complete"] is True
    assert SemanticVoxelMap.load_npz(run / "map" / "semantic_map.npz").num_scans == 2


def test_a_semfuse_error_mid_run_keeps_its_message(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from semfuse_cli.models.errors import ModelError

    _fail_third_scan(monkeypatch, ModelError("the LiDAR model's output has 3 classes"))
    run = tmp_path / "run"
    code, _, err = _process(capsys, SAMPLE, run, config)
    assert code == 2
    assert _one_error_line(err) == "semfuse: error: the LiDAR model's output has 3 classes"
    report = _report(run)
    assert report["status"] == "failed" and "traceback" not in report
    assert report["completed"]["scans"] == 2


def _full_disk(monkeypatch: pytest.MonkeyPatch, clouds_ok: int, also: tuple[str, ...]) -> None:
    """ENOSPC from the rename of every cloud after the first ``clouds_ok`` and of every
    file whose name starts with one of ``also``."""
    replace = os.replace
    clouds = []

    def full(src: Any, dst: Any) -> None:
        name = Path(dst).name
        if name.startswith("scan_"):
            clouds.append(name)
        if (name.startswith("scan_") and len(clouds) > clouds_ok) or name.startswith(also):
            raise OSError(errno.ENOSPC, "No space left on device", str(src))
        replace(src, dst)

    monkeypatch.setattr(os, "replace", full)  # io.atomic renames every file with it


def test_a_full_disk_names_the_first_file_and_counts_the_missing_clouds(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _full_disk(monkeypatch, clouds_ok=5, also=("semantic_map",))
    run = tmp_path / "run"
    code, _, err = _process(capsys, SAMPLE, run, config)
    assert code == 2
    line = _one_error_line(err)
    assert "clouds/scan_000005_" in line and "No space left on device" in line
    report = _report(run)
    assert report["status"] == "failed" and "scan_000005_" in report["error"]
    assert any("semantic_map" in e for e in report["later_errors"])  # not the cause
    done = report["completed"]
    assert done["clouds_written"] == _clouds(run) == 5 == report["outputs"]["clouds"]
    assert done["clouds_missing"] == done["scans"] - 5 >= 1
    assert done["map_written"] is False and done["map_complete"] is False
    assert not list(run.rglob(".*.partial"))


def test_a_disk_too_full_for_run_json_leaves_an_incomplete_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _full_disk(monkeypatch, clouds_ok=3, also=("semantic_map", "run.json"))
    run = tmp_path / "run"
    code, _, err = _process(capsys, SAMPLE, run, config)
    assert code == 2 and "clouds/scan_000003_" in _one_error_line(err)
    assert (run / MARKER).is_file() and not (run / "run.json").exists()
    monkeypatch.undo()
    code, _, err = _cli(capsys, "evaluate", run, "-g", SAMPLE_MAP)
    assert code == 2
    assert "holds an incomplete run: it has the .semfuse-run marker but no run.json" in err


def _small_filesystem(folder: Path) -> bool:
    folder.mkdir()
    if os.name != "posix" or os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    mount = ["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(folder)]
    done = subprocess.run(mount, capture_output=True, check=False)
    return done.returncode == 0


def test_a_real_full_filesystem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path
) -> None:
    disk = tmp_path / "disk"
    if not _small_filesystem(disk):
        pytest.skip("mounting a small tmpfs needs root")
    try:
        run = disk / "run"
        code, _, err = _process(capsys, SAMPLE, run, config)
        assert code == 2
        assert "No space left on device" in err or "MiB free on its file system" in err
        assert "semfuse: error: writing " in _one_error_line(err)
        if (run / "run.json").is_file():
            done = _report(run)["completed"]
            assert _report(run)["status"] == "failed"
            assert done["clouds_written"] == _clouds(run)
            assert done["clouds_missing"] == done["scans"] - _clouds(run)
        assert not list(run.rglob(".*.partial"))
    finally:
        subprocess.run(["umount", str(disk)], check=True)


# ---------------------------------------------------------------- evaluate / export


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("failed")
    off = dict.fromkeys(
        ("lidar_segmentation", "rgb_segmentation", "rgb_detection", "thermal_detection")
    )
    config = standin_config(folder, models=off, output={"videos": False})
    with pytest.raises(SystemExit):
        main(["process", str(SAMPLE), "-o", str(folder / "run"), "-c", str(config), "-q"])
    return folder / "run"


def test_evaluate_and_export_refuse_a_failed_run(
    failed_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for args in (
        ("evaluate", failed_run, "-g", SAMPLE_MAP),
        ("export", "map", failed_run, "-o", tmp_path / "map.ply"),
    ):
        code, _, err = _cli(capsys, *args)
        assert code == 2
        line = _one_error_line(err)
        command = "evaluate" if args[0] == "evaluate" else "export map"
        assert f"{failed_run} holds a failed run, and `semfuse {command}` needs" in line
        assert f"rerun `semfuse process {SAMPLE} -o {failed_run} --overwrite`" in line
        assert "The run's error: none of the 143376 points" in line
    assert not (tmp_path / "map.ply").exists()
    assert not (failed_run / "report.json").exists()


def test_evaluate_and_export_refuse_a_killed_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "killed"
    (run / "map").mkdir(parents=True)
    (run / MARKER).write_text("{}")
    for args in (
        ("evaluate", run, "-g", SAMPLE_MAP),
        ("export", "map", run, "-o", tmp_path / "map.npz", "--format", "npz"),
    ):
        code, _, err = _cli(capsys, *args)
        assert code == 2
        assert "holds an incomplete run" in _one_error_line(err)
        assert "killed (or the disk filled up) before it finished" in err


def test_evaluate_and_export_warn_about_an_interrupted_run_and_go_on(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    config: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    original = ScanStage.label

    def sigterm_at_the_fourth(self: ScanStage, index: int, synced: Any) -> Any:
        if index == 3:
            signal.raise_signal(signal.SIGTERM)
        return original(self, index, synced)

    monkeypatch.setattr(ScanStage, "label", sigterm_at_the_fourth)
    run = tmp_path / "run"
    # One thread: the signal lands in the fourth scan's labeling, exactly.
    summary = process_log(SAMPLE, run, load_process_config(config), ProcessOptions(parallel=False))
    assert summary.interrupted
    report = _report(run)
    assert report["status"] == "interrupted" and report["signal"] == "SIGTERM"
    assert report["completed"]["scans"] == 3 == _clouds(run)
    assert "interrupted (SIGTERM): the outputs hold the scans finished so far" in report["notes"]
    monkeypatch.undo()
    code, out, err = _cli(capsys, "evaluate", run, "-g", SAMPLE_MAP)
    assert code == 0 and "wrote" in out
    warning = f"semfuse: warning: {run} holds an interrupted run (SIGTERM); `semfuse evaluate`"
    assert err.startswith(warning) and "goes on with the 3 scans it finished" in err
    code, out, err = _cli(capsys, "export", "map", run, "-o", tmp_path / "map.ply")
    assert code == 0 and (tmp_path / "map.ply").is_file()
    assert "`semfuse export map` goes on with the 3 scans" in err


# ---------------------------------------------------------------- rerun over a killed run


def test_overwrite_replaces_a_killed_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], config: Path
) -> None:
    run = tmp_path / "run"
    for sub in ("clouds", "map", "videos"):
        (run / sub).mkdir(parents=True)
    (run / MARKER).write_text(json.dumps({"tool": "semfuse", "pid": 1}))
    (run / "config.yaml").write_text("sources: [fused]\n")
    (run / "clouds" / "scan_000000_1.ply").write_text("ply")
    (run / "clouds" / ".scan_000001_2.ply.partial").write_text("half")
    (run / "map" / ".semantic_map.npz.partial").write_text("half")
    code, _, err = _process(capsys, SAMPLE, run, config, "--max-scans", "2")
    assert code == 2
    assert "already holds an incomplete semfuse run; pass --overwrite" in err
    code, _, _ = _process(capsys, SAMPLE, run, config, "--max-scans", "2", "--overwrite")
    assert code == 0
    assert _report(run)["status"] == "complete"
    assert sorted(p.name for p in (run / "clouds").iterdir()) == [
        "scan_000000_1623240000000000000.ply",
        "scan_000001_1623240000100000000.ply",
    ]
    assert not list(run.rglob(".*.partial"))
