"""The backward warp between frames: motion, disocclusions, missing depth, the lens table."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from fusion_scenes import camera, quat_pose
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.frames import CameraInfo
from semfuse_cli.fusion import FusionInputError, PixelWarper, clean_depth, relative_pose
from semfuse_cli.fusion._kernels import OUTSIDE
from semfuse_cli.fusion.warp import _LensTable
from semfuse_cli.geometry import CameraModel

CAM = camera()  # 100 x 80, f = 100


def plane(depth: float) -> np.ndarray:
    return np.full((CAM.height, CAM.width), depth, dtype=np.float32)


def shift(dx: float) -> np.ndarray:
    """T_prev_cur: the current camera sits ``dx`` to the right of the previous one."""
    t = np.eye(4)
    t[0, 3] = dx
    return t


def test_identity_and_translation() -> None:
    w = PixelWarper(CAM)
    same = w.correspondence(plane(5.0), np.eye(4), plane(5.0))
    assert same.valid.all()
    v, u = np.mgrid[0:80, 0:100]
    np.testing.assert_allclose(same.map_x, u, atol=1e-4)
    np.testing.assert_allclose(same.map_y, v, atol=1e-4)
    # A fronto-parallel plane at 5 m, camera moved 0.2 m right: the previous image saw
    # every point f * 0.2 / 5 = 4 px further right.
    moved = w.correspondence(plane(5.0), shift(0.2), plane(5.0))
    inside = u < 96
    assert (moved.valid == inside).all()
    np.testing.assert_allclose(moved.map_x[inside], u[inside] + 4.0, atol=1e-3)
    assert (moved.map_x[~inside] == OUTSIDE).all()


def test_disocclusion_and_moved_objects_are_unmatched() -> None:
    w = PixelWarper(CAM)
    prev = plane(10.0)
    prev[30:50, 20:40] = 3.0  # a person stood here in the previous frame
    now = plane(10.0)
    now[30:50, 60:80] = 3.0  # and here now
    corr = w.correspondence(now, np.eye(4), prev)
    assert not corr.valid[30:50, 20:40].any()  # background now, person then
    assert not corr.valid[30:50, 60:80].any()  # person now, background then
    assert corr.valid[:30].all() and corr.valid[50:].all()
    # Within the tolerance (0.2 m + 5 %) depth noise still matches.
    noisy = w.correspondence(plane(10.6), np.eye(4), plane(10.0))
    assert noisy.valid.all()
    assert not w.correspondence(plane(10.8), np.eye(4), plane(10.0)).valid.any()


def test_missing_depth_is_warped_at_infinity() -> None:
    w = PixelWarper(CAM)
    sky = plane(np.nan)
    yaw = quat_pose([5.0, 0.0, 0.0], [0.0, np.sin(0.05), 0.0, np.cos(0.05)])  # 0.1 rad about y
    corr = w.correspondence(sky, yaw, plane(np.nan))
    # A pure rotation about the optical y axis by 0.1 rad: x' = (x cos + sin) / (cos - x sin)
    # for a point at infinity; the translation does not matter.
    x = (np.arange(100) - 49.5) / 100.0
    expected = 49.5 + 100.0 * (x * np.cos(0.1) + np.sin(0.1)) / (np.cos(0.1) - x * np.sin(0.1))
    ok = corr.valid[40]
    np.testing.assert_allclose(corr.map_x[40, ok], expected[ok], atol=1e-3)
    assert ok.sum() > 80
    # Depth now but none then, or the other way round: no match.
    assert not w.correspondence(plane(5.0), np.eye(4), sky).valid.any()
    assert not w.correspondence(sky, np.eye(4), plane(5.0)).valid.any()
    off = PixelWarper(CAM, missing_depth_at_infinity=False)
    assert not off.correspondence(sky, np.eye(4), sky).valid.any()


def distorted() -> CameraModel:
    k = np.array([[425.0, 0.0, 424.0], [0.0, 425.0, 240.0], [0.0, 0.0, 1.0]])
    d = np.array([-0.055, 0.065, 0.0005, -0.0004, -0.021])
    return CameraModel.from_camera_info(
        CameraInfo(
            0, "d455", 848, 480, "plumb_bob", k, d, np.eye(3), np.hstack([k, np.zeros((3, 1))])
        )
    )


@functools.cache
def distorted_table() -> _LensTable:
    return _LensTable(distorted())


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_lens_table_matches_the_exact_model(seed: int) -> None:
    # Four-channel float tables are interpolated exactly (no 1/32-cell fixed point): the
    # error is the bilinear interpolation's over one-pixel cells, ~0.0002 px.
    cam = distorted()
    table = distorted_table()
    rng = np.random.default_rng(seed)
    uv = np.column_stack([rng.uniform(0, 847, 500), rng.uniform(0, 479, 500)])
    rays = cam.unproject_depth(uv, np.ones(500))
    x = rays[:, 0].astype(np.float32).reshape(20, 25)
    y = rays[:, 1].astype(np.float32).reshape(20, 25)
    u, v = table.lookup(x, y)
    err = np.hypot(u.ravel() - uv[:, 0], v.ravel() - uv[:, 1])
    assert err.max() < 0.001


def test_distorted_camera_identity_warp_and_errors() -> None:
    cam = distorted()
    w = PixelWarper(cam)
    depth = np.full((480, 848), 6.0, np.float32)
    corr = w.correspondence(depth, np.eye(4), depth)
    v, u = np.mgrid[0:480, 0:848]
    assert corr.valid[5:-5, 5:-5].all()
    np.testing.assert_allclose(corr.map_x[corr.valid], u[corr.valid], atol=0.03)
    np.testing.assert_allclose(corr.map_y[corr.valid], v[corr.valid], atol=0.03)
    with pytest.raises(FusionInputError, match="depth images must be 848x480"):
        w.correspondence(depth[:10], np.eye(4), depth)
    k = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
    p = np.hstack([k, [[-10.0], [0.0], [0.0]]])
    stereo = CameraModel.from_camera_info(
        CameraInfo(0, "right", 100, 80, "plumb_bob", k, np.zeros(5), np.eye(3), p),
        rectified=True,
    )
    with pytest.raises(FusionInputError, match="projection-centre offset"):
        PixelWarper(stereo)


def test_clean_depth_and_relative_pose() -> None:
    raw = np.array([[0.0, -1.0, np.inf, 0.05, 2.0, np.nan, -np.inf, 0.1]], dtype=np.float32)
    clean = clean_depth(raw, 0.1)
    assert np.isnan(clean[0, :4]).all() and clean[0, 4] == 2.0 and clean[0, 7] == np.float32(0.1)
    assert np.isnan(clean[0, 5:7]).all() and clean.dtype == np.float32
    np.testing.assert_array_equal(clean_depth(raw.astype(np.float64), 0.1), clean)
    np.testing.assert_array_equal(clean_depth(raw[0], 0.1), clean[0])  # any shape
    a = quat_pose([1.0, 2.0, 3.0], [0.0, 0.0, np.sin(0.3), np.cos(0.3)])
    b = quat_pose([-1.0, 0.5, 3.0], [0.1, 0.0, 0.0, np.sqrt(0.99)])
    np.testing.assert_allclose(a @ relative_pose(a, b), b, atol=1e-12)


def test_rectified_camera_rays_off_unit_depth() -> None:
    # A rectification rotation: the camera-frame rays no longer have z = 1, which the
    # homogeneous projection scales out; the identity still maps each pixel to itself.
    k = np.array([[100.0, 0, 49.5], [0, 100.0, 39.5], [0, 0, 1]])
    r = quat_pose([0, 0, 0], [0.0, np.sin(0.05), 0.0, np.cos(0.05)])[:3, :3]
    info = CameraInfo(
        0, "rect", 100, 80, "plumb_bob", k, np.zeros(5), r, np.hstack([k, np.zeros((3, 1))])
    )
    cam = CameraModel.from_camera_info(info, rectified=True)
    w = PixelWarper(cam)
    assert w._projector._ray_z is not None  # the general path
    v, u = np.mgrid[0:80, 0:100]
    same = w.correspondence(plane(5.0), np.eye(4), plane(5.0))
    assert same.valid[2:-2, 2:-2].all()
    np.testing.assert_allclose(same.map_x[same.valid], u[same.valid], atol=2e-3)
    np.testing.assert_allclose(same.map_y[same.valid], v[same.valid], atol=2e-3)


def test_lens_table_correspondence_equals_the_exact_model() -> None:
    # The same match through the lens table and through CameraModel.project per pixel (the
    # fallback for lenses that cannot be tabulated): a moving, rotating camera over a ramp.
    cam = distorted()
    v, _ = np.mgrid[0:480, 0:848]
    depth = (4.0 + 20.0 * (1.0 - v / 480)).astype(np.float32)
    depth[:96] = np.nan  # sky
    move = quat_pose([0.1, 0.02, 0.3], [0.01, 0.03, 0.02, np.sqrt(1 - 0.0014)])
    table = PixelWarper(cam)
    exact = PixelWarper(cam)
    exact._projector._to_image = None
    a, b = table.correspondence(depth, move, depth), exact.correspondence(depth, move, depth)
    assert a.valid.sum() > 300_000
    assert (a.valid != b.valid).sum() < 20
    both = a.valid & b.valid
    np.testing.assert_allclose(a.map_x[both], b.map_x[both], atol=1e-3)
    np.testing.assert_allclose(a.map_y[both], b.map_y[both], atol=1e-3)
