"""Cloud fusion on hand-made scenes (Eq. 2, Eq. 3, clustering, occlusion, outputs)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from fusion_scenes import (
    BUILDING,
    PERSON,
    ROAD,
    TAX,
    VEGETATION,
    C,
    camera,
    detections,
    fused_only,
    gradient_scores,
    one_hot,
    pixel_points,
    uniform_image,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.fusion import (
    CameraObservation,
    CloudFusionConfig,
    FusedCloud,
    FusionInputError,
    Modality,
    PointView,
)

CAM = camera()  # 100 x 80, f = 100, principal point (49.5, 39.5)


def view(points: np.ndarray, **obs: Any) -> PointView:
    return PointView("rgb", CAM, points, CameraObservation(0, **obs))


def fuse(lidar: np.ndarray, views: list[PointView], **cfg: Any) -> FusedCloud:
    return fused_only(lidar, views, CloudFusionConfig(**cfg), TAX)


def test_equation_2_inside_and_lidar_outside_the_fov() -> None:
    pts = np.vstack(
        [
            pixel_points(CAM, [[24.25, 10.5]], [8.0]),  # in view
            [[0.0, 0.0, -5.0]],  # behind the camera
            [[50.0, 0.0, 5.0]],  # beside the image
        ]
    )
    lidar = one_hot(VEGETATION, 3, 0.9)
    out = fuse(lidar, [view(pts, scores=gradient_scores(CAM))], w_img=0.7)
    c_img = np.zeros(C)
    c_img[BUILDING] = 0.2 + 0.006 * 24.25
    c_img[ROAD] = 1.0 - c_img[BUILDING]
    np.testing.assert_allclose(out.scores[0], 0.3 * lidar[0] + 0.7 * c_img, atol=1e-6)
    np.testing.assert_array_equal(out.scores[1:], lidar[1:])
    assert out.in_fov.tolist() == [True, False, False]
    assert out.modalities.tolist() == [Modality.LIDAR | Modality.RGB_SEG, 1, 1]
    assert out.labels.tolist() == [ROAD, VEGETATION, VEGETATION]
    np.testing.assert_array_equal(out.colors, TAX.colors[[ROAD, VEGETATION, VEGETATION]])
    expected_entropy = -sum(p * math.log(p) for p in out.scores[1] if p > 0) / math.log(C)
    assert out.entropy[1] == pytest.approx(expected_entropy, abs=1e-6)


def test_w_img_one_replaces_the_lidar_and_clears_its_bit() -> None:
    pts = pixel_points(CAM, [[10.0, 10.0]], [5.0])
    out = fuse(one_hot(VEGETATION), [view(pts, scores=uniform_image(CAM, BUILDING))], w_img=1.0)
    np.testing.assert_allclose(out.scores[0], one_hot(BUILDING)[0], atol=1e-7)
    assert out.modalities.tolist() == [Modality.RGB_SEG]


def test_equation_3_at_the_box_centre_and_edge() -> None:
    # Box (40, 20)-(60, 60): centre (50, 40), sigma (10, 20).
    pts = pixel_points(CAM, [[50.0, 40.0], [60.0, 40.0], [70.0, 40.0]], [6.0, 6.0, 6.0])
    lidar = one_hot(BUILDING, 3, 0.8)
    dets = detections([[40, 20, 60, 60]], [PERSON], [0.9])
    out = fuse(lidar, [view(pts, detections=dets)], use_clustering=False)
    e = np.eye(C)[PERSON]
    np.testing.assert_allclose(out.scores[0], 0.1 * lidar[0] + 0.9 * e, atol=1e-6)
    w = 0.9 * math.exp(-0.5)
    np.testing.assert_allclose(out.scores[1], (1 - w) * lidar[1] + w * e, atol=1e-6)
    np.testing.assert_array_equal(out.scores[2], lidar[2])
    assert out.labels.tolist() == [PERSON, PERSON, BUILDING]
    assert out.modalities.tolist() == [Modality.LIDAR | Modality.RGB_DET] * 2 + [Modality.LIDAR]
    assert not out.in_fov.any()  # detections alone do not make a segmentation FoV


def person_and_wall() -> tuple[np.ndarray, int]:
    """A 5x5 person at 5 m in the box centre and 24 wall points at 10 m around it."""
    person_uv = [[45.0 + 2 * i, 30.0 + 5 * j] for i in range(5) for j in range(5)]
    wall_uv = [
        [u, v] for u in (32.0, 34.0, 66.0, 68.0) for v in (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    ]
    pts = np.vstack(
        [pixel_points(CAM, person_uv, [5.0] * 25), pixel_points(CAM, wall_uv, [10.0] * 24)]
    )
    return pts, 25


def test_clustering_keeps_the_wall_behind_a_person_unpainted() -> None:
    pts, n_person = person_and_wall()
    lidar = one_hot(BUILDING, len(pts), 0.6)
    dets = detections([[30, 5, 70, 65]], [PERSON], [0.95])
    on = fuse(lidar, [view(pts, detections=dets)])
    off = fuse(lidar, [view(pts, detections=dets)], use_clustering=False)
    assert (on.labels[:n_person] == PERSON).all()
    assert (on.labels[n_person:] == BUILDING).all()  # no background false positives
    np.testing.assert_array_equal(on.scores[n_person:], lidar[n_person:])
    assert (off.labels[n_person:] == PERSON).sum() == 24  # the paper's Fig. 7 (b)


def test_the_paper_rule_paints_each_clusters_nearest_quarter() -> None:
    # The wall recedes from 10.0 to 11.15 m (one cluster): the literal rule keeps its own
    # nearest floor(0.25 * 23) + 1 = 6 points, the default keeps none of it.
    pts, n_person = person_and_wall()
    pts[n_person:] *= np.linspace(1.0, 1.115, len(pts) - n_person)[:, None]
    lidar = one_hot(BUILDING, len(pts), 0.6)
    dets = detections([[30, 5, 70, 65]], [PERSON], [0.95])
    nearest = fuse(lidar, [view(pts, detections=dets)])
    paper = fuse(lidar, [view(pts, detections=dets)], cluster_rule="per_cluster")
    assert (nearest.labels[n_person:] == PERSON).sum() == 0
    assert (paper.labels[n_person:] == PERSON).sum() == 6
    assert (paper.labels[:n_person] == PERSON).all()  # all at 5 m: their quantile depth


def test_zbuffer_keeps_seg_off_points_hidden_behind_a_person() -> None:
    # The LiDAR, offset from the camera, saw a wall point that projects onto the person.
    pts = pixel_points(CAM, [[50.0, 40.0], [50.0, 40.0], [80.0, 40.0]], [5.0, 12.0, 12.0])
    scores = uniform_image(CAM, PERSON)
    lidar = one_hot(BUILDING, 3, 0.9)
    out = fuse(lidar, [view(pts, scores=scores)], occlusion="zbuffer")
    assert out.labels.tolist() == [PERSON, BUILDING, PERSON]
    np.testing.assert_array_equal(out.scores[1], lidar[1])
    assert out.in_fov.tolist() == [True, True, True]  # in the image, but hidden
    paper = fuse(lidar, [view(pts, scores=scores)], occlusion="none")
    assert paper.labels.tolist() == [PERSON, PERSON, PERSON]


def test_depth_image_hides_points_behind_the_measured_surface() -> None:
    depth = np.full((CAM.height, CAM.width), np.nan, dtype=np.float32)
    depth[30:50, 40:60] = 5.0  # a person the LiDAR did not hit
    pts = pixel_points(CAM, [[50.0, 40.0], [50.0, 40.0], [70.0, 40.0]], [12.0, 5.1, 12.0])
    scores = uniform_image(CAM, PERSON)
    lidar = one_hot(BUILDING, 3, 0.9)
    out = fuse(lidar, [view(pts, scores=scores, depth=depth)], occlusion="depth")
    assert out.labels.tolist() == [BUILDING, PERSON, PERSON]
    zb = fuse(lidar, [view(pts, scores=scores, depth=depth)], occlusion="zbuffer")
    assert zb.labels[0] == BUILDING  # here the z-buffer sees the 5.1 m point in front


def test_rgb_and_thermal_boxes_combine() -> None:
    pts = pixel_points(CAM, [[50.0, 40.0]], [6.0])
    lidar = one_hot(BUILDING, 1, 1.0)
    rgb = view(pts, detections=detections([[40, 30, 60, 50]], [PERSON], [0.5]))
    thermal = PointView(
        "thermal",
        CAM,
        pts,
        CameraObservation(0, detections=detections([[40, 30, 60, 50]], [PERSON], [0.6])),
    )
    out = fuse(lidar, [rgb, thermal])
    w = 1 - 0.5 * 0.4
    assert out.scores[0, PERSON] == pytest.approx(w, abs=1e-6)
    assert out.modalities[0] == Modality.LIDAR | Modality.RGB_DET | Modality.THERMAL_DET


def test_invalid_points_are_unlabeled() -> None:
    pts = pixel_points(CAM, [[50.0, 40.0]], [6.0])
    out = fused_only(
        one_hot(ROAD, 2),
        [view(pts, scores=uniform_image(CAM, BUILDING))],
        CloudFusionConfig(),
        TAX,
        valid=np.array([False, True]),
        stamp_ns=7,
        frame_id="lidar",
    )
    assert out.labels.tolist() == [TAX.unlabeled_id, BUILDING]
    assert out.modalities.tolist() == [0, Modality.LIDAR | Modality.RGB_SEG]
    assert out.colors[0].tolist() == [0, 0, 0]
    assert (out.stamp_ns, out.frame_id, out.num_points) == (7, "lidar", 2)


def test_input_errors() -> None:
    pts = pixel_points(CAM, [[50.0, 40.0]], [6.0])
    with pytest.raises(FusionInputError, match=r"LiDAR scores must be \(N, 15\)"):
        fuse(np.zeros((1, 3), np.float32), [view(pts)])
    with pytest.raises(FusionInputError, match=r"needs \(2, 3\), one row per valid point"):
        fuse(one_hot(ROAD, 2), [view(pts)])
    with pytest.raises(FusionInputError, match="the rgb scores has shape"):
        fuse(one_hot(ROAD), [view(pts, scores=np.zeros((8, 10, C), np.float32))])
    with pytest.raises(FusionInputError, match="the rgb depth image has shape"):
        fuse(one_hot(ROAD), [view(pts, depth=np.zeros((8, 10), np.float32))])
    with pytest.raises(FusionInputError, match=r"the valid mask must be \(1,\)"):
        fused_only(one_hot(ROAD), [], CloudFusionConfig(), TAX, valid=np.ones(2, bool))


@settings(max_examples=25, deadline=None)
@given(
    st.integers(1, 40),
    st.floats(0.0, 1.0),
    st.lists(
        st.tuples(
            st.floats(0, 90),
            st.floats(0, 70),
            st.floats(2, 40),
            st.floats(2, 40),
            st.integers(0, C - 1),
            st.floats(0.05, 1.0),
        ),
        max_size=4,
    ),
    st.sampled_from(["none", "zbuffer", "both"]),
)
def test_fused_scores_stay_distributions(
    n: int,
    w_img: float,
    boxes: list[tuple[float, float, float, float, int, float]],
    occlusion: str,
) -> None:
    rng = np.random.default_rng(n)
    uv = np.column_stack([rng.uniform(-20, 120, n), rng.uniform(-20, 100, n)])
    pts = pixel_points(CAM, uv.tolist(), rng.uniform(1, 30, n).tolist())
    lidar = rng.dirichlet(np.ones(C), n).astype(np.float32)
    seg = rng.dirichlet(np.ones(C), (CAM.height, CAM.width)).astype(np.float32)
    dets = detections(
        [[b[0], b[1], b[0] + b[2], b[1] + b[3]] for b in boxes],
        [b[4] for b in boxes],
        [b[5] for b in boxes],
    )
    out = fuse(lidar, [view(pts, scores=seg, detections=dets)], w_img=w_img, occlusion=occlusion)
    np.testing.assert_allclose(out.scores.sum(axis=1), 1.0, atol=1e-5)
    assert (out.scores >= 0).all() and out.scores.dtype == np.float32
    assert out.labels.tolist() == out.scores.argmax(axis=1).tolist()
    assert ((out.entropy >= 0) & (out.entropy <= 1)).all()
    lidar_only = fuse(lidar, [view(pts, scores=seg)], w_img=0.0)
    np.testing.assert_allclose(lidar_only.scores, lidar, atol=1e-6)


def test_config_replace_keeps_validation() -> None:
    with pytest.raises(Exception, match=r"fusion\.cloud\.w_img must lie in \[0, 1\]"):
        dataclasses.replace(CloudFusionConfig(), w_img=1.5)
