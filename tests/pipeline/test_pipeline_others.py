"""Logs recorded by others (issue 17): each processes with `semfuse process LOG` alone, or
with the one flag semfuse's own message names, and gives correct output."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from _logdata import rotation_z
from others_logs import (
    KITTI_SIZE,
    LFS_POINTER,
    TRUCK_CLOCK_NS,
    kitti_calibrations,
    moving_lidar_messages,
    write_foxy_bag,
    write_kitti_calibration_log,
    write_moving_lidar_log,
    write_ouster_img_node_mcap,
    write_truck_bag,
)

from semfuse_cli.cli import main
from semfuse_cli.export import read_labeled_cloud

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    code = done.value.code
    return int(code) if isinstance(code, int) else 1, out.out, out.err


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text(encoding="utf-8"))
    return data


def test_ouster_img_node_mcap_runs_lidar_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = write_ouster_img_node_mcap(tmp_path / "os1_64.mcap")
    code, out, err = _cli(["info", str(log)], capsys)
    assert code == 0, err
    assert "/img_node/range_image: a LiDAR image" in out
    assert "lidar_image" in out  # the role column
    run = tmp_path / "run"
    code, out, err = _cli(["process", str(log), "-o", str(run), "-q", "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    assert report["topics"]["lidar"] == "/os_cloud_node/points"
    assert report["topics"]["rgb"] is None and report["topics"]["thermal"] is None
    assert report["counts"]["scans"] == 3
    assert report["counts"]["valid_points"] > 3 * 20_000
    frozen = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
    assert frozen["topics"]["lidar"] == "/os_cloud_node/points"
    assert frozen["topics"]["rgb"] == "none" and frozen["topics"]["odometry"] == "none"


def test_truck_bag_with_an_empty_child_frame_and_a_far_clock(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = write_truck_bag(tmp_path / "truck.bag")
    run = tmp_path / "run"
    code, _out, err = _cli(["process", str(log), "-o", str(run), "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    notes = "\n".join(report["notes"])
    assert (
        "odometry /gps/odom: its child_frame_id is empty; taken as 'base_link', the root of "
        "the TF tree of 'luminar_lidar'" in notes
    )
    assert "/luminar/points: header stamps are 120.0 days before the log times" in notes
    assert report["topics"]["tf"] == ["/tf"]
    assert report["counts"]["scans"] == 4 and report["dropped"]["scans"] == {}
    assert report["context"]["base_frame"] == "base_link"
    assert report["context"]["header_minus_log_time_s"]["/gps/odom"] == pytest.approx(
        TRUCK_CLOCK_NS * 1e-9
    )
    deskew = report["deskew"]
    assert deskew["status"] == "on" and deskew["time_field"] == "time_sec/time_nsec"
    assert deskew["driver"] == "Luminar" and deskew["reference"] == "absolute"
    # The parked box stands at x = 30 m in the odometry frame in every deskewed scan.
    for ply in sorted((run / "clouds").glob("*.ply")):
        cloud = read_labeled_cloud(ply)
        x, y, z = cloud.xyz.T
        front = (y > 1.2) & (y < 2.8) & (z > 0.2) & (z < 1.3) & (x > 25) & (x < 35)
        assert front.sum() > 50
        assert np.median(x[front]) == pytest.approx(30.0, abs=0.05)
    # Odometry can be turned off: a static rig in the LiDAR's TF root.
    code, _, err = _cli(
        ["process", str(log), "-o", str(tmp_path / "still"), "-q", "--no-videos", "--no-odometry"],
        capsys,
    )
    assert code == 0, err
    still = _report(tmp_path / "still")
    assert still["context"]["static_rig"] == "no odometry"
    assert still["context"]["map_frame"] == "base_link"
    assert any(
        n.startswith("no odometry (turned off (--no-odometry or topics.odometry: none))")
        for n in still["notes"]
    )


def _expected_in_fov(xyz_velo: np.ndarray, frame: Any, width: int) -> np.ndarray:
    """Which points the frame's own calibration puts inside the working-size image."""
    from semfuse_cli.frames import CameraInfo
    from semfuse_cli.pipeline.resolution import scale_camera_info, target_size

    w, h = KITTI_SIZE
    info = CameraInfo(0, "c", w, h, "none", frame.k, np.zeros(5), np.eye(3), frame.p2)
    scaled = scale_camera_info(info, *target_size(w, h, width))
    cam = xyz_velo @ frame.t_cam_velo[:3, :3].T + frame.t_cam_velo[:3, 3]
    z = cam[:, 2]
    uv = cam[:, :2] / np.where(z > 0, z, 1.0)[:, None] @ scaled.k[:2, :2].T + scaled.k[:2, 2]
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < scaled.width - 0.5)
    inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] < scaled.height - 0.5)
    return np.asarray(inside & (z >= 0.1))


def test_kitti_calibration_changing_mid_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "kitti.mcap"
    frames = write_kitti_calibration_log(log)
    run = tmp_path / "run"
    code, _out, err = _cli(["process", str(log), "-o", str(run), "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    notes = "\n".join(report["notes"])
    assert (
        "rgb_info /kitti/camera_color_left/camera_info: the calibration changes 2 time(s)" in notes
    )
    assert "TF velo_link -> camera_color_left: the static transform changes 1 time(s)" in notes
    assert len(report["context"]["calibrations_from_ns"]["rgb"]) == 3
    assert report["counts"]["scans"] == 3
    width = yaml.safe_load((run / "config.yaml").read_text())["resolution"]["rgb_max_width"]
    clouds = sorted((run / "clouds").glob("*.ply"))
    for cloud_path, frame in zip(clouds, frames, strict=True):
        cloud = read_labeled_cloud(cloud_path)
        velo = cloud.xyz.astype(np.float64) - [0.0, 0.0, 1.73]  # map = base_link, identity
        assert cloud.in_fov is not None
        own = _expected_in_fov(velo, frame, width)
        first = _expected_in_fov(velo, frames[0], width)
        assert np.count_nonzero(own != cloud.in_fov) <= 5  # pixel-border rounding at most
        if frame is not frames[0]:
            assert np.count_nonzero(first != cloud.in_fov) > 200  # not the first calibration


def test_single_pose_static_rig_fuses_and_maps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pose = rotation_z(0.5)
    pose[:3, 3] = (5.0, 2.0, 0.0)
    same = kitti_calibrations()[0]
    log = tmp_path / "rig.mcap"
    write_kitti_calibration_log(log, [same, same, same], single_pose=pose)
    run = tmp_path / "run"
    code, _out, err = _cli(["process", str(log), "-o", str(run), "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    assert (
        "odometry /odom: a single pose, a static rig: fusion runs with that pose for every "
        "frame, the map is built in 'map'" in report["notes"]
    )
    assert report["context"]["static_rig"] == "single pose"
    assert report["counts"]["scans"] == 3 and report["counts"]["points_in_camera_fov"] > 10_000
    assert report["outputs"]["map"]["voxels"] > 1000
    cloud = read_labeled_cloud(sorted((run / "clouds").glob("*.ply"))[0])
    assert cloud.in_fov is not None and cloud.in_fov.mean() > 0.1
    # The clouds are in the odometry frame: the LiDAR's points moved by the one pose.
    velo = cloud.xyz.astype(np.float64) @ pose[:3, :3] - pose[:3, 3] @ pose[:3, :3]
    assert np.min(velo[:, 2]) == pytest.approx(0.0, abs=0.01)  # the street: z = 0 in base_link


def test_no_odometry_is_a_static_rig_in_the_lidar_frame(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = write_ouster_img_node_mcap(tmp_path / "os1_64.mcap")
    run = tmp_path / "run"
    code, _, err = _cli(["process", str(log), "-o", str(run), "-q", "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    assert report["context"]["static_rig"] == "no odometry"
    assert report["context"]["map_frame"] == "os_sensor"
    assert report["outputs"]["map"]["voxels"] > 1000
    assert any(
        n.startswith("no odometry (no odometry topic in the log): a static rig")
        for n in report["notes"]
    )


@pytest.mark.parametrize(
    ("driver", "absolute"), [("velodyne", False), ("hesai", True), ("livox", False)]
)
def test_driver_time_layouts_deskew(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], driver: str, absolute: bool
) -> None:
    log = write_moving_lidar_log(tmp_path / f"{driver}.mcap", driver, absolute=absolute)
    run = tmp_path / "run"
    code, _, err = _cli(["process", str(log), "-o", str(run), "-q", "--no-videos"], capsys)
    assert code == 0, err
    deskew = _report(run)["deskew"]
    assert deskew["status"] == "on"
    assert deskew["reference"] == ("absolute" if absolute else "relative")
    for ply in sorted((run / "clouds").glob("*.ply")):
        x, y, z = read_labeled_cloud(ply).xyz.T
        front = (y > 1.2) & (y < 2.8) & (z > 0.2) & (z < 1.3) & (x > 25) & (x < 35)
        assert np.median(x[front]) == pytest.approx(30.0, abs=0.05)  # deskewed


def test_foxy_bag_folder_processes_and_info_warns_of_stale_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    messages = moving_lidar_messages("velodyne", absolute=False)
    bag = write_foxy_bag(tmp_path / "foxy_drive", messages, declared={"/points": 20})
    code, out, err = _cli(["info", str(bag)], capsys)
    assert code == 0, err
    assert (
        "semfuse: warning: /points: the log's index or metadata says 20 messages, 3 were read"
        in err
    )
    assert re.search(r"/points +sensor_msgs/msg/PointCloud2 +3 ", out)
    assert "deskew on: time (Velodyne: float32 s, relative to the scan stamp)" in out
    assert "odometry covers 3 of 3 scans" in out
    run = tmp_path / "run"
    code, _, err = _cli(["process", str(bag), "-o", str(run), "-q", "--no-videos"], capsys)
    assert code == 0, err
    report = _report(run)
    assert report["counts"]["scans"] == 3 and report["deskew"]["driver"] == "Velodyne"
    x, y, z = read_labeled_cloud(sorted((run / "clouds").glob("*.ply"))[-1]).xyz.T
    front = (y > 1.2) & (y < 2.8) & (z > 0.2) & (z < 1.3) & (x > 25) & (x < 35)
    assert np.median(x[front]) == pytest.approx(30.0, abs=0.05)


@pytest.mark.parametrize("name", ["flight.mcap", "drive.bag", "folder"])
def test_git_lfs_pointers_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    path = tmp_path / name
    if name == "folder":  # a bag folder whose data file was not fetched
        path.mkdir()
        (path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
        (path / "folder_0.db3").write_text(LFS_POINTER)
        pointer = path / "folder_0.db3"
    else:
        path.write_text(LFS_POINTER)
        pointer = path
    for command in ("info", "process"):
        code, _, err = _cli([command, str(path)], capsys)
        assert code == 2
        assert err == (
            f"semfuse: error: {pointer}: a Git LFS pointer, not the file: fetch it with git "
            f"lfs (`git lfs pull --include {pointer.name}` in its repository)\n"
        )
