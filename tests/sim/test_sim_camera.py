"""The RGB-D and thermal cameras against analytic scenes, their lens model and GT boxes."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from sim_fixtures import (
    SMALL_CAMERA,
    SMALL_THERMAL,
    START_NS,
    ground,
    scene_of,
    straight_trajectory,
)

from semfuse_cli.sim.boxes import boxes_from_instances
from semfuse_cli.sim.camera import camera_model
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import OPTICAL_RPY_DEG, Extrinsic, SimConfig
from semfuse_cli.sim.materials import material_id
from semfuse_cli.sim.mesh import box, quads
from semfuse_cli.sim.props import Piece
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rig import build_rig
from semfuse_cli.sim.scene import Scene
from semfuse_cli.sim.sensors import CameraSim, Timings

HEIGHT = 8.0
PERSON_AT = (2.0, 1.0)
PERSON_TOP = 1.8


def _config(pitch_deg: float = 90.0) -> SimConfig:
    """Camera and thermal camera on base_link looking ``pitch_deg`` down, ideal depth."""
    base = SimConfig()

    def chain(link: str, optical: str) -> tuple[Extrinsic, ...]:
        return (
            Extrinsic("base_link", link, (0.0, 0.0, 0.0), (0.0, pitch_deg, 0.0)),
            Extrinsic(link, optical, (0.0, 0.0, 0.0), OPTICAL_RPY_DEG),
        )

    camera = replace(
        base.camera,
        intrinsics=SMALL_CAMERA,
        noise_std=0.0,
        depth_disparity_noise_px=0.0,
        depth_subpixel=0.0,
        depth_dropout_prob=0.0,
        extrinsics=chain("camera_link", "camera_color_optical_frame"),
    )
    thermal = replace(
        base.thermal,
        intrinsics=SMALL_THERMAL,
        noise_counts=0.0,
        fixed_pattern_counts=0.0,
        blur_sigma_px=0.0,
        extrinsics=chain("thermal_link", "thermal_optical_frame"),
    )
    return replace(
        base, scene=replace(base.scene, shadows=False), cameras=(camera,), thermal=thermal
    )


def _person_scene() -> Scene:
    ids = class_ids()
    person = [
        Piece(box(0.5, 0.5, PERSON_TOP), ids.person, material_id("clothing"), (0.6, 0.1, 0.1))
    ]
    return scene_of([ground(ids.road)], [(person, (*PERSON_AT, 0.0))])


def _cameras(scene: Scene, config: SimConfig) -> CameraSim:
    return CameraSim(
        config,
        scene,
        SceneCaster(scene),
        build_rig(config),
        trajectory=straight_trajectory(0.0, 0.0, HEIGHT),
        timings=Timings(),
    )


def _pixel_of(
    world: tuple[float, float, float], config: SimConfig, cams: CameraSim
) -> tuple[int, int]:
    """Where a world point lands in the colour image (K and plumb_bob via OpenCV)."""
    pose = cams.trajectory.poses(np.array([START_NS]))[0] @ build_rig(config).t_base_camera
    cam_from_map = np.linalg.inv(pose)
    p = cam_from_map[:3, :3] @ np.asarray(world) + cam_from_map[:3, 3]
    uv, _ = cv2.projectPoints(
        p.reshape(1, 3),
        np.zeros(3),
        np.zeros(3),
        cams.color.k(),
        np.asarray(config.camera.intrinsics.distortion),
    )
    u, v = uv.reshape(2)
    return round(float(v)), round(float(u))


def test_pixels_see_the_plane_at_its_depth_and_class() -> None:
    ids = class_ids()
    config = _config()
    cams = _cameras(scene_of([ground(ids.terrain, material="grass")]), config)
    frame = cams.color_frame(0, START_NS)
    assert frame.rgb.shape == (48, 64, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth_mm is not None and frame.depth_mm.dtype == np.uint16
    # a plane parallel to the image plane has one z-depth everywhere, distortion or not
    np.testing.assert_allclose(frame.depth_mm.astype(np.float64), HEIGHT * 1000.0, atol=1.0)
    assert np.all(frame.labels == ids.terrain)
    assert len(frame.boxes.detections) == 0


def test_a_person_pixel_sees_person_at_the_person_depth() -> None:
    ids = class_ids()
    config = _config()
    cams = _cameras(_person_scene(), config)
    frame = cams.color_frame(0, START_NS)
    row, col = _pixel_of((*PERSON_AT, PERSON_TOP), config, cams)
    assert frame.labels[row, col] == ids.person
    assert frame.depth_mm is not None
    assert frame.depth_mm[row, col] == pytest.approx((HEIGHT - PERSON_TOP) * 1000.0, abs=1.0)
    # the ground around the person is road at the full height
    assert frame.labels[0, 0] == ids.road
    assert frame.depth_mm[0, 0] == pytest.approx(HEIGHT * 1000.0, abs=1.0)
    # the box holds exactly the person's pixels
    det = frame.boxes.detections
    assert det.class_ids.tolist() == [ids.person]
    rows, cols = np.nonzero(frame.labels == ids.person)
    assert det.boxes[0].tolist() == [cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]
    assert frame.boxes.pixels[0] == rows.size


def test_camera_info_states_the_rendered_lens() -> None:
    config = _config()
    cams = _cameras(_person_scene(), config)
    info = cams.color_frame(0, START_NS).info
    i = SMALL_CAMERA
    assert (info.width, info.height, info.distortion_model) == (64, 48, "plumb_bob")
    k = np.array([[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(info.k, k)
    np.testing.assert_allclose(info.p[:, :3], info.k)
    np.testing.assert_allclose(info.d, i.distortion)
    assert info.frame_id == "camera_color_optical_frame"


@settings(max_examples=30, deadline=None)
@given(u=st.integers(0, 847), v=st.integers(0, 479))
def test_every_pixel_ray_projects_back_onto_its_pixel(u: int, v: int) -> None:
    cfg = SimConfig().camera.intrinsics
    model = _D455
    ray = model.rays[v * cfg.width + u].astype(np.float64)
    uv, _ = cv2.projectPoints(
        ray.reshape(1, 3), np.zeros(3), np.zeros(3), model.k(), np.asarray(cfg.distortion)
    )
    np.testing.assert_allclose(uv.reshape(2), [u, v], atol=1e-3)
    assert np.linalg.norm(ray) == pytest.approx(1.0, abs=1e-6)


_D455 = camera_model(SimConfig().camera.intrinsics)


def _mean_counts(counts: NDArray[np.uint16], mask: NDArray[np.bool_]) -> float:
    assert mask.any()
    return float(counts[mask].astype(np.float64).mean())


def test_a_person_is_warmer_than_the_road_in_raw_thermal_counts() -> None:
    ids = class_ids()
    config = _config()
    frame = _cameras(_person_scene(), config).thermal_frame(0, START_NS)
    assert frame.counts.dtype == np.uint16 and frame.counts.shape == (52, 64)
    person, road = frame.labels == ids.person, frame.labels == ids.road
    assert frame.counts[person].min() > frame.counts[road].max()
    # raw radiometric counts: T_app = eps T + (1 - eps) T_sky; clothing 31 C, sunlit asphalt
    th = config.thermal
    road_t = 0.95 * (th.ambient_c + 0.5 + 8.0) + 0.05 * th.sky_c
    assert _mean_counts(frame.counts, road) == pytest.approx(
        th.counts_at_0c + th.counts_per_kelvin * road_t, abs=th.counts_per_kelvin * 0.7
    )
    assert [int(c) for c in frame.boxes.detections.class_ids] == [ids.person]


def test_the_sky_is_cold_and_sunlit_roofs_are_hot() -> None:
    ids = class_ids()
    config = _config(pitch_deg=0.0)  # looking at the horizon: sky above, road below
    roof = quads(
        np.array([[[15.0, -50.0, 0.5], [60.0, -50.0, 0.5], [60.0, 50.0, 0.5], [15.0, 50.0, 0.5]]])
    )
    scene = scene_of([ground(ids.road), (roof, ids.building, material_id("roof"))])
    frame = _cameras(scene, config).thermal_frame(0, START_NS)
    sky, road = frame.labels == ids.sky, frame.labels == ids.road
    building = frame.labels == ids.building
    assert _mean_counts(frame.counts, sky) < _mean_counts(frame.counts, road)
    assert _mean_counts(frame.counts, building) > _mean_counts(frame.counts, road)


def test_boxes_are_tight_around_visible_pixels_of_boxed_classes() -> None:
    ids = class_ids()
    instance = np.zeros((10, 12), np.uint32)
    instance[2:5, 3:7] = 1  # a car
    instance[6:9, 0:2] = 2  # a bench (not boxed)
    instance[0, 11] = 3  # a person of one pixel
    classes = np.array([ids.unlabeled, ids.car, ids.other_object, ids.person], np.uint8)
    boxes = boxes_from_instances(5, "cam", instance, classes, boxed=ids.boxed, min_pixels=2)
    assert boxes.detections.boxes.tolist() == [[3.0, 2.0, 7.0, 5.0]]
    assert boxes.detections.class_ids.tolist() == [ids.car]
    assert boxes.instance_ids.tolist() == [1] and boxes.pixels.tolist() == [12]
    assert boxes.detections.scores.tolist() == [1.0]
    none = boxes_from_instances(5, "cam", instance, classes, boxed=ids.boxed, min_pixels=13)
    assert len(none.detections) == 0
