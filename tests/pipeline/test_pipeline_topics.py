"""Topic selection by type and common names."""

from __future__ import annotations

from pathlib import Path

import pytest

from semfuse_cli.logs import open_log
from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.topics import TopicConfig, select_topics

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
INFO = "sensor_msgs/msg/CameraInfo"


def _topics(**types: str) -> dict[str, TopicSummary]:
    out = {}
    for key, msgtype in types.items():
        name = "/" + key.replace("__", "/")
        out[name] = TopicSummary(name, msgtype, 10)
    return out


UAV = _topics(
    ouster__points="sensor_msgs/msg/PointCloud2",
    camera__color__image_raw__compressed=COMPRESSED,
    camera__color__camera_info=INFO,
    camera__aligned_depth_to_color__image_raw=IMAGE,
    camera__aligned_depth_to_color__camera_info=INFO,
    thermal__image_raw=IMAGE,
    thermal__camera_info=INFO,
    odom="nav_msgs/msg/Odometry",
    tf_static="tf2_msgs/msg/TFMessage",
)


def test_uav_rig_is_found_by_names() -> None:
    sel = select_topics(
        UAV, {"/camera/aligned_depth_to_color/image_raw": "16UC1", "/thermal/image_raw": "mono16"}
    )
    assert sel.lidar == "/ouster/points"
    assert sel.rgb == "/camera/color/image_raw/compressed"
    assert sel.rgb_info == "/camera/color/camera_info"
    assert sel.depth == "/camera/aligned_depth_to_color/image_raw"
    assert sel.thermal == "/thermal/image_raw"
    assert sel.thermal_info == "/thermal/camera_info"
    assert sel.odometry == "/odom" and sel.tf == ("/tf_static",)
    assert sel.skipped == ()


def test_missing_modalities_are_reported() -> None:
    sel = select_topics(
        _topics(velodyne_points="sensor_msgs/msg/PointCloud2", odom="nav_msgs/msg/Odometry")
    )
    assert sel.lidar == "/velodyne_points" and sel.rgb is None and sel.thermal is None
    assert "rgb: no topic in the log" in sel.skipped
    assert "thermal: no topic in the log" in sel.skipped


def test_tie_lists_candidates_with_a_hint() -> None:
    topics = _topics(
        left__points="sensor_msgs/msg/PointCloud2", right__points="sensor_msgs/msg/PointCloud2"
    )
    with pytest.raises(
        TopicSelectionError,
        match=r"several topics can be the lidar input: /left/points, "
        r"/right/points; pick one with --topic lidar=TOPIC",
    ):
        select_topics(topics)
    sel = select_topics(topics, config=TopicConfig(lidar="/right/points"))
    assert sel.lidar == "/right/points"
    assert "lidar: /left/points not used (one lidar stream per run)" in sel.skipped


def test_explicit_topic_must_exist_and_fit() -> None:
    with pytest.raises(TopicSelectionError, match=r"topics.lidar: the log has no topic /nope"):
        select_topics(UAV, config=TopicConfig(lidar="/nope"))
    with pytest.raises(TopicSelectionError, match=r"topics.rgb: /odom carries nav_msgs/msg/"):
        select_topics(UAV, config=TopicConfig(rgb="/odom"))


def test_camera_without_info_is_an_error() -> None:
    topics = _topics(cam__image_raw=IMAGE, odom="nav_msgs/msg/Odometry")
    with pytest.raises(TopicSelectionError, match=r"/cam/image_raw has no CameraInfo topic"):
        select_topics(topics)


def test_nuscenes_front_camera_is_preferred() -> None:
    path = REAL / "nuscenes_sample.mcap"
    if not path.exists():
        pytest.skip(f"real recording {path} not found")
    with open_log(path) as log:
        sel = select_topics(log.topics)
    assert sel.lidar == "/LIDAR_TOP"
    assert sel.rgb == "/CAM_FRONT/image_rect_compressed"
    assert sel.rgb_info == "/CAM_FRONT/camera_info"
    assert sel.thermal is None and sel.depth is None and sel.odometry == "/odom"
    unused = [s for s in sel.skipped if s.startswith("rgb: ")]
    assert len(unused) == 5


def test_bundled_sample_flight() -> None:
    sample = Path(__file__).resolve().parents[2] / "sample_logs" / "urban_flight.mcap"
    with open_log(sample) as log:
        sel = select_topics(log.topics)
    assert sel.lidar == "/ouster/points"
    assert sel.rgb == "/camera/color/image_raw/compressed"
    assert sel.rgb_info == "/camera/color/camera_info"
    assert sel.depth == "/camera/aligned_depth_to_color/image_raw"
    assert sel.thermal == "/thermal/image_raw" and sel.thermal_info == "/thermal/camera_info"
    assert sel.odometry == "/odom"  # not /ground_truth/odom
    assert sel.skipped == ()
