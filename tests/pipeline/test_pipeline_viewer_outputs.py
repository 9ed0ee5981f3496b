"""The outputs other tools read, on a short run of the sample flight (stand-in models):
the semantic MCAP (process --mcap and export mcap), the TUM/KITTI trajectory, the LiDAR
fields kept in the clouds, report.html (and in headless Chromium where it is installed),
and the Rerun export's error without rerun-sdk."""

from __future__ import annotations

import base64
import importlib.util
import json
import re
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pipeline_testdata import SAMPLE, SAMPLE_MAP, standin_config

from semfuse_cli.cli import main
from semfuse_cli.export import read_labeled_cloud
from semfuse_cli.geometry.quaternion import matrix_to_quat
from semfuse_cli.logs import open_log
from semfuse_cli.pipeline.config import load_process_config
from semfuse_cli.pipeline.run import ProcessOptions, process_log

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

SCANS = 6
OUTPUT = {
    "mcap": True,
    "mcap_map_interval_s": 0.25,
    "cloud_fields": ["time", "ring", "intensity"],
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("viewers")
    cfg = load_process_config(standin_config(folder, output=OUTPUT))
    process_log(SAMPLE, folder / "run", cfg, ProcessOptions(max_scans=SCANS))
    return folder / "run"


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text())
    return data


def _read_mcap(path: Path) -> dict[str, list[tuple[str, int, Any]]]:
    """Every message decoded by mcap-ros2-support, by topic: (schema, log time, message)."""
    found: dict[str, list[tuple[str, int, Any]]] = defaultdict(list)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            name = schema.name if schema is not None else ""
            found[channel.topic].append((name, message.log_time, decoded))
    return found


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def _field_values(cloud: Any, name: str) -> np.ndarray[Any, Any]:
    """A PointCloud2 field as numpy, read by its offset and datatype (not semfuse's code)."""
    kinds = {2: "u1", 4: "u2", 5: "i4", 7: "f4"}
    field = next(f for f in cloud.fields if f.name == name)
    dtype = np.dtype({"names": [name], "formats": ["<" + kinds[field.datatype]],
                      "offsets": [field.offset], "itemsize": cloud.point_step})  # fmt: skip
    values: np.ndarray[Any, Any] = np.frombuffer(bytes(cloud.data), dtype=dtype)[name]
    return values


def test_process_mcap_reads_back_with_the_mcap_library(run_dir: Path) -> None:
    report = _report(run_dir)
    topics = _read_mcap(run_dir / "semantic.mcap")
    assert report["outputs"]["mcap"] == str(run_dir / "semantic.mcap")
    clouds = topics["/semfuse/cloud"]
    assert len(clouds) == SCANS and {s for s, _, _ in clouds} == {"sensor_msgs/msg/PointCloud2"}
    first = clouds[0][2]
    names = [f.name for f in first.fields]
    assert names[:5] == ["x", "y", "z", "rgb", "entropy"] and names[-1] == "label"
    assert {"time", "ring", "intensity"} <= set(names)
    assert first.header.frame_id == "map"
    # the cloud's labels and points are the PLY cloud's
    ply = read_labeled_cloud(sorted((run_dir / "clouds").glob("*.ply"))[0])
    assert ply.labels is not None
    np.testing.assert_array_equal(_field_values(first, "label"), ply.labels)
    np.testing.assert_array_equal(_field_values(first, "x"), ply.xyz[:, 0])
    np.testing.assert_array_equal(_field_values(first, "ring"), ply.extra["ring"])
    # images of every video, decodable, at the video's size
    frames = json.loads((run_dir / "image_frames.json").read_text())
    for video, entry in frames["videos"].items():
        images = topics[f"/semfuse/{video}/compressed"]
        assert [t for _, t, _ in images] == entry["stamps_ns"]
        pixels = cv2.imdecode(np.frombuffer(bytes(images[0][2].data), np.uint8), cv2.IMREAD_COLOR)
        # at the working sizes: RGB 424 px wide, thermal the stand-in detector's 64 px
        assert pixels is not None and pixels.shape[1] == (64 if "thermal" in video else 424)
    # detections as Foxglove annotations: one closed outline and one tag per box
    dets = topics["/semfuse/rgb/detections"]
    assert dets and dets[0][0] == "foxglove_msgs/msg/ImageAnnotations"
    boxes = frames["detections"]["rgb"][0]["boxes"]
    outline = dets[0][2].points
    assert len(outline) == len(dets[0][2].labels) == len(boxes) > 0
    assert outline[0].type == 2 and (outline[0].points[0].x, outline[0].points[0].y) == (
        pytest.approx(boxes[0][0], abs=0.01),
        pytest.approx(boxes[0][1], abs=0.01),
    )
    # TF: map -> base_link at each scan, the extrinsics once
    tf = topics["/tf"]
    assert len(tf) == SCANS
    edge = tf[0][2].transforms[0]
    assert (edge.header.frame_id, edge.child_frame_id) == ("map", "base_link")
    static = {t.child_frame_id for _, _, m in topics["/tf_static"] for t in m.transforms}
    assert {"os_lidar", "camera_color_optical_frame"} <= static
    # the map at intervals and at the end, the last one the run's map
    maps = topics["/semfuse/map"]
    assert len(maps) >= 2
    final = maps[-1][2]
    assert final.width == report["outputs"]["map"]["voxels"]
    labels = _field_values(final, "label")
    assert labels.max() < 15 and _field_values(final, "probability").max() <= 1.0
    assert len(topics["/semfuse/trajectory"][0][2].poses) == SCANS
    # every topic the shipped Foxglove layout shows is in the file
    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json")
                        .read_text())  # fmt: skip
    shown = set()
    for panel in layout["configById"].values():
        shown |= set(panel.get("topics", {}))
        mode = panel.get("imageMode", {})
        shown |= {mode.get("imageTopic"), *mode.get("annotations", {})} - {None}
    assert shown and shown <= set(topics)


def test_export_mcap_from_the_run_folder_and_info_reads_it(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "flight.mcap"
    code, text, _ = _run(["export", "mcap", str(run_dir), "-o", str(out), "--scores"], capsys)
    assert code == 0 and f"wrote {out}" in text
    exported = _read_mcap(out)
    streamed = _read_mcap(run_dir / "semantic.mcap")
    for topic in ("/semfuse/cloud", "/semfuse/fused_mask/compressed", "/tf", "/semfuse/pose"):
        assert [t for _, t, _ in exported[topic]] == [t for _, t, _ in streamed[topic]], topic
    assert len(exported["/semfuse/rgb/detections"]) == len(streamed["/semfuse/rgb/detections"])
    cloud = exported["/semfuse/cloud"][0][2]
    assert "score_person" in [f.name for f in cloud.fields]
    assert exported["/semfuse/map"][-1][2].width == streamed["/semfuse/map"][-1][2].width
    # `semfuse info` reads the file back
    code, text, _ = _run(["info", str(out), "--json"], capsys)
    assert code == 0
    types = {t["topic"]: t["type"] for t in json.loads(text)["topics"]}
    assert types["/semfuse/cloud"] == "sensor_msgs/msg/PointCloud2"
    assert types["/semfuse/rgb/detections"] == "foxglove_msgs/msg/ImageAnnotations"
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    # an existing file needs --overwrite
    code, _, err = _run(["export", "mcap", str(run_dir), "-o", str(out)], capsys)
    assert code == 2 and "already exists; pass --overwrite" in err
    code, _, _ = _run(["export", "mcap", str(run_dir), "-o", str(out), "--overwrite"], capsys)
    assert code == 0
    code, _, err = _run(["export", "mcap", str(tmp_path), "-o", str(tmp_path / "x.mcap")], capsys)
    assert code == 2 and "not a semfuse run folder" in err


def test_tum_trajectory_matches_the_odometry_at_the_scan_stamps(run_dir: Path) -> None:
    info = _report(run_dir)["outputs"]["trajectory"]
    assert info["tum"] == "trajectory_tum.txt" and info["poses"] == SCANS
    assert (info["frame_id"], info["child_frame_id"]) == ("map", "base_link")
    tum = np.loadtxt(run_dir / info["tum"])  # a plain reader: '#' lines are comments
    assert tum.shape == (SCANS, 8)
    stamps = [int(p.stem.rsplit("_", 1)[1]) for p in sorted((run_dir / "clouds").glob("*.ply"))]
    np.testing.assert_allclose(tum[:, 0], np.asarray(stamps) * 1e-9, rtol=0, atol=1e-6)
    odom = {}
    with open_log(SAMPLE) as log:
        for msg in log.messages(topics=["/odom"]):
            stamp = msg.data.header.stamp
            pose = msg.data.pose.pose
            p, q = pose.position, pose.orientation
            odom[stamp.sec * 10**9 + stamp.nanosec] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    expected = np.asarray([odom[s] for s in stamps])  # the sample's scans hit odometry stamps
    np.testing.assert_allclose(tum[:, 1:4], expected[:, :3], atol=2e-6)
    sign = np.sign(np.sum(tum[:, 4:] * expected[:, 3:], axis=1))[:, None]
    np.testing.assert_allclose(tum[:, 4:] * sign, expected[:, 3:], atol=2e-8)
    kitti = np.loadtxt(run_dir / info["kitti"])
    assert kitti.shape == (SCANS, 12)
    np.testing.assert_allclose(kitti[:, [3, 7, 11]], tum[:, 1:4], atol=2e-6)
    quats = matrix_to_quat(kitti.reshape(-1, 3, 4)[:, :, :3])
    np.testing.assert_allclose(np.abs(np.sum(quats * tum[:, 4:], axis=1)), 1.0, atol=1e-7)
    times = (run_dir / info["kitti_times"]).read_text().split()
    assert times == [f"{s // 10**9}.{s % 10**9:09d}" for s in stamps]


def test_clouds_keep_the_requested_lidar_fields(run_dir: Path) -> None:
    cloud = read_labeled_cloud(sorted((run_dir / "clouds").glob("*.ply"))[0])
    assert cloud.extra["time"].dtype == np.int32 and cloud.extra["ring"].dtype == np.uint16
    assert cloud.extra["intensity"].dtype == np.float32
    # an Ouster sweep: offsets within 0.1 s, 64 beams
    assert 0 <= cloud.extra["time"].min() < cloud.extra["time"].max() <= 100_000_000
    assert cloud.extra["ring"].max() < 64 and len(np.unique(cloud.extra["ring"])) > 30
    assert "cloud_fields" not in " ".join(_report(run_dir)["notes"])


def test_report_html_is_one_self_contained_page(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    page = run_dir / "report.html"
    assert _report(run_dir)["outputs"]["report"] == str(page)
    text = page.read_text(encoding="utf-8")
    for section in ("Semantic map", "Label shares", "Stage timings", "Sensor synchronization"):
        assert f"<h2>{section}</h2>" in text
    assert "point cloud segm." in text and "avg. FPS (cloud)" in text  # Table III's columns
    assert "<h2>Evaluation</h2>" not in text
    # nothing is fetched from elsewhere: images inline, videos relative
    assert not re.search(r"(src|href)=['\"](https?:|//|/)", text)
    assert "<script" not in text
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    top = cv2.imdecode(np.frombuffer(base64.b64decode(pngs[0]), np.uint8), cv2.IMREAD_COLOR)
    assert top is not None and min(top.shape[:2]) > 300
    videos = re.findall(r"<video [^>]*src='([^']+)'", text)
    assert videos and all((run_dir / v).is_file() for v in videos)
    # evaluate adds its section and chart
    code, _, _ = _run(["evaluate", str(run_dir), "--ground-truth", str(SAMPLE_MAP)], capsys)
    assert code == 0
    text = page.read_text(encoding="utf-8")
    assert "<h2>Evaluation</h2>" in text and "mIoU (all)" in text
    assert len(re.findall(r"data:image/png;base64,", text)) == 2


def _check_report_module() -> Any:
    path = Path(__file__).resolve().parents[2] / "scripts" / "check_report.py"
    spec = importlib.util.spec_from_file_location("check_report", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_report_renders_in_headless_chromium(run_dir: Path, tmp_path: Path) -> None:
    checker = _check_report_module()
    chromium = checker.find_chromium()
    if chromium is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium)")
    shot = tmp_path / "report.png"
    check = checker.check_report(run_dir, chromium, screenshot=shot)
    if check.videos and not (check.played_s or 0.0) > 0.1:
        # Chromium's media pipeline may not start within its virtual-time budget on a
        # busy machine (seen under load 7+): one more try before the video counts as dead.
        check = checker.check_report(run_dir, chromium, screenshot=shot)
    assert check.errors == [] and check.console == []
    assert check.images and all(w > 100 and h > 100 for w, h in check.images)
    assert check.videos == 4 and check.played_s > 0.1
    assert check.ok and shot.stat().st_size > 10_000
    assert not (run_dir / checker.PROBE).exists()


def test_export_rerun_without_the_sdk_says_how_to_install_it(
    run_dir: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    out = tmp_path / "flight.rrd"
    code, _, err = _run(["export", "rerun", str(run_dir), "-o", str(out)], capsys)
    assert code == 2 and "pip install 'semfuse[rerun]'" in err
    assert err.startswith("semfuse: error: ") and not out.exists()


def test_a_failing_semantic_mcap_is_a_note_and_the_run_finishes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from semfuse_cli.export import ExportFileError
    from semfuse_cli.pipeline.mcap_stream import McapStream

    def full_disk(*_: object) -> None:
        raise ExportFileError("writing semantic.mcap failed: [Errno 28] No space left on device.")

    monkeypatch.setattr(McapStream, "finish", full_disk)
    cfg = load_process_config(standin_config(tmp_path, output={"mcap": True, "videos": False}))
    summary = process_log(SAMPLE, tmp_path / "run", cfg, ProcessOptions(max_scans=2))
    report = _report(tmp_path / "run")
    assert report["error"] is None and "mcap" not in report["outputs"]
    assert any(n.startswith("semantic.mcap: writing") for n in report["notes"])
    assert summary.report["outputs"]["trajectory"]["poses"] == 2
    assert not (tmp_path / "run" / "semantic.mcap").exists()
    assert not list((tmp_path / "run").rglob(".*.partial"))
