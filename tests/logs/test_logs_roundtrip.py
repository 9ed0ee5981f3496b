"""Logs written by semfuse's writers read back identically in every format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _logdata import T0, H, W, write_sample_log

from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan, PoseStamped
from semfuse_cli.logs import decode_message, depth_from_image, open_log

FORMATS = [("mcap", "flight.mcap"), ("bag", "flight.bag"), ("ros2", "flight_ros2")]


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_roundtrip_counts_order_and_values(tmp_path: Path, fmt: str, name: str) -> None:
    path = tmp_path / name
    expected = write_sample_log(path, fmt, scans=3)
    with open_log(path) as log:
        counts = {t: s.count for t, s in log.topics.items()}
        assert counts == {
            "/tf_static": 1,
            "/odom": 3,
            "/points": 3,
            "/camera/color/image_raw": 3,
            "/camera/depth/image_raw": 3,
            "/camera/color/image_raw/compressed": 3,
            "/camera/color/camera_info": 3,
        }
        assert log.start_ns == T0
        assert log.end_ns == T0 + 200_000_005
        messages = list(log.messages())
    stamps = [m.log_time_ns for m in messages]
    assert stamps == sorted(stamps)
    assert len(messages) == 19
    frames = {m.topic: decode_message(m) for m in messages}

    scan = frames["/points"]
    assert isinstance(scan, LidarScan)
    assert scan.shape == (H, W)
    np.testing.assert_array_equal(scan.xyz, expected.xyz)
    assert scan.num_valid == H * W - 1 and not scan.valid[3]
    assert scan.time_offset_ns is not None
    np.testing.assert_array_equal(scan.time_offset_ns, expected.t_ns.astype(np.int64))
    assert scan.ring is not None and scan.ring[W] == 1

    rgb = frames["/camera/color/image_raw"]
    assert isinstance(rgb, ImageFrame) and rgb.encoding == "rgb8"
    np.testing.assert_array_equal(rgb.pixels, expected.rgb)
    png = frames["/camera/color/image_raw/compressed"]
    assert isinstance(png, ImageFrame)
    np.testing.assert_array_equal(png.pixels, expected.rgb)

    depth_img = frames["/camera/depth/image_raw"]
    assert isinstance(depth_img, ImageFrame)
    depth = depth_from_image(depth_img)
    assert np.isnan(depth.depth[0, 0])  # 0 mm: no measurement
    assert depth.depth[5, 9] == pytest.approx(5.9, abs=1e-6)

    odom = frames["/odom"]
    assert isinstance(odom, PoseStamped)
    assert odom.frame_id == "map" and odom.child_frame_id == "base_link"
    np.testing.assert_allclose(odom.transform, expected.pose, atol=1e-12)
    assert odom.linear_velocity is None

    info = frames["/camera/color/camera_info"]
    assert isinstance(info, CameraInfo)
    np.testing.assert_array_equal(info.k, expected.k)
    assert info.distortion_model == "plumb_bob" and info.d.tolist()[:2] == [0.1, -0.05]

    tf = frames["/tf_static"]
    assert isinstance(tf, tuple) and tf[0].static
    assert (tf[0].parent_frame_id, tf[0].child_frame_id) == ("base_link", "lidar")


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_topic_and_time_filters(tmp_path: Path, fmt: str, name: str) -> None:
    path = tmp_path / name
    write_sample_log(path, fmt, scans=5)
    with open_log(path) as log:
        scans = list(
            log.messages(topics=["/points"], start_ns=T0 + 100_000_001, end_ns=T0 + 300_000_001)
        )
        assert [m.log_time_ns - T0 for m in scans] == [100_000_001, 200_000_001, 300_000_001]
        assert list(log.messages(topics=["/nothing"])) == []


def test_writer_is_deterministic(tmp_path: Path) -> None:
    write_sample_log(tmp_path / "a.mcap", "mcap")
    write_sample_log(tmp_path / "b.mcap", "mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_split_ros1_bags_read_as_one_log(tmp_path: Path) -> None:
    write_sample_log(tmp_path / "a.bag", "bag", scans=2)
    write_sample_log(tmp_path / "b.bag", "bag", scans=3)
    with open_log([tmp_path / "a.bag", tmp_path / "b.bag"]) as log:
        assert log.topics["/points"].count == 5
        assert len(list(log.messages(topics=["/odom"]))) == 5


def test_ros2_bag_with_mcap_storage(tmp_path: Path) -> None:
    from semfuse_cli.logs import encode, open_writer

    with open_writer(tmp_path / "bag", "ros2", ros2_storage="mcap") as w:
        w.write("/s", "std_msgs/msg/String", 5, encode.string("hello"))
    assert (tmp_path / "bag" / "bag.mcap").is_file()
    with open_log(tmp_path / "bag") as log:
        (msg,) = log.messages()
    assert msg.data.data == "hello" and msg.log_time_ns == 5


def test_interrupted_writer_leaves_no_file(tmp_path: Path) -> None:
    from semfuse_cli.logs import encode, open_writer

    target = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError, match="boom"), open_writer(target) as w:
        w.write("/s", "std_msgs/msg/String", 1, encode.string("a"))
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
