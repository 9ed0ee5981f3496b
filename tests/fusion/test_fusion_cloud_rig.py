"""Cloud fusion with several cameras: the least-entropy rule and the per-camera hits."""

from __future__ import annotations

import numpy as np
from fusion_scenes import (
    BUILDING,
    ROAD,
    TAX,
    VEGETATION,
    C,
    camera,
    fused_only,
    one_hot,
    pixel_points,
)

from semfuse_cli.fusion import CameraObservation, CloudFusionConfig, PointView
from semfuse_cli.fusion.cloud_points import least_entropy_views

CAM = camera()  # 100 x 80


def _image(probs: dict[int, float]) -> np.ndarray:
    scores = np.zeros((CAM.height, CAM.width, C), dtype=np.float32)
    for cls, p in probs.items():
        scores[..., cls] = p
    return scores


def test_a_point_two_cameras_see_takes_the_more_certain_camera() -> None:
    pts = np.vstack(
        [
            pixel_points(CAM, [[20.0, 20.0]], [6.0]),  # both cameras
            pixel_points(CAM, [[60.0, 30.0]], [6.0]),  # both cameras
            [[0.0, 0.0, -5.0]],  # neither
        ]
    )
    vague = _image({BUILDING: 0.55, ROAD: 0.45})
    sure = _image({ROAD: 0.95, BUILDING: 0.05})
    views = [
        PointView("rgb", CAM, pts, CameraObservation(0, scores=vague), name="left"),
        PointView("rgb", CAM, pts, CameraObservation(0, scores=sure), name="right"),
    ]
    lidar = one_hot(VEGETATION, 3, 0.9)
    out = fused_only(lidar, views, CloudFusionConfig(w_img=0.5), TAX)
    expected = 0.5 * lidar[0] + 0.5 * sure[0, 0]
    np.testing.assert_allclose(out.scores[0], expected, atol=1e-6)
    assert out.labels.tolist()[:2] == [ROAD, ROAD]
    assert out.in_fov.tolist() == [True, True, False]
    assert set(out.cameras) == {"left", "right"}
    assert out.cameras["left"].in_image.tolist() == [0, 1]
    assert out.cameras["right"].visible.tolist() == [0, 1]
    # The order of the cameras does not matter; one camera alone is Eq. 2 with it.
    swapped = fused_only(lidar, views[::-1], CloudFusionConfig(w_img=0.5), TAX)
    np.testing.assert_array_equal(swapped.scores, out.scores)
    alone = fused_only(lidar, views[:1], CloudFusionConfig(w_img=0.5), TAX)
    np.testing.assert_allclose(alone.scores[0], 0.5 * lidar[0] + 0.5 * vague[0, 0], atol=1e-6)


def test_least_entropy_views_keeps_the_first_camera_on_a_tie() -> None:
    a = np.array([[0.5, 0.5], [0.9, 0.1]], dtype=np.float32)
    b = np.array([[0.5, 0.5], [0.2, 0.8], [0.6, 0.4]], dtype=np.float32)
    visible, scores = least_entropy_views([(np.array([1, 3]), a), (np.array([1, 3, 4]), b)], 6)
    assert visible.tolist() == [1, 3, 4]
    np.testing.assert_array_equal(scores, [a[0], a[1], b[2]])
