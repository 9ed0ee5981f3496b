"""Several cameras in one log: grouping, names, depth pairing, named sets and errors."""

from __future__ import annotations

import pytest

from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.topics import TopicConfig, select_topics

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
INFO = "sensor_msgs/msg/CameraInfo"


def _topics(*names: str) -> dict[str, TopicSummary]:
    def kind(name: str) -> str:
        if name.endswith("camera_info"):
            return INFO
        if name.endswith("points"):
            return "sensor_msgs/msg/PointCloud2"
        return COMPRESSED if name.endswith("compressed") else IMAGE

    return {n: TopicSummary(n, kind(n), 10) for n in names}


PAPER_RIG = _topics(
    "/ouster/points",
    "/cam_upper/color/image_raw/compressed",
    "/cam_upper/color/camera_info",
    "/cam_upper/aligned_depth_to_color/image_raw",
    "/cam_upper/aligned_depth_to_color/camera_info",
    "/cam_lower/color/image_raw/compressed",
    "/cam_lower/color/camera_info",
    "/cam_lower/aligned_depth_to_color/image_raw",
    "/cam_lower/aligned_depth_to_color/camera_info",
    "/thermal/image_raw",
    "/thermal/camera_info",
)
DEPTH = {
    "/cam_upper/aligned_depth_to_color/image_raw": "16UC1",
    "/cam_lower/aligned_depth_to_color/image_raw": "16UC1",
    "/thermal/image_raw": "mono16",
}


def test_two_stacked_rgbd_cameras_each_get_their_own_depth() -> None:
    sel = select_topics(PAPER_RIG, DEPTH)
    cams = {c.name: c for c in sel.cameras}
    assert list(cams) == ["cam_lower", "cam_upper", "thermal"]
    assert cams["cam_upper"].depth == "/cam_upper/aligned_depth_to_color/image_raw"
    assert cams["cam_lower"].depth == "/cam_lower/aligned_depth_to_color/image_raw"
    assert [c.key for c in sel.cameras] == ["rgb", "rgb@cam_upper", "thermal"]
    assert cams["cam_upper"].depth_key == "depth@cam_upper"
    assert (
        sel.rgb == "/cam_lower/color/image_raw/compressed" and sel.thermal == "/thermal/image_raw"
    )
    assert not [s for s in sel.skipped if "not used" in s]


def test_cameras_with_the_same_name_in_other_namespaces_stay_apart() -> None:
    topics = _topics(
        "/uav1/camera/image_raw",
        "/uav1/camera/camera_info",
        "/uav2/camera/image_raw",
        "/uav2/camera/camera_info",
    )
    sel = select_topics(
        topics, {"/uav1/camera/image_raw": "rgb8", "/uav2/camera/image_raw": "rgb8"}
    )
    assert [(c.name, c.key) for c in sel.cameras] == [
        ("uav1_camera", "rgb"),
        ("uav2_camera", "rgb@uav2_camera"),
    ]


def test_one_camera_per_camera_info_and_no_mono_camera_beside_a_colour_one() -> None:
    topics = _topics(
        "/cam/color/image_raw",
        "/cam/color/image_raw/compressed",
        "/cam/color/camera_info",
        "/cam/infra1/image_rect_raw",  # RealSense's stereo IR: no camera of a run
        "/cam/infra1/camera_info",
        "/cam/gray/image_raw",
        "/cam/gray/camera_info",
        "/debug/image",
    )
    encodings = {"/cam/color/image_raw": "rgb8", "/cam/gray/image_raw": "mono8"}
    sel = select_topics(topics, encodings, TopicConfig(thermal="none"))
    assert [c.image for c in sel.cameras] == ["/cam/color/image_raw"]
    assert (
        "rgb: /cam/color/image_raw/compressed not used (/cam/color/image_raw is the same camera)"
        in sel.skipped
    )
    assert any(s.startswith("rgb: /cam/gray/image_raw not used: a mono image") for s in sel.skipped)
    assert any(s.startswith("rgb: /debug/image not used: no CameraInfo") for s in sel.skipped)


def test_named_cameras_pair_infos_and_depths_by_position() -> None:
    cfg = TopicConfig(
        rgb=("/cam_upper/color/image_raw/compressed", "/cam_lower/color/image_raw/compressed"),
        depth=("none", "/cam_lower/aligned_depth_to_color/image_raw"),
    )
    sel = select_topics(PAPER_RIG, DEPTH, cfg)
    assert [(c.name, c.depth) for c in sel.of_kind("rgb")] == [
        ("cam_upper", None),
        ("cam_lower", "/cam_lower/aligned_depth_to_color/image_raw"),
    ]
    with pytest.raises(TopicSelectionError, match=r"topics.depth names 1 topic\(s\) for 2 RGB"):
        select_topics(PAPER_RIG, DEPTH, TopicConfig(rgb=cfg.rgb, depth=("none",)))
    with pytest.raises(TopicSelectionError, match=r"topics.rgb_info names 1 topic\(s\) for 2"):
        select_topics(
            PAPER_RIG, DEPTH, TopicConfig(rgb=cfg.rgb, rgb_info=("/cam_upper/color/camera_info",))
        )


def test_two_cameras_cannot_share_one_depth_topic() -> None:
    depth = "/cam_upper/aligned_depth_to_color/image_raw"
    cfg = TopicConfig(
        rgb=("/cam_upper/color/image_raw/compressed", "/cam_lower/color/image_raw/compressed"),
        depth=(depth, depth),
    )
    with pytest.raises(TopicSelectionError, match=r"the depth topic .* is given to two cameras"):
        select_topics(PAPER_RIG, DEPTH, cfg)


def test_topics_cameras_picks_by_name_and_rejects_unknown_names() -> None:
    sel = select_topics(PAPER_RIG, DEPTH, TopicConfig(cameras=("cam_upper",)))
    assert [(c.name, c.key) for c in sel.cameras] == [("cam_upper", "rgb")]
    assert sel.depth == "/cam_upper/aligned_depth_to_color/image_raw" and sel.thermal is None
    assert any("camera cam_lower is not in topics.cameras" in s for s in sel.skipped)
    with pytest.raises(TopicSelectionError, match=r"no camera 'front'; its cameras are cam_lower"):
        select_topics(PAPER_RIG, DEPTH, TopicConfig(cameras=("front",)))


def test_frozen_topics_choose_the_same_cameras_again() -> None:
    sel = select_topics(PAPER_RIG, DEPTH)
    again = select_topics(PAPER_RIG, DEPTH, sel.as_config())
    assert again.cameras == sel.cameras
    assert sel.without(["cam_lower"]).rgb == "/cam_upper/color/image_raw/compressed"
