"""``semfuse info`` and the CLI's error contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _logdata import write_noise_log
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_typestore

from semfuse_cli import __version__
from semfuse_cli.cli import main

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"
T0 = 1_000_000_000_000


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    code = done.value.code
    return int(code) if isinstance(code, int) else 1, out.out, out.err


def _stamped_strings(store: object, count: int, period_ns: int, skip: set[int]) -> list[int]:
    return [T0 + i * period_ns for i in range(count) if i not in skip]


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.strip() == f"semfuse {__version__}"


def test_module_entry_point() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "semfuse_cli", "--help"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0 and "semfuse info flight.mcap" in done.stdout


def test_info_json_of_a_ros1_bag_written_by_rosbags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    string = store.types["std_msgs/msg/String"]
    odom_stamps = [T0 + i * 10_000_000 for i in range(101) if not 40 <= i < 50]  # 100 Hz, gap
    path = tmp_path / "flight.bag"
    with Bag1Writer(path) as bag:
        odom = bag.add_connection("/odom_text", "std_msgs/msg/String", typestore=store)
        notes = bag.add_connection("/notes", "std_msgs/msg/String", typestore=store)
        for t in odom_stamps:
            bag.write(odom, t, store.serialize_ros1(string(data="o"), "std_msgs/msg/String"))
        for i in range(3):
            bag.write(
                notes,
                T0 + i * 500_000_000,
                store.serialize_ros1(string(data="n"), "std_msgs/msg/String"),
            )
    code, out, err = run(["info", str(path), "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    topics = {t["topic"]: t for t in report["topics"]}
    assert topics["/odom_text"]["count"] == 91 and topics["/notes"]["count"] == 3
    assert topics["/odom_text"]["type"] == "std_msgs/msg/String"
    # 90 intervals over 1 s; one of them is the 110 ms gap.
    assert topics["/odom_text"]["rate_hz"] == pytest.approx(90.0)
    assert topics["/odom_text"]["period_ms"] == pytest.approx(10.0)
    (gap,) = topics["/odom_text"]["gaps"]
    assert gap["duration_s"] == pytest.approx(0.11)
    assert topics["/notes"]["rate_hz"] == pytest.approx(2.0)
    assert report["duration_s"] == pytest.approx(1.0)
    assert report["message_count"] == 94


def test_info_json_of_a_ros2_bag_written_by_rosbags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    path = tmp_path / "ros2_flight"
    with Bag2Writer(path, version=9) as bag:
        points = bag.add_connection(
            "/velodyne_points", "sensor_msgs/msg/PointCloud2", typestore=store
        )
        thermal = bag.add_connection("/thermal/image_raw", "sensor_msgs/msg/Image", typestore=store)
        for i in range(10):
            t = T0 + i * 100_000_000
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                frame_id="velodyne",
            )
            cloud = types["sensor_msgs/msg/PointCloud2"](
                header=header,
                height=1,
                width=0,
                fields=[],
                is_bigendian=False,
                point_step=16,
                row_step=0,
                data=np.zeros(0, np.uint8),
                is_dense=True,
            )
            bag.write(points, t, store.serialize_cdr(cloud, "sensor_msgs/msg/PointCloud2"))
            image = types["sensor_msgs/msg/Image"](
                header=header,
                height=1,
                width=2,
                encoding="mono16",
                is_bigendian=0,
                step=4,
                data=np.zeros(4, np.uint8),
            )
            bag.write(thermal, t + 5, store.serialize_cdr(image, "sensor_msgs/msg/Image"))
    code, out, err = run(["info", str(path), "--json"], capsys)
    assert code == 0, err
    topics = {t["topic"]: t for t in json.loads(out)["topics"]}
    assert topics["/velodyne_points"]["count"] == 10
    assert topics["/velodyne_points"]["roles"] == ["lidar"]
    assert topics["/velodyne_points"]["rate_hz"] == pytest.approx(10.0)
    assert topics["/thermal/image_raw"]["roles"] == ["thermal"]
    assert topics["/thermal/image_raw"]["encoding"] == "mono16"


def test_info_table_of_nuscenes(capsys: pytest.CaptureFixture[str]) -> None:
    path = REAL / "nuscenes_sample.mcap"
    if not path.exists():
        pytest.skip(f"real recording {path} not found")
    code, out, _ = run(["info", str(path)], capsys)
    assert code == 0
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("/")}
    assert len(lines) == 15
    assert lines["/LIDAR_TOP"][1:3] == ["sensor_msgs/msg/PointCloud2", "1"]
    assert lines["/LIDAR_TOP"][-1] == "lidar"
    assert lines["/odom"][1:3] == ["nav_msgs/msg/Odometry", "7"]
    for cam in ("FRONT", "FRONT_LEFT", "FRONT_RIGHT", "BACK", "BACK_LEFT", "BACK_RIGHT"):
        assert lines[f"/CAM_{cam}/image_rect_compressed"][-1] == "rgb"
        assert lines[f"/CAM_{cam}/camera_info"][-1] == "camera_info"
    assert "duration: 0.043 s" in out and "messages: 21 on 15 topics" in out


def test_missing_file_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run(["info", str(tmp_path / "missing.mcap")], capsys)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        f"semfuse: error: {tmp_path / 'missing.mcap'}: no such file or folder"
    ]


def test_truncated_mcap_is_one_line_and_skip_corrupt_reads_on(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "cut.mcap"
    write_noise_log(path, "mcap")
    path.write_bytes(path.read_bytes()[:1_500_000])
    code, _, err = run(["info", str(path)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1
    assert "cut.mcap" in lines[0] and "--skip-corrupt" in lines[0]
    assert "Traceback" not in err
    code, out, _ = run(["info", str(path), "--skip-corrupt", "--json"], capsys)
    assert code == 0
    report = json.loads(out)
    assert report["damage"] and 0 < report["topics"][0]["count"] < 200
