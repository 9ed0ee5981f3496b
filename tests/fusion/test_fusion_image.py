"""Image fusion on hand-made frames: Eq. 4 smoothing, Eq. 5 detections, thermal mapping."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from fusion_scenes import (
    BUILDING,
    CAR,
    MS,
    PERSON,
    T0,
    TAX,
    VEGETATION,
    C,
    camera,
    detections,
    one_hot,
    quat_pose,
    static_rig,
    uniform_image,
)

from semfuse_cli.frames import DepthFrame, ImageFrame
from semfuse_cli.fusion import (
    FusionConfigError,
    FusionInputError,
    ImageFuser,
    ImageFusionConfig,
    ImageObservation,
    ImageRig,
    Modality,
    overlay_labels,
)
from semfuse_cli.fusion.detections import validated_boxes
from semfuse_cli.sync import SyncedImage

CAM = camera()  # 100 x 80, f = 100
EYE = np.eye(4)


def plane(depth: float) -> np.ndarray:
    return np.full((CAM.height, CAM.width), depth, dtype=np.float32)


def obs(
    scores: np.ndarray,
    stamp_ms: int = 0,
    depth: np.ndarray | None = None,
    pose: np.ndarray | None = EYE,
    **kw: Any,
) -> ImageObservation:
    return ImageObservation(T0 + stamp_ms * MS, scores, depth, pose, **kw)


def fuser(**cfg: Any) -> ImageFuser:
    return ImageFuser(ImageFusionConfig(**cfg), TAX, CAM, camera(frame_id="thermal"))


def test_equation_4_hand_computed() -> None:
    s1 = uniform_image(CAM, BUILDING, 0.6)
    s2 = np.ascontiguousarray(np.broadcast_to(one_hot(PERSON, 1, 0.5)[0], s1.shape))
    s2[:, :, BUILDING] = 0.3
    s2[:, :, [k for k in range(C) if k not in (PERSON, BUILDING)]] = 0.2 / 13
    alpha = TAX.smoothing_alpha.astype(np.float64)
    assert alpha[PERSON] == pytest.approx(0.8) and alpha[BUILDING] == pytest.approx(0.3)
    expected = alpha * s2[0, 0] + (1 - alpha) * s1[0, 0]  # Eq. 4, the fused t-1 is s1
    for normalize, want in ((False, expected), (True, expected / expected.sum())):
        f = fuser(normalize=normalize)
        first = f.fuse(obs(s1, 0, plane(5.0)))
        np.testing.assert_allclose(first.scores, s1, atol=1e-7)
        assert (first.modalities == Modality.RGB_SEG).all()
        second = f.fuse(obs(s2, 33, plane(5.0)))
        np.testing.assert_allclose(second.scores[10, 10], want, atol=1e-6)
        assert (second.modalities == Modality.RGB_SEG | Modality.TEMPORAL).all()
    # Building led with 0.6. One frame of person 0.5 gives person 0.8*0.5 + 0.2*0.4/14 =
    # 0.406 against building 0.3*0.3 + 0.7*0.6 = 0.51; the second such frame flips it.
    assert second.labels[0, 0] == BUILDING
    third = f.fuse(obs(s2, 66, plane(5.0)))
    assert third.labels[0, 0] == PERSON


def test_no_smoothing_without_state_pose_or_in_order_stamps() -> None:
    s1, s2 = uniform_image(CAM, BUILDING, 0.9), uniform_image(CAM, VEGETATION, 0.9)
    for second in (
        obs(s2, 33, plane(5.0), pose=None),  # no pose now
        obs(s2, 33, None),  # no depth now
        obs(s2, 600, plane(5.0)),  # beyond max_gap_ns (0.5 s)
        obs(s2, -33, plane(5.0)),  # out of order
    ):
        f = fuser()
        f.fuse(obs(s1, 0, plane(5.0)))
        out = f.fuse(second)
        np.testing.assert_allclose(out.scores, s2, atol=1e-7)
    f = fuser()
    f.fuse(obs(s1, 0, plane(5.0)))
    f.reset()
    np.testing.assert_allclose(f.fuse(obs(s2, 33, plane(5.0))).scores, s2, atol=1e-7)
    off = fuser(temporal_smoothing=False)
    off.fuse(obs(s1, 0, plane(5.0)))
    np.testing.assert_allclose(off.fuse(obs(s2, 33, plane(5.0))).scores, s2, atol=1e-7)


def test_a_moving_person_leaves_no_trail() -> None:
    background = uniform_image(CAM, BUILDING, 0.9)
    f = fuser()
    for step, cols in enumerate((slice(20, 40), slice(40, 60), slice(60, 80))):
        scores = background.copy()
        scores[30:60, cols] = one_hot(PERSON, 1, 0.9)[0]
        depth = plane(10.0)
        depth[30:60, cols] = 3.0
        out = f.fuse(obs(scores, 33 * step, depth))
        assert (out.labels[30:60, cols] == PERSON).all()
        assert (out.labels[30:60, : cols.start] == BUILDING).all()
    # Where the person stood one frame ago, the pixels are disoccluded: the CNN alone.
    np.testing.assert_allclose(out.scores[30:60, 40:60], background[30:60, 40:60], atol=1e-6)
    assert not (out.modalities[30:60, 40:80] & Modality.TEMPORAL).any()


def test_equation_5_rgb_box_weights() -> None:
    # Box (40, 20)-(60, 60): centre (50, 40), sigma (10, 20); no depth: the whole box.
    base = uniform_image(CAM, BUILDING, 0.8)
    dets = detections([[40, 20, 60, 60]], [PERSON], [0.9])
    out = fuser().fuse(obs(base, 0, None, rgb_detections=dets))
    e = np.eye(C)[PERSON]
    np.testing.assert_allclose(out.scores[40, 50], 0.1 * base[0, 0] + 0.9 * e, atol=1e-6)
    w = 0.9 * math.exp(-0.5)
    np.testing.assert_allclose(out.scores[40, 60], (1 - w) * base[0, 0] + w * e, atol=1e-6)
    np.testing.assert_array_equal(out.scores[40, 61], base[0, 0])
    w_corner = 0.9 * math.exp(-1.0)
    assert out.scores[20, 40, PERSON] == pytest.approx(w_corner + (1 - w_corner) * 0.2 / 14)
    assert out.modalities[40, 50] == Modality.RGB_SEG | Modality.RGB_DET
    assert out.modalities[40, 61] == Modality.RGB_SEG
    assert out.entropy[40, 61] > out.entropy[40, 50]
    assert out.entropy is out.entropy  # computed on first access, then kept


def test_image_clustering_keeps_the_background_in_a_box() -> None:
    base = uniform_image(CAM, BUILDING, 0.7)
    depth = plane(10.0)
    depth[28:53, 44:57] = 5.0  # the person: 325 of the box's 651 pixels
    dets = detections([[40, 25, 60, 55]], [PERSON], [0.95])
    on = fuser().fuse(obs(base, 0, depth, rgb_detections=dets))
    off = fuser(use_clustering=False).fuse(obs(base, 0, depth, rgb_detections=dets))
    box = np.zeros((80, 100), bool)
    box[25:56, 40:61] = True
    person = depth == 5.0
    assert (on.labels[person] == PERSON).all()
    assert (on.labels[box & ~person] == BUILDING).all()
    assert (off.labels[box & ~person] == PERSON).sum() > 100


def test_thermal_boxes_through_the_depth() -> None:
    # The thermal camera has the same intrinsics, 0.1 m to the right: at 5 m depth an RGB
    # pixel u sees thermal pixel u - 2.
    t_thermal_rgb = np.eye(4)
    t_thermal_rgb[0, 3] = -0.1
    base = uniform_image(CAM, BUILDING, 0.8)
    dets = detections([[40, 20, 60, 60]], [CAR], [0.7])
    out = fuser().fuse(
        obs(base, 0, plane(5.0), thermal_detections=dets, t_thermal_rgb=t_thermal_rgb)
    )
    e = np.eye(C)[CAR]
    np.testing.assert_allclose(out.scores[40, 52], 0.3 * base[0, 0] + 0.7 * e, atol=1e-5)
    w = 0.7 * math.exp(-0.5)
    np.testing.assert_allclose(out.scores[40, 62], (1 - w) * base[0, 0] + w * e, atol=1e-5)
    np.testing.assert_array_equal(out.scores[40, 63], base[0, 0])
    np.testing.assert_array_equal(out.scores[40, 41], base[0, 0])
    assert out.modalities[40, 52] == Modality.RGB_SEG | Modality.THERMAL_DET
    # Without the camera transform or without depth the thermal boxes cannot be placed.
    for o in (
        obs(base, 0, plane(5.0), thermal_detections=dets),
        obs(base, 0, None, thermal_detections=dets, t_thermal_rgb=t_thermal_rgb),
    ):
        np.testing.assert_array_equal(fuser().fuse(o).scores, base)


def test_input_and_config_errors() -> None:
    with pytest.raises(FusionInputError, match=r"RGB scores have shape \(8, 10, 15\)"):
        fuser().fuse(obs(np.zeros((8, 10, C), np.float32)))
    with pytest.raises(FusionInputError, match="use the depth aligned to the colour image"):
        fuser().fuse(obs(uniform_image(CAM, BUILDING), depth=np.ones((8, 10), np.float32)))
    with pytest.raises(FusionInputError, match=r"t_world_camera must be a finite \(4, 4\)"):
        fuser().fuse(obs(uniform_image(CAM, BUILDING), pose=np.eye(3)))
    with pytest.raises(FusionConfigError, match=r"fusion\.image\.alpha\.persn: no such class"):
        fuser(alpha={"persn": 0.9})
    f = fuser(alpha={"person": 0.95})
    assert f.alpha[PERSON] == pytest.approx(0.95) and f.alpha[BUILDING] == pytest.approx(0.3)


def test_overlay() -> None:
    labels = np.array([[PERSON, TAX.unlabeled_id]], dtype=np.uint8)
    rgb = np.array([[[100, 100, 100], [10, 20, 30]]], dtype=np.uint8)
    out = overlay_labels(rgb, labels, TAX, 0.5)
    expected = np.round(0.5 * np.array([100, 100, 100]) + 0.5 * TAX.colors[PERSON])
    np.testing.assert_allclose(out[0, 0], expected, atol=1)
    assert out[0, 1].tolist() == [10, 20, 30]
    grey = overlay_labels(rgb[:, :, 0], labels, TAX, 1.0)
    assert grey[0, 0].tolist() == TAX.colors[PERSON].tolist()
    with pytest.raises(FusionInputError, match="overlay the labels on their own frame"):
        overlay_labels(rgb, labels[:, :1], TAX)
    with pytest.raises(FusionInputError, match=r"opacity must lie in \[0, 1\]"):
        overlay_labels(rgb, labels, TAX, 1.5)
    fused = fuser().fuse(obs(uniform_image(CAM, BUILDING)))
    assert fused.overlay(np.zeros((80, 100, 3), np.uint8), TAX).shape == (80, 100, 3)
    assert (fused.colors(TAX) == TAX.colors[BUILDING]).all()
    assert (fused.height, fused.width) == (80, 100)


def test_image_rig_poses() -> None:
    traj, tf = static_rig(("cam", "thermal"), (0.0, 0.1))
    rig = ImageRig(traj, tf, "cam", "thermal")
    t_rgb, t_th = T0 + 300 * MS, T0 + 350 * MS
    synced = SyncedImage(
        ImageFrame(t_rgb, "cam", np.zeros((80, 100, 3), np.uint8), "rgb8", "rgb8"),
        depth=DepthFrame(t_rgb, "cam", plane(4.0)),
        thermal=ImageFrame(t_th, "thermal", np.zeros((80, 100), np.uint16), "mono16", "mono16"),
        pose=traj.pose_at(t_rgb),
    )
    o = rig.observation(synced, uniform_image(CAM, BUILDING))
    t_base_cam = tf.lookup("base_link", "cam")
    assert o.t_world_camera is not None and o.t_thermal_rgb is not None
    np.testing.assert_allclose(o.t_world_camera, traj.pose_at(t_rgb) @ t_base_cam)
    # The thermal camera is 0.1 m to the base's left (= -x in the optical frame) and the
    # platform flies 0.1 m forward (= +z) in the 50 ms between the two images.
    np.testing.assert_allclose(o.t_thermal_rgb[:3, 3], [0.1, 0.0, -0.1], atol=1e-9)
    assert o.depth is not None and o.stamp_ns == t_rgb


@pytest.mark.parametrize("model", ["none", "plumb_bob"])
def test_thermal_regions_from_the_fast_grid_equal_the_exact_ones(model: str) -> None:
    # The coarse grid that finds each box's RGB region goes through OpenCV in float32 (a
    # lens table with distortion); the pixels and weights come from the exact model, so
    # the pairs equal those of the exact coarse grid.
    d = (-0.2, 0.05, 0.001, -0.002, 0.0) if model == "plumb_bob" else ()
    thermal = camera(120, 90, 110.0, frame_id="thermal", model=model, d=d)
    f = ImageFuser(ImageFusionConfig(), TAX, CAM, thermal)
    projector = f.thermal
    assert projector is not None
    depth = plane(6.0)
    depth[20:60, 30:55] = 3.0  # a person before a wall
    depth[:10] = np.nan  # sky
    t_thermal_rgb = quat_pose([-0.12, 0.03, 0.05], [0.01, -0.02, 0.005, 0.9997])
    dets = detections(
        [[20, 15, 60, 70], [50, 5, 110, 40], [5, 50, 20, 85]], [PERSON] * 3, [0.9] * 3
    )
    boxes = validated_boxes(dets, C, "thermal")
    fast = projector.pairs(boxes, depth, t_thermal_rgb, f.config)
    assert fast[0].size > 1000 and len(np.unique(fast[0])) < fast[0].size  # overlapping boxes
    cover, m = projector._cover, projector.margin
    assert cover is not None and cover[0] < 5 - m and cover[2] > 110 + m  # the fast path ran
    projector._cover = None  # the exact model for the grid too
    exact = projector.pairs(boxes, depth, t_thermal_rgb, f.config)
    for a, b in zip(fast, exact, strict=True):
        np.testing.assert_array_equal(a, b)


def test_input_labels_are_the_segmentation_alone() -> None:
    """Asked for, the fuser returns the argmax of the input scores (what the RGB
    segmentation video shows), not of the smoothed and box-fused result."""
    rng = np.random.default_rng(7)
    f = fuser()
    first = rng.random((CAM.height, CAM.width, C), dtype=np.float32)
    f.fuse(obs(first / first.sum(axis=2, keepdims=True), 0, plane(10.0)))
    second = rng.random((CAM.height, CAM.width, C), dtype=np.float32)
    second /= second.sum(axis=2, keepdims=True)
    dets = detections([[10, 10, 60, 50]], [PERSON], [0.95])
    out = f.fuse(obs(second, 33, plane(10.0), rgb_detections=dets), input_labels=True)
    assert out.input_labels is not None and out.input_labels.dtype == np.uint8
    np.testing.assert_array_equal(out.input_labels, second.argmax(axis=2))
    assert (out.labels != out.input_labels).mean() > 0.2  # smoothing and the box did change
    assert fuser().fuse(obs(second, 0, plane(10.0))).input_labels is None
