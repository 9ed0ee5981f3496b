"""MCAP files of the ros1 profile are read through the mcap library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _logdata import camera_info, cloud_fields
from mcap.reader import make_reader
from mcap.writer import Writer
from rosbags.convert.converter import migrate_message

from semfuse_cli.frames import CameraInfo, LidarScan
from semfuse_cli.logs import decode_message, encode, open_log
from semfuse_cli.logs._mcap_chunks import indexed_messages
from semfuse_cli.logs._typestores import ros1_store, ros2_store


def _write_ros1_mcap(path: Path, repeat: int = 1) -> None:
    """``repeat``: the cloud's rows repeated (1024: a 700 kB payload, read as a view)."""
    fields, _ = cloud_fields()
    fields = {k: np.tile(v, repeat) for k, v in fields.items()}
    cloud = encode.pointcloud2(5, "lidar", fields, 4 * repeat, 8)
    messages = [
        ("/points", "sensor_msgs/msg/PointCloud2", cloud),
        ("/camera_info", "sensor_msgs/msg/CameraInfo", encode.camera_info(camera_info(6))),
    ]
    cache: dict[str, object] = {}
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros1", library="test")
        for stamp, (topic, msgtype, msg) in enumerate(messages, start=5):
            text, _ = ros1_store().generate_msgdef(msgtype)
            ros1_name = msgtype.replace("/msg/", "/")
            schema = writer.register_schema(ros1_name, "ros1msg", text.encode())
            channel = writer.register_channel(topic, "ros1", schema)
            ros1 = migrate_message(ros2_store(), ros1_store(), msgtype, msgtype, cache, msg)
            data = bytes(ros1_store().serialize_ros1(ros1, msgtype))
            writer.add_message(channel, stamp, data, stamp)
        writer.finish()  # type: ignore[no-untyped-call]


@pytest.mark.parametrize("repeat", [1, 1024])
def test_ros1_profile_mcap(tmp_path: Path, repeat: int) -> None:
    path = tmp_path / "ros1.mcap"
    _write_ros1_mcap(path, repeat)
    with open_log(path) as log:
        assert {t: s.msgtype for t, s in log.topics.items()} == {
            "/camera_info": "sensor_msgs/msg/CameraInfo",
            "/points": "sensor_msgs/msg/PointCloud2",
        }
        messages = list(log.messages())
    assert [m.ros_version for m in messages] == [1, 1]
    scan = decode_message(messages[0])
    info = decode_message(messages[1])
    assert isinstance(scan, LidarScan) and scan.shape == (4 * repeat, 8)
    np.testing.assert_array_equal(scan.xyz, np.tile(cloud_fields()[1], (repeat, 1)))
    assert isinstance(info, CameraInfo) and info.k[0, 0] == 400.0  # read from ROS 1 'K'
    # The large cloud reached rosbags as a view of its chunk, the small one as a copy.
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        payloads = {
            c.topic: m.data
            for _, c, m in indexed_messages(fh, summary, None, None, None, check_crcs=True)
        }
    assert isinstance(payloads["/points"], memoryview if repeat > 1 else bytes)
    assert isinstance(payloads["/camera_info"], bytes)
