"""End-to-end `semfuse process` / `evaluate` / `export` on the bundled sample flight, with
stand-in models (tests/pipeline/pipeline_testdata.py) so that the checks do not depend on
trained weights."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pipeline_testdata import SAMPLE, SAMPLE_MAP, standin_config

from semfuse_cli.cli import main
from semfuse_cli.errors import ConfigError, SemfuseError
from semfuse_cli.export import RunFolderError, read_labeled_cloud
from semfuse_cli.io import page_cache
from semfuse_cli.logs import open_log
from semfuse_cli.mapping import SemanticVoxelMap
from semfuse_cli.pipeline.config import ProcessConfig, load_process_config
from semfuse_cli.pipeline.run import ProcessOptions, process_log
from semfuse_cli.pipeline.scan_stage import ScanStage

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("process")
    cfg = load_process_config(standin_config(folder))
    process_log(SAMPLE, folder / "run", cfg)
    return folder / "run"


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text())
    return data


def test_run_folder_holds_every_output(run_dir: Path) -> None:
    report = _report(run_dir)
    with open_log(SAMPLE) as log:
        scans_in_log = log.topics["/ouster/points"].count
    counts = report["counts"]
    # the last scan's sweep ends after the last odometry message: skipped, and counted
    assert counts["scans"] == scans_in_log - 1 == 19
    assert report["sync"]["scan"]["skipped"] == {"no_pose": 1}
    clouds = sorted((run_dir / "clouds").glob("scan_*.ply"))
    assert len(clouds) == counts["scans"] == report["outputs"]["clouds"]
    assert counts["scans_with_rgb"] == 19 and counts["scans_with_thermal"] >= 15
    # 30 Hz RGB at image_rate_hz 10: every third frame
    assert counts["image_frames_processed"] == pytest.approx(
        counts["rgb_frames_matched"] / 3, abs=1
    )
    assert set(report["outputs"]["videos"]) == {
        "fused_mask",
        "rgb_segmentation",
        "rgb_detections",
        "thermal_detections",
    }
    for name in ("semantic_map_short.ply", "semantic_map_long.ply", "semantic_map.npz"):
        assert (run_dir / "map" / name).stat().st_size > 1000
    assert (run_dir / "config.yaml").is_file() and (run_dir / ".semfuse-run").is_file()
    assert not list(run_dir.rglob(".*.partial"))
    assert set(report["models"]) == {
        "rgb_segmentation",
        "rgb_detection",
        "thermal_detection",
        "lidar_segmentation",
    }
    timing = report["timing_ms"]
    for stage in ("rgb_segmentation", "lidar_segmentation", "cloud_fusion", "image_fusion"):
        assert timing[stage]["count"] > 0 and timing[stage]["p50_ms"] > 0
    load = report["load"]
    assert load["scans_per_s"] > 0 and load["cpu_load_percent"] > 0
    adaptation = report["lidar_adaptation"]
    assert adaptation["adapted_channels"] == ["z", "intensity"]
    assert adaptation["channels"] == ["range", "x", "y", "z", "intensity"]
    assert adaptation["pixels"] > 10_000 and adaptation["std"][3] > 0
    assert report["interrupted"] is False and report["error"] is None


def test_clouds_carry_every_source_scores_and_map_frame_points(run_dir: Path) -> None:
    first = sorted((run_dir / "clouds").glob("scan_*.ply"))[0]
    cloud = read_labeled_cloud(first)
    assert cloud.scores is not None and cloud.scores.shape == (cloud.num_points, 15)
    np.testing.assert_allclose(cloud.scores.sum(axis=1), 1.0, atol=1e-4)
    assert cloud.labels is not None and cloud.in_fov is not None
    for name in ("label_lidar", "label_lidar_raw", "label_image", "range", "entropy"):
        assert name in cloud.extra
    image = cloud.extra["label_image"]
    # image-only labels exist inside the camera view (where the occlusion tests let the
    # camera see the point) and nowhere outside it
    assert np.all(image[~cloud.in_fov] == 255)
    assert np.count_nonzero(image[cloud.in_fov] != 255) > 0.3 * np.count_nonzero(cloud.in_fov)
    # fused labels follow the fused scores
    valid = cloud.labels != 255
    assert np.array_equal(cloud.labels[valid], cloud.scores[valid].argmax(axis=1))
    # points are in the map frame: most fall into voxels of the annotated map
    from semfuse_cli.evaluation import load_annotated_map

    gt = load_annotated_map(SAMPLE_MAP)
    assert np.mean(gt.lookup(cloud.xyz[valid]).inside) > 0.8


def test_map_npz_loads_back_with_the_reported_voxels(run_dir: Path) -> None:
    report = _report(run_dir)
    voxel_map = SemanticVoxelMap.load_npz(run_dir / "map" / "semantic_map.npz")
    assert voxel_map.num_voxels == report["outputs"]["map"]["voxels"] > 1000
    assert voxel_map.num_scans == report["counts"]["scans"]


def test_videos_play_with_the_processed_frame_count(run_dir: Path) -> None:
    import av

    report = _report(run_dir)
    with av.open(str(run_dir / "videos" / "fused_mask.mp4")) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        frames = sum(1 for _ in container.decode(stream))
    assert frames == report["counts"]["image_frames_processed"]


def test_config_yaml_reads_back_to_the_run_config(run_dir: Path) -> None:
    written = load_process_config(run_dir / "config.yaml")
    assert written == ProcessConfig.from_dict(written.to_dict())
    assert written.models.adaptation_scans == 5
    assert written.sources == ("lidar_raw", "lidar", "image", "fused")


def test_evaluate_and_export_commands(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["evaluate", str(run_dir), "--ground-truth", str(SAMPLE_MAP)])
    assert done.value.code == 0
    out = capsys.readouterr().out
    for source in ("lidar_raw", "lidar", "image", "fused"):
        assert f"\n{source} " in out
    report = json.loads((run_dir / "report.json").read_text())
    sources = {s["name"]: s for s in report["sources"]}
    assert set(sources) == {"lidar_raw", "lidar", "image", "fused"}
    assert sources["fused"]["all_points"]["counts"]["evaluated"] > 10_000
    assert (run_dir / "report.png").stat().st_size > 1000
    for fmt, horizon in (("ply", "long"), ("ply", "short"), ("npz", "long")):
        out_file = run_dir.parent / f"exported_{horizon}.{fmt}"
        with pytest.raises(SystemExit) as done:
            main(["export", "map", str(run_dir), "--format", fmt, "--horizon", horizon,
                  "-o", str(out_file)])  # fmt: skip
        assert done.value.code == 0
        assert out_file.stat().st_size > 1000
    long_map = SemanticVoxelMap.load_npz(run_dir.parent / "exported_long.npz")
    assert long_map.num_voxels == _report(run_dir)["outputs"]["map"]["voxels"]


def test_window_and_max_scans(tmp_path: Path) -> None:
    cfg = load_process_config(standin_config(tmp_path, output={"videos": False}))
    summary = process_log(SAMPLE, tmp_path / "a", cfg, ProcessOptions(max_scans=3))
    assert summary.report["counts"]["scans"] == 3
    assert len(list((tmp_path / "a" / "clouds").glob("*.ply"))) == 3
    summary = process_log(SAMPLE, tmp_path / "b", cfg, ProcessOptions(start_s=0.5, end_s=1.0))
    stamps = [int(p.stem.split("_")[2]) for p in (tmp_path / "b" / "clouds").glob("*.ply")]
    t0 = summary.report["input"]["start_ns"]
    assert len(stamps) == summary.report["counts"]["scans"] >= 4
    assert all(0.5e9 <= s - t0 <= 1.0e9 for s in stamps)


@pytest.mark.parametrize("keep", [False, True])
def test_clouds_leave_the_page_cache_unless_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, keep: bool
) -> None:
    """Each cloud is advised twice (write-back when written, drop a few files later or at
    the end of the run); ``output.keep_clouds_cached`` turns that off."""
    advised: list[str] = []
    monkeypatch.setattr(page_cache, "release", lambda path: advised.append(Path(path).name))
    output = {"videos": False, "map": False, "keep_clouds_cached": keep}
    cfg = load_process_config(standin_config(tmp_path, output=output))
    process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=6))
    clouds = sorted(p.name for p in (tmp_path / "run" / "clouds").glob("*.ply"))
    assert len(clouds) == 6
    if keep:
        assert advised == []
    else:
        assert sorted(advised) == sorted(clouds * 2)
        # lag 4: the first cloud is dropped after the fifth was written
        assert advised[:7] == [*clouds[:5], clouds[0], clouds[5]]
    with pytest.raises(ConfigError, match=r"output\.keep_clouds_cached must be true or false"):
        ProcessConfig.from_dict({"output": {"keep_clouds_cached": "yes"}})


def test_interrupt_leaves_a_consistent_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = load_process_config(standin_config(tmp_path))
    original = ScanStage.label

    def interrupt_third(self: ScanStage, index: int, synced: Any) -> Any:
        if index == 2:
            raise KeyboardInterrupt
        return original(self, index, synced)

    monkeypatch.setattr(ScanStage, "label", interrupt_third)
    summary = process_log(SAMPLE, tmp_path / "run", cfg)
    assert summary.interrupted
    report = _report(tmp_path / "run")
    assert report["interrupted"] is True and report["counts"]["scans"] == 2
    assert len(list((tmp_path / "run" / "clouds").glob("*.ply"))) == 2
    assert not list((tmp_path / "run").rglob(".*.partial"))
    assert SemanticVoxelMap.load_npz(tmp_path / "run" / "map" / "semantic_map.npz").num_scans == 2


@pytest.mark.skipif(not hasattr(signal, "raise_signal"), reason="raises SIGINT")
def test_ctrl_c_during_a_map_update_waits_for_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The labeled scans are stored on the main thread, where Ctrl-C lands: a scan that is
    being stored is stored whole (its PLY, its counts and its map update) before the run
    ends."""
    cfg = load_process_config(standin_config(tmp_path))
    original = SemanticVoxelMap.integrate

    def interrupted_integrate(self: SemanticVoxelMap, *args: Any, **kwargs: Any) -> None:
        if self.num_scans == 2:
            signal.raise_signal(signal.SIGINT)  # after the third PLY, before its map update
        original(self, *args, **kwargs)

    monkeypatch.setattr(SemanticVoxelMap, "integrate", interrupted_integrate)
    summary = process_log(SAMPLE, tmp_path / "run", cfg)
    assert summary.interrupted
    report = _report(tmp_path / "run")
    stored = report["counts"]["scans"]
    assert stored >= 3
    assert len(list((tmp_path / "run" / "clouds").glob("*.ply"))) == stored
    npz = tmp_path / "run" / "map" / "semantic_map.npz"
    assert SemanticVoxelMap.load_npz(npz).num_scans == stored


def test_sources_narrow_the_cloud_properties(tmp_path: Path) -> None:
    cfg = load_process_config(
        standin_config(tmp_path, sources=["lidar"], output={"videos": False, "map": False})
    )
    process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=2))
    cloud = read_labeled_cloud(sorted((tmp_path / "run" / "clouds").glob("*.ply"))[0])
    assert "label_lidar" in cloud.extra
    assert "label_image" not in cloud.extra and "label_lidar_raw" not in cloud.extra
    assert not (tmp_path / "run" / "map" / "semantic_map.npz").exists()


def test_models_off_say_so_and_run_with_the_rest(tmp_path: Path) -> None:
    cfg = load_process_config(
        standin_config(tmp_path, models={"thermal_detection": None}, output={"videos": False})
    )
    summary = process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=2))
    assert any("thermal_detection: off" in n for n in summary.notes)
    assert "thermal_detection" not in summary.report["models"]


def test_bad_inputs_are_clear_errors_and_keep_earlier_runs(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"models\.rgb_segmentation"):
        ProcessConfig.from_dict({"models": {"rgb_segmentation": 3}})
    with pytest.raises(ConfigError, match=r"voxel_sise"):
        ProcessConfig.from_dict({"mapping": {"voxel_sise": 0.2}})
    with pytest.raises(ConfigError, match="'radar' is not a label source"):
        ProcessConfig.from_dict({"sources": ["radar"]})
    with pytest.raises(ConfigError, match="not a known config section"):
        ProcessConfig.from_dict({"model": {}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("output: {image_rate_hz: -1}\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*image_rate_hz"):
        load_process_config(bad)
    with pytest.raises(SemfuseError):
        process_log(tmp_path / "missing.mcap", tmp_path / "run")
    cfg = load_process_config(standin_config(tmp_path, output={"videos": False}))
    process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=1))
    before = sorted(p.name for p in (tmp_path / "run" / "clouds").iterdir())
    with pytest.raises(RunFolderError, match="--overwrite"):
        process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=2))
    assert sorted(p.name for p in (tmp_path / "run" / "clouds").iterdir()) == before
    models = yaml.safe_load((tmp_path / "config.yaml").read_text())["models"]
    models["lidar_segmentation"] = str(tmp_path / "x.onnx")
    missing = ProcessConfig.from_dict({"models": models})
    with pytest.raises(SemfuseError, match="does not exist"):
        process_log(SAMPLE, tmp_path / "run2", missing)


def test_dump_config_prints_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["process", "--dump-config", "--sources", "lidar"])
    assert done.value.code == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["sources"] == ["lidar", "fused"]
    assert ProcessConfig.from_dict(data).output.image_rate_hz == 10.0


def test_a_run_that_spills_its_map_writes_the_same_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 2 m tiles kept within 1 m and a window of 1 scan: the sample flight's map spills.
    mapping = {"horizon_scans": 1, "tile_size": 2.0, "working_radius": 1.0}
    runs = {}
    for name, radius in (("spilled", 1.0), ("memory", 0.0)):
        output = {"videos": False, "clouds": name == "spilled", "mcap": name == "spilled"}
        folder = tmp_path / name
        folder.mkdir()
        config = standin_config(
            folder, mapping={**mapping, "working_radius": radius}, output=output
        )
        runs[name] = process_log(SAMPLE, folder / "run", load_process_config(config)).run.root
    spilled, memory = runs["spilled"] / "map", runs["memory"] / "map"
    report = _report(runs["spilled"])["outputs"]["map"]
    assert report["spill"]["tiles_written"] > 0 and (spilled / "tiles" / "manifest.npz").is_file()
    assert not (spilled / "semantic_map.npz").exists()
    for name in ("semantic_map_short.ply", "semantic_map_long.ply"):
        assert (spilled / name).read_bytes() == (memory / name).read_bytes()
    # The report pictures the spilled map, read back from its tiles, as the map in memory,
    # and the semantic MCAP ends with it.
    voxels = f"{report['long']['voxels']:,} voxels of"
    for run in runs.values():
        page = (run / "report.html").read_text(encoding="utf-8")
        assert voxels in page and "data:image/png;base64," in page
    final = _last_map_points(runs["spilled"] / "semantic.mcap")
    assert final == report["long"]["voxels"]
    with pytest.raises(SystemExit) as done:
        main(
            [
                "export",
                "map",
                str(runs["spilled"]),
                "--format",
                "npz",
                "-o",
                str(tmp_path / "m.npz"),
            ]
        )
    assert done.value.code == 0
    assert (tmp_path / "m.npz").read_bytes() == (memory / "semantic_map.npz").read_bytes()
    with pytest.raises(SystemExit) as done:
        main(["evaluate", str(runs["spilled"]), "--ground-truth", str(SAMPLE_MAP)])
    assert done.value.code == 0
    assert "fused" in capsys.readouterr().out


def _last_map_points(path: Path) -> int:
    """The points of the last map message in a semantic MCAP."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        sizes = [
            int(m.width * m.height)
            for _, channel, _, m in reader.iter_decoded_messages(topics=["/semfuse/map"])
        ]
    return sizes[-1]
