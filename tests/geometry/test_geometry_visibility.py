"""Visibility: in front, inside the image, depth-buffer occlusion."""

from __future__ import annotations

import numpy as np

from semfuse_cli.frames import CameraInfo
from semfuse_cli.geometry import (
    CameraModel,
    ProjectionConfig,
    depth_buffer_visible,
    inside_image,
    project_points,
)

K = np.array([[100.0, 0.0, 49.5], [0.0, 100.0, 39.5], [0.0, 0.0, 1.0]])
CAM = CameraModel.from_camera_info(
    CameraInfo(
        0, "cam", 100, 80, "none", K, np.zeros(0), np.eye(3), np.hstack([K, np.zeros((3, 1))])
    )
)


def test_inside_image_half_pixel_border() -> None:
    uv = np.array([[-0.5, 0.0], [-0.51, 0.0], [99.49, 79.49], [99.5, 0.0], [np.nan, 1.0]])
    assert inside_image(uv, 100, 80).tolist() == [True, False, True, False, False]


def test_project_points_masks() -> None:
    pts = np.array(
        [
            [0.0, 0.0, 5.0],  # centre
            [0.0, 0.0, -5.0],  # behind
            [0.0, 0.0, 0.05],  # closer than min_depth
            [10.0, 0.0, 5.0],  # in front but outside the image
            [0.0, 0.0, 50.0],  # beyond max_depth
        ]
    )
    proj = project_points(CAM, pts, ProjectionConfig(max_depth_m=20.0))
    assert proj.in_front.tolist() == [True, False, False, True, False]
    assert proj.in_image.tolist() == [True, False, False, False, False]
    assert proj.visible.tolist() == [True, False, False, False, False]
    assert proj.indices.tolist() == [0] and proj.num_visible == 1
    np.testing.assert_allclose(proj.uv[0], [49.5, 39.5])


def test_depth_buffer_hides_background_behind_foreground() -> None:
    # A wall at 10 m seen through a sparse fence at 4 m: the fence points hide the wall
    # points within two pixels of them, not the ones far away.
    fence_u = np.arange(10.0, 40.0, 3.0)
    fence = np.column_stack([fence_u, np.full_like(fence_u, 40.0)])
    wall = np.array([[11.0, 40.0], [25.0, 41.0], [70.0, 40.0]])
    uv = np.vstack([fence, wall])
    depth = np.concatenate([np.full(fence_u.size, 4.0), [10.0, 10.0, 10.0]])
    vis = depth_buffer_visible(uv, depth, 100, 80, radius_px=2, tolerance_m=0.3, tolerance_rel=0.0)
    assert vis[: fence_u.size].all()
    assert vis[fence_u.size :].tolist() == [False, False, True]
    # Without the min filter, a wall point between fence posts shows through.
    no_radius = depth_buffer_visible(uv, depth, 100, 80, radius_px=0)
    assert no_radius[fence_u.size :].tolist() == [True, True, True]
    # Points within the tolerance of the nearest surface stay visible.
    near = depth_buffer_visible([[5.0, 5.0], [5.0, 5.0]], [4.0, 4.2], 100, 80)
    assert near.tolist() == [True, True]
    assert depth_buffer_visible(np.zeros((0, 2)), np.zeros(0), 100, 80).size == 0


def test_project_points_with_occlusion() -> None:
    pts = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 9.0], [0.0, 0.0, -1.0]])
    proj = project_points(CAM, pts, ProjectionConfig(occlusion=True))
    assert proj.visible.tolist() == [True, False, False]
    assert proj.in_image.tolist() == [True, True, False]
