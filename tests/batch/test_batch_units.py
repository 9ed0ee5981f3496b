"""`semfuse batch` and `process --workers` without running the pipeline: run folder names,
time windows, the batch folder's rules, engines, the merged map, joined videos, the
stitched report, the label agreement and batch.json (with a stand-in engine)."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from batch_testdata import run_cli

from semfuse_cli.batch import (
    BatchError,
    EngineUnavailableError,
    FlightJob,
    FlightResult,
    make_engine,
    run_batch,
)
from semfuse_cli.batch.agreement import label_agreement
from semfuse_cli.batch.engines import Listener
from semfuse_cli.batch.folder import BATCH_MARKER, BatchFolder, run_names
from semfuse_cli.batch.merged_map import merge_map_folders
from semfuse_cli.batch.report_merge import combine_reports
from semfuse_cli.batch.windows import Window, plan_windows
from semfuse_cli.export import RunFolder, VideoWriter, write_labeled_cloud
from semfuse_cli.export.errors import VideoError
from semfuse_cli.export.video_concat import concat_videos
from semfuse_cli.mapping import SemanticVoxelMap, merge_maps, write_map_ply
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import ProcessOptions


# ------------------------------------------------------------------------------ names
def test_run_folders_are_named_after_the_logs_and_collisions_get_a_suffix() -> None:
    logs = [
        Path("a/flight.mcap"),
        Path("b/flight.mcap"),
        Path("c/map.mcap"),
        Path("d/Flight.bag"),
        Path("e/day_2/"),
        Path("f/flight-2.mcap"),
    ]
    assert run_names(logs) == ["flight", "flight-2", "map-2", "Flight-3", "day_2", "flight-2-2"]


# ---------------------------------------------------------------------------- windows
def test_windows_split_the_flight_evenly_and_read_a_warm_up_before_each() -> None:
    w = plan_windows(60.0, 2, warm_up_s=2.0, tail_s=1.0)
    assert w == [
        Window(0, (None, 31.0), (None, 30.0)),
        Window(1, (28.0, None), (30.0, None)),
    ]
    w = plan_windows(60.0, 3, start_s=10.0, end_s=40.0, warm_up_s=15.0, tail_s=1.0)
    assert [x.keep_s for x in w] == [(None, 20.0), (20.0, 30.0), (30.0, None)]
    assert [x.read_s for x in w] == [(10.0, 21.0), (5.0, 31.0), (15.0, 40.0)]
    with pytest.raises(BatchError, match="is empty"):
        plan_windows(5.0, 2, start_s=6.0)


# ------------------------------------------------------------------------------ folder
def _folder(out: Path, overwrite: bool = False) -> BatchFolder:
    return BatchFolder(out, names=["a"], overwrite=overwrite, inputs=[])


def test_the_batch_folder_replaces_only_a_batch_semfuse_made(tmp_path: Path) -> None:
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(BatchError, match="holds no semfuse batch"):
        _folder(foreign, overwrite=True)
    assert (foreign / "notes.txt").read_text() == "mine"
    empty_dirs = tmp_path / "prepared"
    (empty_dirs / "a").mkdir(parents=True)  # e.g. a mount point: no output to lose
    assert (_folder(empty_dirs).root / BATCH_MARKER).is_file()
    out = tmp_path / "day"
    _folder(out)
    RunFolder(out / "a")
    RunFolder(out / "old")  # a flight of the earlier batch only
    (out / "map").mkdir()
    (out / "batch.json").write_text("{}")
    with pytest.raises(BatchError, match="already holds a semfuse batch; pass --overwrite"):
        _folder(out)
    _folder(out, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == [BATCH_MARKER, "a"]
    (out / "photo.jpg").write_bytes(b"\xff\xd8")
    with pytest.raises(BatchError, match=r"holds photo\.jpg, which semfuse did not write"):
        _folder(out, overwrite=True)
    with pytest.raises(BatchError, match="lies inside the run folder"):
        _folder(out / "a" / "nested")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BatchError, match="is a file"):
        _folder(tmp_path / "file")


# ----------------------------------------------------------------------------- engines
def test_engines_are_checked_before_anything_runs() -> None:
    with pytest.raises(BatchError, match="--engine must be one of local, ray, got 'spark'"):
        make_engine("spark", 2)
    with pytest.raises(BatchError, match="--workers must be >= 1, got 0"):
        make_engine("local", 0)
    with pytest.raises(BatchError, match="--address names a Ray cluster; it needs --engine ray"):
        make_engine("local", 2, "auto")


def test_ray_not_installed_is_one_clear_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(EngineUnavailableError, match=r"pip install 'semfuse\[ray\]'"):
        make_engine("ray", 2)
    log = tmp_path / "a.mcap"
    log.write_bytes(b"")
    code, _, err = run_cli(
        ["batch", str(log), "-o", str(tmp_path / "out"), "--engine", "ray"], capsys
    )
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("semfuse: error: --engine ray needs Ray, which is not installed")
    assert not (tmp_path / "out").exists()
    windows = ["process", str(log), "-o", str(tmp_path / "out"), "--workers", "2"]
    code, _, err = run_cli([*windows, "--engine", "ray"], capsys)
    assert code == 2 and "--engine ray needs Ray, which is not installed" in err
    assert not (tmp_path / "out").exists()


def test_process_engine_options_need_windows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["process", str(tmp_path / "a.mcap"), "-o", str(tmp_path / "out")]
    for more in (["--engine", "ray"], ["--address", "auto"]):
        code, _, err = run_cli([*args, *more], capsys)
        assert code == 2 and "--engine and --address run the time windows of --workers" in err
    code, _, err = run_cli([*args, "--workers", "2", "--address", "auto"], capsys)
    assert code == 2 and "--address names a Ray cluster; it needs --engine ray" in err
    assert not (tmp_path / "out").exists()


class _Canned:
    """An engine that returns made-up results: one complete flight, one failed."""

    name, workers, interrupted = "local", 2, False

    def run(self, jobs: Sequence[FlightJob], listener: Listener) -> list[FlightResult]:
        results = []
        for job in jobs:
            listener.started(job)
            result = FlightResult.of(job)
            if job.index == 0:
                result.status, result.scans, result.clouds = "complete", 7, 7
            else:
                result.error = "log b.mcap is damaged"
            result.wall_s, result.cpu_s = 2.0, 1.5
            listener.finished(result)
            results.append(result)
        return results


def test_a_failed_flight_is_a_status_and_the_batch_exits_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from semfuse_cli import batch

    monkeypatch.setattr(batch, "make_engine", lambda *a: _Canned())
    logs = [tmp_path / "a.mcap", tmp_path / "b.mcap"]
    code, out, err = run_cli(["batch", *map(str, logs), "-o", str(tmp_path / "day"), "-q"], capsys)
    assert code == 2
    assert "  a: complete, 7 scans" in out and "  b: failed, 0 scans: log b.mcap is damaged" in out
    assert err.startswith("semfuse: error: 1 of 2 flights failed (b); the others are complete")
    report = json.loads((tmp_path / "day" / "batch.json").read_text())
    assert report["status"] == "partial" and report["map"] is None
    assert report["counts"] == {
        "flights": 2,
        "complete": 1,
        "interrupted": 0,
        "failed": 1,
        "scans": 7,
        "clouds": 7,
    }
    assert [f["status"] for f in report["flights"]] == ["complete", "failed"]
    assert report["flights"][1]["error"] == "log b.mcap is damaged"
    assert report["flights"][0]["timing"] == {"wall_s": 2.0, "cpu_s": 1.5, "scans_per_s": 3.5}
    assert report["timing"]["cpu_s"] == 3.0 and report["timing"]["speedup_over_one_worker"] > 0


def test_no_log_is_an_error() -> None:
    with pytest.raises(BatchError, match="give the logs to process"):
        run_batch([], "out", ProcessConfig(), ProcessOptions(), engine=_Canned())


def test_a_run_json_of_an_earlier_run_is_not_taken_for_this_one(tmp_path: Path) -> None:
    job = FlightJob.make(
        0,
        "a",
        logs=(tmp_path / "a.mcap",),
        out_dir=tmp_path,
        config=ProcessConfig(),
        options=ProcessOptions(),
    )
    (tmp_path / "run.json").write_text(json.dumps({"status": "complete", "counts": {"scans": 5}}))
    result = FlightResult.of(job)
    result.fill_from_run(earlier_ns=(tmp_path / "run.json").stat().st_mtime_ns)
    assert (result.status, result.scans) == ("failed", 0)
    result.fill_from_run()
    assert (result.status, result.scans) == ("complete", 5)
    assert job.config() == ProcessConfig()  # the config crosses as its YAML


# --------------------------------------------------------------------------------- map
def _map(seed: int, stamps: range) -> SemanticVoxelMap:
    rng = np.random.default_rng(seed)
    voxel_map = SemanticVoxelMap(4, MapConfig(voxel_size=0.5, horizon_scans=3))
    for stamp in stamps:
        points = rng.uniform(-20, 20, (300, 3)).astype(np.float32)
        scores = rng.dirichlet(np.ones(4), 300).astype(np.float32)
        voxel_map.integrate(points, scores, stamp)
    return voxel_map


def test_the_merged_map_is_the_merge_in_log_order_and_reproducible(tmp_path: Path) -> None:
    a, b = _map(0, range(0, 5)), _map(1, range(3, 9))
    dirs = []
    for name, voxel_map in (("a", a), ("b", b)):
        (tmp_path / name).mkdir()
        voxel_map.save_npz(tmp_path / name / "semantic_map.npz")
        dirs.append(tmp_path / name)
    first = merge_map_folders(dirs, tmp_path / "m1")
    merge_map_folders(dirs, tmp_path / "m2")
    expected = merge_maps(a, b)
    assert first["voxels"] == expected.num_voxels and first["scans"] == 11
    for horizon in ("short", "long"):
        write_map_ply(expected.snapshot(horizon), tmp_path / f"{horizon}.ply")
        name = f"semantic_map_{horizon}.ply"
        assert (tmp_path / "m1" / name).read_bytes() == (tmp_path / f"{horizon}.ply").read_bytes()
        assert (tmp_path / "m1" / name).read_bytes() == (tmp_path / "m2" / name).read_bytes()
    assert sorted(p.name for p in (tmp_path / "m1").iterdir()) == [
        "semantic_map_long.ply",
        "semantic_map_short.ply",
        "tiles",
    ]
    alone = merge_map_folders(dirs[:1], tmp_path / "m3")  # merged with an empty map
    empty = SemanticVoxelMap(4, a.config)
    write_map_ply(merge_maps(a, empty).snapshot("long"), tmp_path / "a.ply")
    assert alone["voxels"] == a.num_voxels
    assert (tmp_path / "m3" / "semantic_map_long.ply").read_bytes() == (
        tmp_path / "a.ply"
    ).read_bytes()


# ------------------------------------------------------------------------------ videos
def _video(path: Path, frames: int, size: tuple[int, int], shade: int) -> Path:
    writer = VideoWriter(path, 10.0, size[1], size[0], threads=1)
    for i in range(frames):
        writer.write(np.full((*size, 3), (shade + 10 * i) % 256, np.uint8))
    assert writer.close() == path
    return path


def _frames(path: Path) -> list[tuple[int, tuple[int, int], float]]:
    import av

    with av.open(str(path)) as container:
        return [
            (int(f.pts or 0), (f.height, f.width), float(f.to_ndarray(format="rgb24").mean()))
            for f in container.decode(video=0)
        ]


def test_videos_join_end_to_end(tmp_path: Path) -> None:
    a = _video(tmp_path / "a.mp4", 4, (32, 48), 0)
    b = _video(tmp_path / "b.mp4", 3, (32, 48), 100)
    joined = _frames(concat_videos([a, b], tmp_path / "ab.mp4"))
    assert len(joined) == 7
    pts = [f[0] for f in joined]
    assert pts == sorted(pts) and len(set(np.diff(pts))) == 1  # one frame period apart
    assert [round(f[2]) for f in joined] == pytest.approx([0, 10, 20, 30, 100, 110, 120], abs=3)
    c = _video(tmp_path / "c.mp4", 2, (16, 24), 50)  # another size: encoded again
    mixed = _frames(concat_videos([a, c], tmp_path / "ac.mp4"))
    assert len(mixed) == 6 and {f[1] for f in mixed} == {(32, 48)}
    with pytest.raises(VideoError, match="no video to join"):
        concat_videos([], tmp_path / "none.mp4")
    (tmp_path / "bad.mp4").write_bytes(b"not a video")
    with pytest.raises(VideoError, match="cannot read a video part"):
        concat_videos([tmp_path / "bad.mp4"], tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


# ------------------------------------------------------------------------------ report
def test_the_stitched_report_adds_the_windows_up() -> None:
    def report(scans: int, labels: dict[str, int], mean_ms: float) -> dict[str, object]:
        return {
            "input": {"window_start_ns": None, "window_end_ns": None},
            "counts": {"scans": scans, "fused_labels": labels, "messages": {"lidar": scans}},
            "dropped": {"scans_seen": scans, "scans": {}, "frames": {}},
            "timing_ms": {
                "fusion": {
                    "count": scans,
                    "total_s": scans * mean_ms / 1e3,
                    "p50_ms": mean_ms,
                    "max_ms": mean_ms,
                }
            },
            "load": {"cpu_s": 2.0, "peak_rss_mib": 100.0 + scans},
            "completed": {"scans": scans, "map_scans": scans, "clouds_missing": 0},
            "notes": ["same note"],
            "cameras": {
                "cam_upper": {
                    "key": "rgb",
                    "cloud": {"scans_with_frame": scans, "points_in_fov": 100 * scans},
                    "image": "/cam_upper/color/image_raw/compressed",
                    "image_path": {"frames": scans},
                    "image_sync": {"pairs": []},
                    "timing_ms": {"rgb_segmentation": {"count": scans, "total_s": 0.001 * scans}},
                }
            },
        }

    windows = [Window(0, (None, 11.0), (None, 10.0)), Window(1, (8.0, None), (10.0, None))]
    results = [FlightResult(i, f"window-{i}", [], "", status="complete") for i in range(2)]
    out = combine_reports(
        {0: report(10, {"road": 5}, 2.0), 1: report(30, {"road": 1, "car": 2}, 4.0)},
        results,
        windows,
        {"clouds": 40, "map": {}},
        ["stitch note"],
        wall_s=10.0,
    )
    assert out["counts"] == {
        "scans": 40,
        "fused_labels": {"road": 6, "car": 2},
        "messages": {"lidar": 40},
    }
    fusion = out["timing_ms"]["fusion"]
    assert fusion["count"] == 40 and fusion["mean_ms"] == pytest.approx(3.5)
    assert fusion["p50_ms"] == pytest.approx(3.5) and fusion["max_ms"] == 4.0
    assert out["load"]["scans_per_s"] == 4.0 and out["load"]["peak_rss_mib"] == 130.0
    assert out["completed"]["map_complete"] and out["status"] == "complete"
    assert out["notes"] == ["same note", "stitch note"]
    cam = out["cameras"]["cam_upper"]
    assert cam["key"] == "rgb" and "image_sync" not in cam  # the windows' own diagnostics
    assert cam["cloud"] == {"scans_with_frame": 40, "points_in_fov": 4000}
    assert cam["image"] == "/cam_upper/color/image_raw/compressed"
    assert cam["image_path"] == {"frames": 40}
    assert cam["timing_ms"]["rgb_segmentation"]["count"] == 40
    assert [w["keep_s"] for w in out["windows"]] == [[None, 10.0], [10.0, None]]
    results[1].status, results[1].error = "failed", "disk full"
    failed = combine_reports({0: report(10, {}, 1.0)}, results, windows, {}, [], wall_s=1.0)
    assert failed["status"] == "failed" and failed["error"] == "window 1 (10- s): disk full"


# --------------------------------------------------------------------------- agreement
def test_label_agreement_compares_the_clouds_both_runs_stored(tmp_path: Path) -> None:
    xyz = np.zeros((10, 3), np.float32)
    labels = np.arange(10, dtype=np.uint8)
    runs = [RunFolder(tmp_path / name) for name in ("a", "b")]
    for i, stamp in enumerate((100, 200)):
        write_labeled_cloud(runs[0].cloud_path(i, stamp), xyz, labels, None)
    other = labels.copy()
    other[:3] = 0
    write_labeled_cloud(runs[1].cloud_path(0, 100), xyz, other, None)  # 8 of 10 equal
    write_labeled_cloud(runs[1].cloud_path(1, 300), xyz, labels, None)
    agreement = label_agreement(runs[0].root, runs[1].root)
    assert (agreement.points, agreement.equal, agreement.clouds) == (10, 8, 1)
    assert (agreement.only_a, agreement.only_b, agreement.fraction) == (1, 1, 0.8)
    assert os.path.isdir(runs[0].root)


def test_the_flight_not_each_window_is_checked_for_dropped_scans() -> None:
    """One window dropping most of its scans fails the flight only when the flight drops
    most of its own (as one process would judge it)."""

    def report(seen: int, dropped: int) -> dict[str, object]:
        kept = seen - dropped
        return {
            "input": {"window_start_ns": None, "window_end_ns": None},
            "counts": {
                "scans": kept,
                "valid_points": 100 * kept,
                "fused_labels": {"road": 100 * kept},
                "points_in_camera_fov": 0,
            },
            "dropped": {"scans_seen": seen, "scans": {"no_pose": dropped} if dropped else {}},
            "models": {"lidar_segmentation": "bundled"},
        }

    windows = [Window(0, (None, 11.0), (None, 10.0)), Window(1, (8.0, None), (10.0, None))]
    results = [FlightResult(i, f"window-{i}", [], "", status="complete") for i in range(2)]
    fine = combine_reports(
        {0: report(10, 0), 1: report(3, 2)}, results, windows, {}, [], wall_s=1.0
    )
    assert fine["status"] == "complete"
    bad = combine_reports({0: report(10, 8), 1: report(3, 2)}, results, windows, {}, [], wall_s=1.0)
    assert bad["status"] == "failed"
    assert bad["error"].startswith(
        "10 of 13 scans were dropped: their sweeps lie outside the odometry"
    )
