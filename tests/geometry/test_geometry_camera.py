"""Camera models: hand-computed and OpenCV reference projections, round trips, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from semfuse_cli.frames import CameraInfo
from semfuse_cli.geometry import CameraModel, CameraModelError, Distortion

K = np.array([[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])
COEFFS = {
    "plumb_bob": [0.12, -0.25, 0.001, -0.002, 0.08],
    "rational_polynomial": [0.3, -0.1, 0.001, -0.002, 0.02, 0.2, -0.05, 0.01],
    "equidistant": [0.05, -0.01, 0.002, -0.001],
}


def info(
    model: str,
    d: list[float],
    k: np.ndarray = K,
    p: np.ndarray | None = None,
    r: np.ndarray | None = None,
) -> CameraInfo:
    proj = np.hstack([k, np.zeros((3, 1))]) if p is None else p
    return CameraInfo(
        0, "cam", 640, 480, model, k, np.asarray(d, float), np.eye(3) if r is None else r, proj
    )


def points(n: int = 300, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n), rng.uniform(2.0, 6.0, n)]
    )


def test_pinhole_hand_computed() -> None:
    cam = CameraModel.from_camera_info(info("plumb_bob", [0.0] * 5))
    assert cam.distortion.model == "none"
    uv, z = cam.project([[1.0, -0.5, 2.0]])
    np.testing.assert_allclose(uv, [[320 + 600 * 0.5, 240 - 610 * 0.25]])
    np.testing.assert_allclose(z, [2.0])
    np.testing.assert_allclose(cam.unproject_depth(uv, z), [[1.0, -0.5, 2.0]])
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (600.0, 610.0, 320.0, 240.0)


def test_skew_is_applied() -> None:
    k = K.copy()
    k[0, 1] = 2.0
    cam = CameraModel.from_camera_info(info("none", [], k=k))
    uv, _ = cam.project([[0.0, 1.0, 1.0]])
    np.testing.assert_allclose(uv, [[322.0, 850.0]])
    np.testing.assert_allclose(cam.unproject_depth(uv, [1.0]), [[0.0, 1.0, 1.0]], atol=1e-12)


@pytest.mark.parametrize("model", ["plumb_bob", "rational_polynomial"])
def test_matches_opencv_project_points(model: str) -> None:
    cam = CameraModel.from_camera_info(info(model, COEFFS[model]))
    p = points()
    ref, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, np.asarray(COEFFS[model]))
    np.testing.assert_allclose(cam.project(p)[0], ref.reshape(-1, 2), atol=1e-9)


def test_equidistant_matches_opencv_fisheye() -> None:
    d = np.asarray(COEFFS["equidistant"])
    cam = CameraModel.from_camera_info(info("equidistant", list(d)))
    p = points()
    ref, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, d)
    np.testing.assert_allclose(cam.project(p)[0], ref.reshape(-1, 2), atol=1e-9)
    # The fisheye model also projects points beside and behind the image plane.
    uv, z = cam.project([[1.0, 0.0, 0.0]])
    assert np.all(np.isfinite(uv)) and z[0] == 0.0


def test_behind_camera_is_nan_for_pinhole() -> None:
    cam = CameraModel.from_camera_info(info("plumb_bob", COEFFS["plumb_bob"]))
    uv, z = cam.project([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    assert np.isnan(uv).all() and z.tolist() == [-1.0, 0.0]


def _monotone(dist: Distortion, r_max: float) -> bool:
    """The radial map must be increasing up to r_max for an inverse to exist."""
    r = np.linspace(0.0, r_max, 400)
    pts = np.column_stack([r, r * 0.5, np.ones_like(r)])
    xd, yd = dist.distort(pts)
    return bool(np.all(np.diff(np.hypot(xd, yd)) > 0))


coef = st.floats(-0.3, 0.3)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(["none", "plumb_bob", "rational_polynomial", "equidistant"]),
    st.lists(coef, min_size=8, max_size=8),
    st.integers(0, 10_000),
)
def test_project_unproject_round_trip(model: str, raw: list[float], seed: int) -> None:
    n = {"none": 0, "plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}[model]
    d = [c * 0.05 if i in (2, 3) and model != "equidistant" else c for i, c in enumerate(raw[:n])]
    cam = CameraModel.from_camera_info(info(model, d))
    assume(_monotone(cam.distortion, 1.2))
    p = points(60, seed)
    p = p[np.hypot(p[:, 0], p[:, 1]) / p[:, 2] < 0.75]
    uv, z = cam.project(p)
    # point -> pixel -> point
    np.testing.assert_allclose(cam.unproject_depth(uv, z), p, atol=1e-7)
    rays = cam.unproject(uv)
    np.testing.assert_allclose(rays, p / np.linalg.norm(p, axis=1, keepdims=True), atol=1e-9)
    # pixel -> ray -> pixel
    back, _ = cam.project(rays * 3.0)
    np.testing.assert_allclose(back, uv, atol=1e-6)


def test_unproject_outside_invertible_region_is_nan() -> None:
    # Strong barrel distortion folds over beyond r ~ 1.1; far pixels have no inverse.
    cam = CameraModel.from_camera_info(info("plumb_bob", [-0.4, 0.0, 0.0, 0.0, 0.0]))
    rays = cam.unproject([[320.0, 240.0], [320.0 + 600 * 5.0, 240.0]])
    np.testing.assert_allclose(rays[0], [0, 0, 1])
    assert np.isnan(rays[1]).all()


def test_rectified_uses_p_and_r_and_stereo_offset() -> None:
    p = np.array([[500.0, 0.0, 300.0, -500.0 * 0.1], [0.0, 500.0, 200.0, 0.0], [0, 0, 1, 0]])
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cam = CameraModel.from_camera_info(
        info("plumb_bob", COEFFS["plumb_bob"], p=p, r=r), rectified=True
    )
    assert cam.distortion.model == "none"
    point = np.array([[0.2, 0.4, 2.0]])
    # Rectified frame: R @ X = (-0.4, 0.2, 2.0), then shifted by the baseline -0.1 m.
    uv, z = cam.project(point)
    np.testing.assert_allclose(uv, [[300 + 500 * (-0.5 / 2.0), 200 + 500 * 0.1]])
    np.testing.assert_allclose(cam.unproject_depth(uv, z), point, atol=1e-12)
    zero_r = CameraModel.from_camera_info(info("none", [], p=p, r=np.zeros((3, 3))), True)
    np.testing.assert_allclose(zero_r.rotation, np.eye(3))


@pytest.mark.parametrize(
    ("model", "d", "k", "match"),
    [
        ("kannala_brandt8", [0.0], K, "not supported; semfuse handles"),
        ("plumb_bob", [0.1, 0, 0, 0, 0, 0.3], K, "non-zero extra terms"),
        ("plumb_bob", [np.nan], K, "not finite"),
        ("plumb_bob", [0.0] * 5, np.zeros((3, 3)), "not calibrated"),
    ],
)
def test_camera_model_errors(model: str, d: list[float], k: np.ndarray, match: str) -> None:
    with pytest.raises(CameraModelError, match=match):
        CameraModel.from_camera_info(info(model, d, k=k))


def test_bad_image_size_and_padding() -> None:
    bad = CameraInfo(0, "cam", 0, 480, "plumb_bob", K, np.zeros(5), np.eye(3), np.zeros((3, 4)))
    with pytest.raises(CameraModelError, match="image size 0x480"):
        CameraModel.from_camera_info(bad)
    short = Distortion.from_ros("plumb_bob", [0.1, 0.2])
    assert short.coeffs.tolist() == [0.1, 0.2, 0.0, 0.0, 0.0]
    long_zero = Distortion.from_ros("rational_polynomial", [0.1] + [0.0] * 13)
    assert long_zero.coeffs.size == 8
    assert Distortion.from_ros("fisheye", [0.1, 0, 0, 0]).model == "equidistant"


def test_far_off_axis_points_do_not_fold_into_the_image() -> None:
    # A D455-like polynomial turns back at normalized radius ~1.6: a point 63 deg off axis
    # (radius 2) would land inside the image without the limit.
    d = [-0.055, 0.065, 0.0005, -0.0004, -0.021]
    cam = CameraModel.from_camera_info(info("plumb_bob", d))
    assert 1.5 < cam.distortion.limit < 1.7
    uv, _ = cam.project([[2.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    assert np.isnan(uv[0]).all() and np.isfinite(uv[1]).all()
    fisheye = Distortion.from_ros("equidistant", [0.0, 0.0, 0.0, -0.02])
    assert 1.0 < fisheye.limit < np.pi
    assert Distortion.from_ros("plumb_bob", [0.1, 0.0, 0.0, 0.0, 0.0]).limit == np.inf
