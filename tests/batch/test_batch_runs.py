"""`semfuse batch` and `process --workers` end to end on copies of the sample flight, with
the stand-in models: complete run folders equal to `process`'s, the merged map, both
engines byte for byte, and the failures that leave the other flights complete (a damaged
log, a killed worker, a full disk)."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
from batch_testdata import files_of, run_cli, untimed
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.batch import FlightJob, FlightResult, run_batch
from semfuse_cli.batch.agreement import label_agreement
from semfuse_cli.batch.engines import Listener
from semfuse_cli.batch.local import LocalEngine
from semfuse_cli.io.ply import read_ply
from semfuse_cli.pipeline.config import ProcessConfig, load_process_config
from semfuse_cli.pipeline.run import ProcessOptions, process_log

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("batch")
    logs = folder / "logs"
    (logs / "other").mkdir(parents=True)
    shutil.copy(SAMPLE, logs / "flight.mcap")
    shutil.copy(SAMPLE, logs / "other" / "flight.mcap")  # the same name: flight-2
    config = standin_config(folder)
    process_log(SAMPLE, folder / "single", load_process_config(config))
    return {"folder": folder, "logs": logs, "config": config, "single": folder / "single"}


def _batch(
    setup: dict[str, Path], out: Path, capsys: pytest.CaptureFixture[str], *more: str
) -> tuple[int, str, str]:
    logs = [setup["logs"] / "flight.mcap", setup["logs"] / "other" / "flight.mcap"]
    args = ["batch", *map(str, logs), "-o", str(out), "-c", str(setup["config"]), "-q", *more]
    return run_cli([*args, "--workers", "2"], capsys)


def test_batch_writes_a_run_folder_per_flight_and_the_merged_map(
    setup: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = setup["folder"] / "day_local"
    code, stdout, _ = _batch(setup, out, capsys)
    assert code == 0, stdout
    assert "  flight: complete, 19 scans" in stdout and "  flight-2: complete, 19 scans" in stdout
    single = files_of(setup["single"])
    for name in ("flight", "flight-2"):  # the same files as `semfuse process` writes
        assert files_of(out / name) == single
    report = json.loads((out / "batch.json").read_text())
    assert report["status"] == "complete" and report["counts"]["scans"] == 38
    merged = report["map"]
    assert merged["flights"] == ["flight", "flight-2"] and merged["scans"] == 38
    one = read_ply(setup["single"] / "map" / "semantic_map_long.ply")
    both = read_ply(out / "map" / "semantic_map_long.ply")
    assert merged["voxels"] == one["label"].shape[0] == both["label"].shape[0]  # same ground
    assert (both["count"] == 2 * one["count"]).all()  # every voxel seen twice as often
    code, _, err = _batch(setup, out, capsys)
    assert code == 2 and "already holds a semfuse batch; pass --overwrite" in err


def test_both_engines_write_the_same_bytes(
    setup: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ray")
    local, ray = setup["folder"] / "engine_local", setup["folder"] / "engine_ray"
    assert _batch(setup, local, capsys)[0] == 0
    assert _batch(setup, ray, capsys, "--engine", "ray")[0] == 0
    assert files_of(local) == files_of(ray)
    for name in ("batch.json", "flight/run.json", "flight-2/run.json"):
        a = json.loads((local / name).read_text())
        b = json.loads((ray / name).read_text())
        assert untimed(a, local) == untimed(b, ray), name
    assert json.loads((ray / "batch.json").read_text())["engine"] == "ray"


class _KillFirst(Listener):
    """Kills the worker of job 0 at its first stored scan (one worker at a time: the only
    child process)."""

    def __init__(self) -> None:
        self.killed = False

    def scans(self, index: int, done: int, expected: int | None) -> None:
        if index == 0 and not self.killed:
            for child in multiprocessing.active_children():
                assert child.pid is not None
                os.kill(child.pid, signal.SIGKILL)
            self.killed = True


def test_a_killed_worker_and_a_damaged_log_fail_alone(setup: dict[str, Path]) -> None:
    folder = setup["folder"]
    damaged = folder / "logs" / "damaged.mcap"
    damaged.write_bytes(SAMPLE.read_bytes()[:6_000_000])
    logs = [setup["logs"] / "flight.mcap", damaged, setup["logs"] / "other" / "flight.mcap"]
    cfg = load_process_config(setup["config"])
    listener = _KillFirst()
    summary = run_batch(
        logs, folder / "faults", cfg, ProcessOptions(), engine=LocalEngine(1), listener=listener
    )
    killed, bad, good = summary.results
    assert listener.killed
    assert (killed.status, bad.status, good.status) == ("failed", "failed", "complete")
    assert killed.error is not None and "worker process died (killed by SIGKILL)" in killed.error
    assert bad.error is not None and "truncated or damaged" in bad.error
    assert "--skip-corrupt" in bad.error and not (folder / "faults" / "damaged").exists()
    assert good.scans == 19 and files_of(folder / "faults" / "flight-2") == files_of(
        setup["single"]
    )
    report = summary.report
    assert report["status"] == "partial" and report["map"]["flights"] == ["flight-2"]
    assert [f["status"] for f in report["flights"]] == ["failed", "failed", "complete"]


def test_a_full_disk_fails_that_flight_alone(
    setup: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    from faults.disk import Mount, mount_reason

    if (why := mount_reason()) is not None:
        pytest.skip(why)
    out = setup["folder"] / "disk"
    out.mkdir()
    mount = Mount(out, "3m", name="flight-2")  # the second flight's run folder: 3 MiB
    if mount.error is not None:
        pytest.skip(mount.error)
    try:
        code, _, err = _batch(setup, out, capsys)
        assert code == 2 and "1 of 2 flights failed (flight-2)" in err
        report = json.loads((out / "batch.json").read_text())
        first, second = report["flights"]
        assert first["status"] == "complete" and first["scans"] == 19
        assert second["status"] == "failed" and "free on its file system" in (second["error"] or "")
        assert report["map"]["flights"] == ["flight"]
        assert json.loads((out / "flight-2" / "run.json").read_text())["status"] == "failed"
    finally:
        mount.unmount()


def test_process_workers_stitches_windows_that_agree_with_one_process(
    setup: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = setup["folder"] / "windows"
    args = ["process", str(SAMPLE), "-o", str(out), "-c", str(setup["config"]), "-q"]
    code, _, err = run_cli([*args, "--workers", "2"], capsys)
    assert code == 0, err
    single = setup["single"]
    agreement = label_agreement(single, out)
    assert (agreement.clouds, agreement.only_a, agreement.only_b) == (19, 0, 0)
    assert agreement.fraction == 1.0
    assert sorted(p.name for p in (out / "clouds").iterdir()) == sorted(
        p.name for p in (single / "clouds").iterdir()
    )
    report = json.loads((out / "run.json").read_text())
    one = json.loads((single / "run.json").read_text())
    assert report["status"] == "complete" and report["counts"]["scans"] == 19
    # Each message, frame and drop is counted by the one window that keeps it.
    assert report["counts"] == one["counts"] and report["dropped"] == one["dropped"]
    for name, camera in one["cameras"].items():
        for path in ("cloud", "image_path"):
            assert report["cameras"][name].get(path) == camera.get(path), (name, path)
    assert [w["keep_s"] for w in report["windows"]] == [[None, 0.995], [0.995, None]]
    # Both windows adapt the LiDAR normalization on the flight's scans, as one process.
    assert [w["lidar_adaptation"] for w in report["windows"]] == [one["lidar_adaptation"]] * 2
    assert report["completed"]["map_complete"]
    frames = json.loads((out / "image_frames.json").read_text())["videos"]
    expected = json.loads((single / "image_frames.json").read_text())["videos"]
    assert frames == expected  # every video frame once, in order
    written = len(expected["fused_mask"]["stamps_ns"])
    assert report["cameras"]["camera"]["image_path"]["frames"] == written
    for name in ("trajectory_tum.txt", "trajectory_kitti.txt", "trajectory_times.txt"):
        assert (out / name).read_bytes() == (single / name).read_bytes()
    a = read_ply(single / "map" / "semantic_map_long.ply")
    b = read_ply(out / "map" / "semantic_map_long.ply")
    assert (a["label"] == b["label"]).all() and (a["count"] == b["count"]).all()
    first = next(k for k in a if k.startswith("score_"))  # the first class's probability
    rounding = np.abs(a[first].astype(np.float64) - b[first].astype(np.float64))
    assert rounding.max() < 1e-5  # the merge's float rounding
    import av

    for video in ("fused_mask", "rgb_detections"):
        with av.open(str(out / "videos" / f"{video}.mp4")) as container:
            assert sum(1 for _ in container.decode(video=0)) == len(expected[video]["stamps_ns"])
    assert not list(out.parent.glob(".windows.windows-*"))  # the windows' folders are gone


def test_process_workers_refuses_what_it_cannot_stitch(
    setup: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["process", str(SAMPLE), "-o", str(setup["folder"] / "no"), "--workers", "2"]
    code, _, err = run_cli([*args, "--mcap"], capsys)
    assert code == 2 and "--mcap (output.mcap) does not combine with --workers" in err
    code, _, err = run_cli([*args, "--max-scans", "3"], capsys)
    assert code == 2 and "--max-scans does not combine with --workers; use --end" in err
    assert multiprocessing.active_children() == []  # the workers started early are stopped
    code, _, err = run_cli([*args[:-1], "0"], capsys)
    assert code == 2 and "--workers must be >= 1, got 0" in err
    assert not (setup["folder"] / "no").exists()
    taken = setup["folder"] / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    args = ["process", str(SAMPLE), "-o", str(taken), "--workers", "2", "--overwrite"]
    code, _, err = run_cli(args, capsys)
    assert code == 2 and "is not empty and does not hold a semfuse run" in err
    assert sorted(p.name for p in setup["folder"].glob(".taken.windows-*")) == []
    assert [p.name for p in taken.iterdir()] == ["notes.txt"]


def test_workers_started_before_the_jobs_take_them_and_the_rest_stop(tmp_path: Path) -> None:
    from semfuse_cli.batch.prestart import started_workers

    job = FlightJob.make(
        0,
        "gone",
        logs=(tmp_path / "gone.mcap",),
        out_dir=tmp_path / "out",
        config=ProcessConfig(),
        options=ProcessOptions(),
    )
    with started_workers(2) as ready:
        first, second = ready
        engine = LocalEngine(2, ready)
        (result,) = engine.run([job], Listener())
        assert ready == [second] and not first.process.is_alive()
        assert first.process.exitcode == 0  # it ran the job: its error is the job's status
        assert result.status == "failed" and "no such file or folder" in (result.error or "")
        assert second.process.is_alive()  # still waiting for a job
    assert not second.process.is_alive()
    assert not (tmp_path / "out").exists()


def test_results_say_how_a_flight_ended() -> None:
    result = FlightResult(0, "a", [], "")
    assert result.status == "failed" and result.to_dict()["status"] == "failed"


def test_keep_s_stores_only_the_scans_and_frames_of_its_window(setup: dict[str, Path]) -> None:
    cfg = load_process_config(setup["config"])
    options = ProcessOptions(start_s=0.2, end_s=1.6, keep_s=(0.5, 1.2))
    summary = process_log(SAMPLE, setup["folder"] / "kept", cfg, options)
    start = summary.report["input"]["start_ns"]
    stamps = [int(p.stem.rsplit("_", 1)[1]) - start for p in summary.run.cloud_files()]
    assert stamps == [i * 100_000_000 for i in range(5, 12)]  # 0.5 s to 1.1 s, 10 Hz
    frames = json.loads((summary.run.root / "image_frames.json").read_text())
    # The RGB frame's stamp decides; a thermal frame is the one matched to it (50 ms).
    slack = {"thermal_detections": 0.05, "thermal": 0.05}
    for name, video in frames["videos"].items():
        seconds = [(t - start) / 1e9 for t in video["stamps_ns"]]
        extra = slack.get(name, 0.0)
        assert seconds and min(seconds) >= 0.5 - extra and max(seconds) < 1.2 + extra
    for camera, detections in frames["detections"].items():
        extra = slack.get(camera, 0.0)
        assert all(0.5 - extra <= (d["stamp_ns"] - start) / 1e9 < 1.2 + extra for d in detections)
    counts = summary.report["counts"]
    # The warm-up frames are fused, not written and not counted.
    assert counts["scans"] == 7 and counts["image_frames_processed"] == 7
    assert len(frames["videos"]["fused_mask"]["stamps_ns"]) == 7
