"""Paper Eq. 1 and per-point deskewing on a moving synthetic platform.

The platform flies a screw motion (constant body twist: 8 m/s forward, climbing, yawing
and rolling). A spinning LiDAR measures world points at its column times over 100 ms; the
camera exposes 60 ms after the scan stamp. Ground truth pixels come from the analytic
pose at the camera time.
"""

from __future__ import annotations

import numpy as np
import pytest

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry import (
    CameraModel,
    FrameLookupError,
    MotionChain,
    TfTree,
    Trajectory,
    TrajectoryConfig,
    invert_transform,
    make_transform,
    so3_exp,
    transform_from_quat,
    transform_points,
    unique_stamps,
)
from semfuse_cli.geometry.se3 import skew

MS = 1_000_000
T0 = 1_700_000_000 * 10**9
OMEGA = np.array([0.15, -0.05, 0.9])  # rad/s, body frame
VEL = np.array([8.0, 0.4, 0.6])  # m/s, body frame
SCAN_NS = 100 * MS


def true_pose(t_ns: np.ndarray) -> np.ndarray:
    """T_world_base(t) = T(0) exp(t * twist), closed-form SE(3) exponential."""
    t = (np.asarray(t_ns) - T0) / 1e9
    out = []
    for ti in np.atleast_1d(t):
        phi = OMEGA * ti
        theta = np.linalg.norm(phi)
        k = skew(phi)
        v_mat = (
            (
                np.eye(3)
                + (1 - np.cos(theta)) / theta**2 * k
                + (theta - np.sin(theta)) / theta**3 * k @ k
            )
            if theta > 1e-12
            else np.eye(3)
        )
        out.append(make_transform(so3_exp(phi), v_mat @ (VEL * ti)))
    start = transform_from_quat([100.0, -20.0, 30.0], [0.0, 0.0, 0.38268343, 0.92387953])
    return start[None] @ np.stack(out)


def odometry(rate_hz: float, twist: bool) -> list[PoseStamped]:
    stamps = T0 + np.arange(-0.5e9, 0.6e9, 1e9 / rate_hz).astype(np.int64)
    poses = true_pose(stamps)
    kw = {}
    out = []
    for s, p in zip(stamps, poses, strict=True):
        if twist:
            kw = {"linear_velocity": VEL, "angular_velocity": OMEGA}
        out.append(PoseStamped(int(s), "map", "base_link", p, **kw))
    return out


def rig() -> TfTree:
    # LiDAR on top, turned 180 deg about z (as an Ouster os_lidar); a forward camera whose
    # optical frame has z along base x, x along -base y, y along -base z.
    return TfTree(
        [
            Transform(
                0, "base_link", "lidar", transform_from_quat([0.05, 0, 0.15], [0, 0, 1, 0]), True
            ),
            Transform(
                0,
                "base_link",
                "cam",
                transform_from_quat([0.2, 0.0, -0.05], [-0.5, 0.5, -0.5, 0.5]),
                True,
            ),
        ]
    )


def camera() -> CameraModel:
    k = np.array([[425.0, 0.0, 424.0], [0.0, 425.0, 240.0], [0.0, 0.0, 1.0]])
    info = CameraInfo(
        0,
        "cam",
        848,
        480,
        "plumb_bob",
        k,
        np.array([-0.05, 0.06, 0.0005, -0.0003, -0.02]),
        np.eye(3),
        np.hstack([k, np.zeros((3, 1))]),
    )
    return CameraModel.from_camera_info(info)


def measured_scan(tf: TfTree, n: int = 4000) -> tuple[LidarScan, np.ndarray]:
    """World points ahead of the platform, measured at their column time in the LiDAR frame."""
    rng = np.random.default_rng(7)
    ahead = true_pose(np.array([T0 + 60 * MS]))[0]
    local = np.column_stack([rng.uniform(6, 30, n), rng.uniform(-12, 12, n), rng.uniform(-6, 6, n)])
    world = transform_points(ahead, local)
    column = rng.integers(0, 1024, n)
    offsets = (column * (SCAN_NS // 1024)).astype(np.int64)
    base_lidar = tf.lookup("base_link", "lidar")
    lidar_world = invert_transform(true_pose(T0 + offsets) @ base_lidar[None])
    xyz = np.einsum("nij,nj->ni", lidar_world[:, :3, :3], world) + lidar_world[:, :3, 3]
    scan = LidarScan(
        T0,
        "lidar",
        xyz.astype(np.float32),
        np.zeros(n, np.float32),
        np.ones(n, bool),
        time_offset_ns=offsets,
    )
    return scan, world


@pytest.mark.parametrize(("rate_hz", "twist"), [(100.0, False), (20.0, True)])
def test_deskewed_points_land_on_their_true_pixels(rate_hz: float, twist: bool) -> None:
    tf = rig()
    traj = Trajectory.from_poses(odometry(rate_hz, twist), TrajectoryConfig())
    assert traj.interpolation == ("hermite" if twist else "linear")
    scan, world = measured_scan(tf)
    cam = camera()
    t_cam = T0 + 60 * MS
    cam_world = tf.lookup("cam", "base_link") @ invert_transform(true_pose(np.array([t_cam]))[0])
    truth, _ = cam.project(transform_points(cam_world, world))
    seen = (truth[:, 0] > 0) & (truth[:, 0] < 847) & (truth[:, 1] > 0) & (truth[:, 1] < 479)
    assert seen.sum() > 1000

    chain = MotionChain(traj, tf, "lidar", "cam")
    assert chain.covers(scan, t_cam)
    deskewed, _ = cam.project(chain.points_in_camera(scan, t_cam, deskew=True))
    eq1_only, _ = cam.project(chain.points_in_camera(scan, t_cam, deskew=False))
    err_deskew = np.linalg.norm(deskewed - truth, axis=1)[seen]
    err_eq1 = np.linalg.norm(eq1_only - truth, axis=1)[seen]
    print(
        f"max error with deskewing {err_deskew.max():.4f} px, without: median "
        f"{np.median(err_eq1):.1f} px, max {err_eq1.max():.1f} px"
    )
    assert err_deskew.max() < 0.5
    assert np.median(err_eq1) > 10 * err_deskew.max()
    assert err_eq1.max() > 20.0


def test_eq1_chain_matches_hand_composition() -> None:
    tf = rig()
    traj = Trajectory.from_poses(odometry(100.0, False))
    chain = MotionChain(traj, tf, "lidar", "cam")
    t_l, t_c = T0, T0 + 40 * MS
    expected = (
        tf.lookup("cam", "base_link")
        @ invert_transform(traj.pose_at(t_c))
        @ traj.pose_at(t_l)
        @ tf.lookup("base_link", "lidar")
    )
    np.testing.assert_allclose(chain.transform(t_l, t_c), expected, atol=1e-12)
    many = chain.transforms(np.array([t_l, t_l + 10 * MS]), t_c)
    np.testing.assert_allclose(many[0], expected, atol=1e-12)
    # A camera at the scan time sees no motion term.
    static = chain.transform(t_l, t_l)
    np.testing.assert_allclose(static, tf.lookup("cam", "lidar"), atol=1e-12)


def test_subset_and_missing_offsets() -> None:
    tf = rig()
    traj = Trajectory.from_poses(odometry(100.0, False))
    chain = MotionChain(traj, tf, "lidar", "cam")
    scan, _ = measured_scan(tf, n=50)
    idx = np.array([3, 10, 42])
    full = chain.points_in_camera(scan, T0)
    np.testing.assert_allclose(chain.points_in_camera(scan, T0, index=idx), full[idx])
    no_times = LidarScan(T0, "lidar", scan.xyz, scan.intensity, scan.valid)
    np.testing.assert_allclose(
        chain.points_in_camera(no_times, T0), transform_points(chain.transform(T0, T0), scan.xyz)
    )
    late = LidarScan(T0 + 10**9, "lidar", scan.xyz, scan.intensity, scan.valid)
    assert not chain.covers(late, T0)


def test_points_in_world_are_the_measured_world_points() -> None:
    tf = rig()
    traj = Trajectory.from_poses(odometry(100.0, False))
    scan, world = measured_scan(tf, n=500)
    chain = MotionChain(traj, tf, "lidar", "base_link")
    got = chain.points_in_world(scan, deskew=True)
    # odometry at 100 Hz, slerp + linear: the deskewed points sit on the true world points
    assert np.abs(got - world).max() < 5e-3
    skewed = chain.points_in_world(scan, deskew=False)
    assert np.abs(skewed - world).max() > 0.1  # every point with the scan stamp's pose
    idx = np.array([1, 7, 300])
    np.testing.assert_allclose(chain.points_in_world(scan, index=idx), got[idx], atol=1e-9)
    # the same as the camera chain into a "camera" at the base, moved to the world
    t_c = T0 + 30 * MS
    via_camera = transform_points(traj.pose_at(t_c), chain.points_in_camera(scan, t_c))
    np.testing.assert_allclose(got, via_camera, atol=1e-3)


def test_missing_frame_fails_at_construction() -> None:
    traj = Trajectory.from_poses(odometry(100.0, False))
    with pytest.raises(FrameLookupError, match="'thermal' is not in the TF tree"):
        MotionChain(traj, rig(), "lidar", "thermal")


def test_unique_stamps_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    t = rng.integers(0, 50, 1000).astype(np.int64)
    u, inv = unique_stamps(t)
    ref_u, ref_inv = np.unique(t, return_inverse=True)
    np.testing.assert_array_equal(u, ref_u)
    np.testing.assert_array_equal(inv, ref_inv)
    empty_u, empty_inv = unique_stamps(np.zeros(0, np.int64))
    assert empty_u.size == 0 and empty_inv.size == 0
