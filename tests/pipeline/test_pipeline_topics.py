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


def test_an_image_without_camera_info_is_no_camera() -> None:
    topics = _topics(cam__image_raw=IMAGE, odom="nav_msgs/msg/Odometry")
    sel = select_topics(topics)
    assert sel.rgb is None and sel.rgb_info is None
    assert (
        "rgb: /cam/image_raw not used: no CameraInfo topic beside it (name one with "
        "--topic rgb_info=TOPIC to use it)" in sel.skipped
    )
    # Named, it must have one.
    with pytest.raises(
        TopicSelectionError,
        match=r"the rgb topic /cam/image_raw has no CameraInfo topic beside it \(found: none\); "
        r"name it with --topic rgb_info=TOPIC, or run without that camera with --no-rgb",
    ):
        select_topics(topics, config=TopicConfig(rgb="/cam/image_raw"))


OUSTER_IMG_NODE = _topics(
    os_cloud_node__points="sensor_msgs/msg/PointCloud2",
    img_node__range_image=IMAGE,
    img_node__intensity_image=IMAGE,
    img_node__noise_image=IMAGE,
    os_cloud_node__imu="sensor_msgs/msg/Imu",
    os_node__lidar_packets="ouster_ros/msg/PacketMsg",
)


def test_lidar_images_are_no_camera() -> None:
    mono = dict.fromkeys(OUSTER_IMG_NODE, "mono8")
    sel = select_topics(OUSTER_IMG_NODE, mono)
    assert sel.lidar == "/os_cloud_node/points"
    assert sel.rgb is None and sel.thermal is None
    assert "/img_node/range_image: a LiDAR image (the driver's picture of its scan)" in sel.skipped
    reasons = {c.key: c.reason for c in sel.choices}
    assert reasons["lidar"] == "the only PointCloud2 topic"
    assert reasons["rgb"] == "no image topic in the log"


def test_roles_turned_off_and_named() -> None:
    sel = select_topics(UAV, config=TopicConfig(rgb="none", thermal="none", odometry="none"))
    assert sel.rgb is None and sel.rgb_info is None and sel.thermal is None
    assert sel.thermal_info is None and sel.odometry is None
    reasons = {c.key: c.reason for c in sel.choices}
    assert reasons["rgb"] == "turned off (--no-rgb or topics.rgb: none)"
    assert reasons["odometry"] == "turned off (--no-odometry or topics.odometry: none)"
    assert "rgb: turned off" in sel.skipped
    # The frozen selection reads back to the same choice.
    again = select_topics(UAV, config=sel.as_config())
    assert again.as_config() == sel.as_config()
    assert sel.as_config().lidar == "/ouster/points" and sel.as_config().rgb == "none"


def test_ros1_tf_type_has_the_tf_role() -> None:
    topics = {"/tf": TopicSummary("/tf", "tf/msg/tfMessage", 5)}
    assert select_topics(topics).tf == ("/tf",)


def test_nuscenes_uses_all_six_cameras_front_first() -> None:
    path = REAL / "nuscenes_sample.mcap"
    if not path.exists():
        pytest.skip(f"real recording {path} not found")
    with open_log(path) as log:
        topics = log.topics
    sel = select_topics(topics)
    assert sel.lidar == "/LIDAR_TOP"
    assert sel.rgb == "/CAM_FRONT/image_rect_compressed"
    assert sel.rgb_info == "/CAM_FRONT/camera_info"
    assert sel.thermal is None and sel.depth is None and sel.odometry == "/odom"
    assert [c.name for c in sel.cameras] == [
        "CAM_FRONT",
        "CAM_FRONT_LEFT",
        "CAM_FRONT_RIGHT",
        "CAM_BACK",
        "CAM_BACK_LEFT",
        "CAM_BACK_RIGHT",
    ]
    assert [c.key for c in sel.cameras][:2] == ["rgb", "rgb@CAM_FRONT_LEFT"]
    assert not [s for s in sel.skipped if s.startswith("rgb: ")]
    frozen = sel.as_config()
    assert isinstance(frozen.rgb, tuple) and len(frozen.rgb) == 6
    assert select_topics(topics, config=frozen).cameras == sel.cameras
    two = select_topics(topics, config=TopicConfig(cameras=("CAM_BACK", "CAM_FRONT")))
    assert [(c.name, c.key) for c in two.cameras] == [
        ("CAM_FRONT", "rgb"),
        ("CAM_BACK", "rgb@CAM_BACK"),
    ]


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
