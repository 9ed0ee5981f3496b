"""Whole flights through the log writers: rates, ground truth, formats, determinism, errors."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sim_fixtures import tiny_config

from semfuse_cli.frames import ImageFrame, LidarScan
from semfuse_cli.logs import LogWriteError, decode_message, open_log
from semfuse_cli.logs.inspect import summarize_log
from semfuse_cli.sim import GROUND_TRUTH_TOPICS as GT
from semfuse_cli.sim import SimConfigError, SimResult, simulate
from semfuse_cli.sim.classes import class_ids


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> SimResult:
    return simulate(tmp_path_factory.mktemp("flight") / "flight.mcap", tiny_config(0.25))


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_every_sensor_is_in_the_log_at_its_rate(flight: SimResult) -> None:
    with open_log(flight.log_path) as log:
        stats = {t.topic: t for t in summarize_log(log).topics}
    rates = {
        "/ouster/points": 10.0,
        "/camera/color/image_raw/compressed": 30.0,
        "/camera/aligned_depth_to_color/image_raw": 30.0,
        "/camera/color/camera_info": 30.0,
        "/thermal/image_raw": 9.0,
        "/thermal/camera_info": 9.0,
        "/odom": 100.0,
        GT.lidar_labels: 10.0,
        GT.camera_labels: 30.0,
        GT.thermal_boxes: 9.0,
    }
    for topic, rate in rates.items():
        assert stats[topic].rate_hz == pytest.approx(rate, rel=1e-3), topic
    assert stats["/tf_static"].count == 1 and stats["/ouster/metadata"].count == 1
    assert {t: s.count for t, s in stats.items()} == dict(flight.messages)
    assert flight.messages["/odom"] == 25 and flight.messages["/ouster/points"] == 3


def test_decoded_sensors_and_aligned_ground_truth(flight: SimResult) -> None:
    ids = class_ids()
    scans: list[object] = []
    labels: list[Any] = []
    images: dict[str, object] = {}
    gt_images: dict[str, object] = {}
    boxes: list[dict[str, Any]] = []
    with open_log(flight.log_path) as log:
        for msg in log.messages():
            if msg.topic == "/ouster/points":
                scans.append(decode_message(msg))
            elif msg.topic == GT.lidar_labels:
                labels.append(msg.data)
            elif msg.topic in (
                "/camera/color/image_raw/compressed",
                "/thermal/image_raw",
                "/camera/aligned_depth_to_color/image_raw",
            ):
                images.setdefault(msg.topic, decode_message(msg))
            elif msg.topic in (GT.camera_labels, GT.thermal_labels):
                gt_images.setdefault(msg.topic, decode_message(msg))
            elif msg.topic == GT.camera_boxes:
                boxes.append(json.loads(msg.data.data))
    scan = scans[0]
    assert isinstance(scan, LidarScan) and scan.shape == (32, 512)
    raw = np.frombuffer(
        bytes(labels[0].data), np.dtype([("label", "u1"), ("pad", "V3"), ("instance", "<u4")])
    )
    assert raw.shape[0] == scan.num_points
    np.testing.assert_array_equal(raw["label"] == ids.unlabeled, ~scan.valid)
    assert set(np.unique(raw["label"][scan.valid]).tolist()) <= set(range(ids.num_classes))
    rgb = images["/camera/color/image_raw/compressed"]
    th = images["/thermal/image_raw"]
    assert isinstance(rgb, ImageFrame) and rgb.pixels.shape == (60, 106, 3)
    assert isinstance(th, ImageFrame) and th.encoding == "mono16" and th.pixels.shape == (64, 80)
    cam_labels = gt_images[GT.camera_labels]
    assert isinstance(cam_labels, ImageFrame) and cam_labels.pixels.shape == (60, 106)
    assert boxes[0]["label_set"] == "fused" and len(boxes[0]["boxes"]) == len(boxes[0]["class_ids"])
    # the route actors put persons and vehicles into the first frames
    seen = {c for b in boxes for c in b["class_ids"]}
    assert ids.person in seen and (ids.car in seen or ids.truck in seen)


def test_annotated_map_lies_beside_the_log(flight: SimResult) -> None:
    ids = class_ids()
    assert flight.map_path == flight.log_path.with_suffix(".ply")
    assert flight.map_sidecar_path == flight.log_path.with_suffix(".yaml")
    assert flight.num_voxels > 1000
    from semfuse_cli.evaluation import load_annotated_map

    amap = load_annotated_map(flight.map_path)
    present = set(np.unique(amap.labels).tolist())
    assert {ids.road, ids.building} <= present and ids.sky not in present


def test_same_config_writes_the_same_bytes(flight: SimResult, tmp_path: Path) -> None:
    again = simulate(tmp_path / "flight.mcap", flight.config)
    for a, b in (
        (flight.log_path, again.log_path),
        (flight.map_path, again.map_path),
        (flight.map_sidecar_path, again.map_sidecar_path),
    ):
        assert a is not None and b is not None
        assert _digest(a) == _digest(b)


@pytest.mark.parametrize(("fmt", "name"), [("bag", "flight.bag"), ("ros2", "flight_ros2")])
def test_other_formats_hold_the_same_messages(tmp_path: Path, fmt: str, name: str) -> None:
    result = simulate(tmp_path / name, tiny_config(0.12, fmt=fmt))
    with open_log(result.log_path) as log:
        counts = {t.topic: t.count for t in summarize_log(log).topics}
    assert counts == dict(result.messages)
    assert (tmp_path / f"{name.removesuffix('.bag')}.ply").is_file()


def test_without_thermal_and_ground_truth_topics(tmp_path: Path) -> None:
    base = tiny_config(0.12)
    cfg = replace(
        base,
        thermal=replace(base.thermal, enabled=False),
        ground_truth=replace(base.ground_truth, topics=False, annotated_map=False),
    )
    result = simulate(tmp_path / "f.mcap", cfg)
    assert not any(
        t.startswith("/thermal") or t.startswith("/ground_truth") for t in result.messages
    )
    assert result.map_path is None and not (tmp_path / "f.ply").exists()


@pytest.mark.slow
def test_car_preset_with_shadows_and_progress(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    result = simulate(
        tmp_path / "car.mcap",
        tiny_config(0.12, lidar="hdl-64", shadows=True),
        progress=lambda done, total: calls.append((done, total)),
    )
    assert "/velodyne_points" in result.messages and "/ouster/metadata" not in result.messages
    assert calls[-1][0] == calls[-1][1] == len(calls)
    assert "shadow_map" in result.timings_s and result.wall_s > 0


def test_names_must_fit_the_format(tmp_path: Path) -> None:
    with pytest.raises(SimConfigError, match=r"format 'bag' writes a \.bag file; name it f\.bag"):
        simulate(tmp_path / "f.mcap", tiny_config(fmt="bag"))
    with pytest.raises(SimConfigError, match="a ROS 2 bag folder; give a folder name"):
        simulate(tmp_path / "f.mcap", tiny_config(fmt="ros2"))
    with pytest.raises(LogWriteError, match="does not exist"):
        simulate(tmp_path / "no" / "f.mcap", tiny_config(0.05))
