"""Camera rigs: every rig's cameras in the log with CameraInfo and TF, the paper rig's
stacked views, and the default rig's unchanged bytes."""

from __future__ import annotations

import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from sim_fixtures import tiny_config, tiny_rig

from semfuse_cli.frames import CameraInfo, ImageFrame, Transform
from semfuse_cli.geometry import TfTree
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.sim import GROUND_TRUTH_TOPICS as GT
from semfuse_cli.sim import SimResult, preset_config, simulate
from semfuse_cli.sim.config import CameraConfig, PinholeConfig
from semfuse_cli.sim.rig import build_rig, rot_y

# sha256 of tiny_config(0.25)'s log and annotated map, written before the simulator had rigs
# (the same bytes are the promise that `--rig default` is the simulator as it was).
DEFAULT_LOG_SHA256 = "158c45384c93d57ade0d63791d03ae6abbb224ea576b1dd272f4af145e837cec"
DEFAULT_MAP_SHA256 = "38f4553c5718a5c1ad40e16b3b3cdedceda73391f9f44ad87a72568c90db3330"

PAPER = ("cam_upper", "cam_lower")
SURROUND = (
    "cam_front",
    "cam_front_left",
    "cam_front_right",
    "cam_back",
    "cam_back_left",
    "cam_back_right",
)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_default_rig_writes_the_bytes_it_always_wrote(tmp_path: Path) -> None:
    result = simulate(tmp_path / "flight.mcap", tiny_config(0.25))
    assert result.map_path is not None
    assert (_sha(result.log_path), _sha(result.map_path)) == (
        DEFAULT_LOG_SHA256,
        DEFAULT_MAP_SHA256,
    )


@pytest.fixture(scope="module", params=["paper", "surround"])
def rig_flight(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> SimResult:
    rig = str(request.param)
    return simulate(tmp_path_factory.mktemp(rig) / f"{rig}.mcap", tiny_rig(rig, 0.2))


def _first_messages(path: Path) -> tuple[dict[str, object], tuple[Transform, ...]]:
    first: dict[str, object] = {}
    static: tuple[Transform, ...] = ()
    with open_log(path) as log:
        for msg in log.messages():
            if msg.topic == "/tf_static":
                static = tuple(decode_message(msg))  # type: ignore[arg-type]
            elif msg.topic not in first and msg.topic.startswith("/cam"):
                first[msg.topic] = decode_message(msg)
    return first, static


def test_each_camera_has_its_topics_info_tf_and_ground_truth(rig_flight: SimResult) -> None:
    cfg = rig_flight.config
    names = PAPER if cfg.rig == "paper" else SURROUND
    assert tuple(c.name for c in cfg.cameras) == names
    first, static = _first_messages(rig_flight.log_path)
    tf = TfTree(static)
    frames = 6 if cfg.rig == "paper" else 3  # 30 Hz or 12 Hz in 0.2 s
    for cam, t_base_cam in zip(cfg.cameras, build_rig(cfg).t_base_cameras, strict=True):
        n = cam.name
        labels_topic, boxes_topic = GT.camera(n)
        color = f"/{n}/color/image_raw/compressed"
        expect = [color, f"/{n}/color/camera_info", labels_topic, boxes_topic]
        if cfg.rig == "paper":
            expect += [f"/{n}/aligned_depth_to_color/image_raw"]
            expect += [f"/{n}/aligned_depth_to_color/camera_info"]
        else:
            assert f"/{n}/aligned_depth_to_color/image_raw" not in rig_flight.messages
        assert {t: rig_flight.messages[t] for t in expect} == dict.fromkeys(expect, frames)
        info = first[f"/{n}/color/camera_info"]
        image = first[color]
        assert isinstance(info, CameraInfo) and isinstance(image, ImageFrame)
        frame = f"{n}_color_optical_frame"
        assert info.frame_id == image.frame_id == frame
        assert image.pixels.shape[:2] == (info.height, info.width)
        assert (info.width, info.height) == (cam.intrinsics.width, cam.intrinsics.height)
        np.testing.assert_allclose(tf.lookup("base_link", frame), t_base_cam, atol=1e-9)
        parents = {t.child_frame_id: t.parent_frame_id for t in static}
        assert (parents[frame], parents[f"{n}_link"]) == (f"{n}_link", "base_link")
    assert ("/thermal/image_raw" in rig_flight.messages) == (cfg.rig == "paper")


def test_surround_cameras_look_around_a_car_at_sensor_height() -> None:
    cfg = preset_config(rig="surround")
    assert cfg.platform.kind == "car" and not cfg.thermal.enabled
    assert cfg.lidar.model == "HDL-64E"
    rig = build_rig(cfg)
    yaws = [np.degrees(np.arctan2(t[1, 2], t[0, 2])) for t in rig.t_base_cameras]
    np.testing.assert_allclose(yaws, [0.0, 55.0, -55.0, 180.0, 110.0, -110.0], atol=1e-9)
    heights = [t[2, 3] for t in rig.t_base_cameras]
    assert heights == pytest.approx([1.8] * 6) and 1.8 < rig.t_base_lidar[2, 3] < 2.0
    lens = cfg.camera.intrinsics
    assert np.degrees(2 * np.arctan(lens.width / 2 / lens.fx)) == pytest.approx(70.0, abs=0.5)


def _seen(
    points_base: NDArray[np.float64], cam: CameraConfig, t_base_cam: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which points project into the camera's image (K and D of its CameraInfo)."""
    lens: PinholeConfig = cam.intrinsics
    t_cam_base = np.linalg.inv(t_base_cam)
    p = points_base @ t_cam_base[:3, :3].T + t_cam_base[:3, 3]
    # only points well inside the lens' range: the distortion polynomial folds back beyond
    ahead = (p[:, 2] > 0) & (np.abs(p[:, :2]).max(axis=1) < 1.3 * p[:, 2])
    k = np.array([[lens.fx, 0, lens.cx], [0, lens.fy, lens.cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(p[ahead], np.zeros(3), np.zeros(3), k, np.array(lens.distortion))
    uv = uv.reshape(-1, 2)
    inside = np.zeros(len(p), np.bool_)
    inside[ahead] = (
        (uv[:, 0] >= -0.5)
        & (uv[:, 0] <= lens.width - 0.5)
        & (uv[:, 1] >= -0.5)
        & (uv[:, 1] <= lens.height - 0.5)
    )
    return inside


@pytest.mark.parametrize("azimuth_deg", [-35.0, 0.0, 35.0])
def test_the_paper_rigs_stacked_views_meet_and_double_the_vertical_fov(
    azimuth_deg: float,
) -> None:
    cfg = preset_config(rig="paper")
    rig = build_rig(cfg)
    # far points in base_link along one image column: an azimuth, then every depression
    depression = np.arange(-30.0, 120.0, 0.05)
    a = np.radians(azimuth_deg)
    ray = np.array([np.cos(a), np.sin(a), 0.0])
    points = np.stack([rot_y(np.radians(d)) @ ray for d in depression]) * 1000.0
    cams = zip(cfg.cameras, rig.t_base_cameras, strict=True)
    upper, lower = (_seen(points, c, t) for c, t in cams)
    both = upper & lower
    either = upper | lower
    span = depression[either]
    assert np.all(either[(depression >= span.min()) & (depression <= span.max())])  # no gap
    assert 0.0 < both.sum() * 0.05 <= 3.0  # adjacent: a few degrees of overlap at most
    single = np.ptp(depression[upper])
    assert np.ptp(span) >= 2 * single - 3.0  # the two views double the vertical FoV
    assert depression[upper].max() == pytest.approx(46.0, abs=1.0)  # meet near 45 deg
    assert depression[lower].min() == pytest.approx(44.0, abs=1.0)
