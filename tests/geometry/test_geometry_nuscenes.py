"""The real nuScenes sample: LiDAR points projected into all six cameras (paper Eq. 1).

Reads ``../shared/real/nuscenes_sample.mcap`` in place through ``semfuse_cli.logs`` and
writes one overlay PNG per camera into ``tmp_path`` (run with ``-s`` to see the folder, or
use ``scripts/nuscenes_overlay.py OUT_DIR``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan
from semfuse_cli.geometry import (
    CameraModel,
    MotionChain,
    Projection,
    ProjectionConfig,
    TfTree,
    Trajectory,
    draw_points,
    project_points,
    transform_points,
)

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"
LOG = REAL / "nuscenes_sample.mcap"
CAMERAS = (
    "CAM_FRONT",
    "CAM_FRONT_RIGHT",
    "CAM_BACK_RIGHT",
    "CAM_BACK",
    "CAM_BACK_LEFT",
    "CAM_FRONT_LEFT",
)
pytestmark = pytest.mark.real


@dataclass(frozen=True)
class Sample:
    scan: LidarScan
    images: dict[str, ImageFrame]
    infos: dict[str, CameraInfo]
    trajectory: Trajectory
    tf: TfTree


@pytest.fixture(scope="module")
def sample() -> Sample:
    if not LOG.exists():
        pytest.skip(f"real recording {LOG} is absent")
    from nuscenes_overlay import read_frames

    frames = read_frames(LOG)
    assert len(frames.scans) == 1 and set(frames.images) == set(CAMERAS) == set(frames.infos)
    return Sample(frames.scans[0], frames.images, frames.infos, frames.trajectory, frames.tf)


def project(sample: Sample, cam_id: str, motion: bool = True) -> tuple[Projection, CameraModel]:
    scan = sample.scan
    cam = CameraModel.from_camera_info(sample.infos[cam_id])
    chain = MotionChain(sample.trajectory, sample.tf, scan.frame_id, cam_id)
    t_cam = sample.images[cam_id].stamp_ns if motion else scan.stamp_ns
    pts = chain.points_in_camera(scan, t_cam, index=np.flatnonzero(scan.valid))
    return project_points(cam, pts, ProjectionConfig(min_depth_m=1.0)), cam


def base_points(sample: Sample) -> np.ndarray:
    scan = sample.scan
    return transform_points(sample.tf.lookup("base_link", scan.frame_id), scan.xyz[scan.valid])


@pytest.mark.parametrize("cam_id", CAMERAS)
def test_every_camera_sees_points_and_nothing_from_behind(sample: Sample, cam_id: str) -> None:
    proj, cam = project(sample, cam_id)
    assert proj.num_visible > 2000  # of 34,688 points, about a sixth each
    assert np.all(proj.depth[proj.visible] >= 1.0)
    u, v = proj.uv[proj.visible].T
    assert u.min() >= -0.5 and u.max() < cam.width - 0.5
    assert v.min() >= -0.5 and v.max() < cam.height - 0.5
    # Independently of the projection code: in the car's frame, no visible point lies
    # behind the camera's image plane (1 m margin for the car's motion between stamps).
    t_base_cam = sample.tf.lookup("base_link", cam_id)
    ahead = (base_points(sample) - t_base_cam[:3, 3]) @ t_base_cam[:3, 2]
    assert not np.any(proj.visible & (ahead < -1.0))
    assert np.count_nonzero(proj.visible & (ahead > 0.0)) > 0.99 * proj.num_visible


def test_cameras_look_where_they_are_mounted(sample: Sample) -> None:
    pts = base_points(sample)
    centre = {c: pts[project(sample, c)[0].visible, :2].mean(axis=0) for c in CAMERAS}
    # nuScenes ego frame: x forward, y left.
    assert centre["CAM_FRONT"][0] > 5.0 and abs(centre["CAM_FRONT"][1]) < 3.0
    assert centre["CAM_BACK"][0] < -5.0 and abs(centre["CAM_BACK"][1]) < 3.0
    assert centre["CAM_FRONT_LEFT"][1] > 3.0 and centre["CAM_BACK_LEFT"][1] > 3.0
    assert centre["CAM_FRONT_RIGHT"][1] < -3.0 and centre["CAM_BACK_RIGHT"][1] < -3.0


def test_front_camera_sees_the_road_ahead(sample: Sample) -> None:
    proj, cam = project(sample, "CAM_FRONT")
    pts = base_points(sample)
    road = proj.visible & (np.abs(pts[:, 2]) < 0.3) & (pts[:, 0] > 2.0)
    assert np.count_nonzero(road) > 1000
    v = proj.uv[road, 1]
    z = proj.depth[road]
    assert np.all(v > cam.cy - 5.0)  # ground points lie below the horizon
    # A flat road at camera height h projects to v - cy = fy * h / z: nearer is lower, and
    # the height recovered from the points matches the camera's mounting height in TF.
    assert np.corrcoef(1.0 / z, v - cam.cy)[0, 1] > 0.9
    height = np.median((v - cam.cy) * z / cam.fy)
    mount = sample.tf.lookup("base_link", "CAM_FRONT")[2, 3]
    assert abs(height - mount) < 0.25


def test_platform_motion_is_compensated(sample: Sample) -> None:
    # The car drives ~9.2 m/s; CAM_FRONT exposes 35.5 ms before the LiDAR stamp, so Eq. 1
    # moves the projection by several pixels compared with ignoring the motion.
    moving, _ = project(sample, "CAM_FRONT", motion=True)
    still, _ = project(sample, "CAM_FRONT", motion=False)
    both = moving.visible & still.visible
    shift = np.linalg.norm(moving.uv[both] - still.uv[both], axis=1)
    assert np.median(shift) > 5.0


def test_overlay_images_are_written(sample: Sample, tmp_path: Path) -> None:
    for cam_id in CAMERAS:
        proj, cam = project(sample, cam_id)
        image = sample.images[cam_id]
        vis = proj.visible
        overlay = draw_points(image.pixels, proj.uv[vis], proj.depth[vis])
        path = tmp_path / f"{cam_id}.png"
        assert cv2.imwrite(str(path), cv2.cvtColor(overlay, cv2.COLOR_RGB2BGR))
        back = cv2.imread(str(path))
        assert back is not None and back.shape == (cam.height, cam.width, 3)
        assert np.count_nonzero(np.any(overlay != image.pixels, axis=2)) > 10 * proj.num_visible
    print(f"nuScenes overlays written to {tmp_path}")
