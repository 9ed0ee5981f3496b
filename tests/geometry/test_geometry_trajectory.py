"""Trajectory interpolation, extrapolation bounds and gap detection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.frames import PoseStamped
from semfuse_cli.geometry import (
    ExtrapolationError,
    Trajectory,
    TrajectoryConfig,
    TrajectoryError,
    TrajectoryGapError,
    quat_exp,
    quat_normalize,
    quat_to_matrix,
    so3_log,
    transform_from_quat,
)

MS = 1_000_000


def pose(t_ns: int, xyz: list[float], q: list[float], **twist: np.ndarray) -> PoseStamped:
    return PoseStamped(t_ns, "map", "base_link", transform_from_quat(xyz, q), **twist)


def yaw_quat(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]


@st.composite
def trajectories(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = draw(st.integers(2, 8))
    steps = draw(st.lists(st.integers(1, 200 * MS), min_size=n - 1, max_size=n - 1))
    stamps = np.concatenate([[10**18], 10**18 + np.cumsum(steps)]).astype(np.int64)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    trans = rng.normal(size=(n, 3)) * 5
    quats = quat_normalize(rng.normal(size=(n, 4)))
    return stamps, trans, quats


@settings(max_examples=40, deadline=None)
@given(trajectories(), st.floats(0.0, 1.0))
def test_knots_exact_and_quaternions_unit(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], frac: float
) -> None:
    stamps, trans, quats = data
    traj = Trajectory(stamps, trans, quats, config=TrajectoryConfig(max_gap_ns=0))
    poses = traj.poses_at(stamps)
    np.testing.assert_array_equal(poses[:, :3, 3], trans)
    np.testing.assert_allclose(poses[:, :3, :3], quat_to_matrix(quats), atol=1e-15)
    query = stamps[0] + np.int64(round(frac * float(stamps[-1] - stamps[0])))
    t_out, q_out = traj.interpolate(np.array([query, *stamps[1:-1]]))
    np.testing.assert_allclose(np.linalg.norm(q_out, axis=1), 1.0, atol=1e-14)
    assert np.all(np.isfinite(t_out))


@settings(max_examples=25, deadline=None)
@given(trajectories())
def test_hermite_knots_exact(data: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    stamps, trans, quats = data
    rng = np.random.default_rng(0)
    n = stamps.size
    traj = Trajectory(
        stamps,
        trans,
        quats,
        linear_velocity=rng.normal(size=(n, 3)),
        angular_velocity=rng.normal(size=(n, 3)) * 0.3,
        config=TrajectoryConfig(max_gap_ns=0),
    )
    assert traj.interpolation == "hermite"
    poses = traj.poses_at(stamps)
    np.testing.assert_array_equal(poses[:, :3, 3], trans)
    np.testing.assert_allclose(poses[:, :3, :3], quat_to_matrix(quats), atol=1e-15)
    mid = (stamps[:-1] + stamps[1:]) // 2
    _, q_mid = traj.interpolate(mid)
    np.testing.assert_allclose(np.linalg.norm(q_mid, axis=1), 1.0, atol=1e-14)


def test_linear_midpoint_hand_computed() -> None:
    traj = Trajectory.from_poses(
        [pose(0, [0, 0, 0], yaw_quat(0.0)), pose(100 * MS, [2, 4, 0], yaw_quat(math.pi / 2))]
    )
    mid = traj.pose_at(25 * MS)
    np.testing.assert_allclose(mid[:3, 3], [0.5, 1.0, 0.0])
    np.testing.assert_allclose(mid[:3, :3], quat_to_matrix(yaw_quat(math.pi / 8)), atol=1e-15)
    assert traj.interpolation == "linear"
    assert (traj.frame_id, traj.child_frame_id) == ("map", "base_link")
    rel = traj.relative(100 * MS, [0])[0]  # base(t_c)_T_base(t_l)
    np.testing.assert_allclose(rel, np.linalg.inv(traj.pose_at(100 * MS)), atol=1e-15)


def test_hermite_follows_a_circle_better_than_linear() -> None:
    # Constant body twist: 5 m/s forward, 1 rad/s yaw -> a circle of radius 5 m.
    v, w = 5.0, 1.0
    stamps = np.arange(0, 2001, 250) * MS
    t = stamps / 1e9
    xyz = np.stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t)), 0 * t], axis=1)
    poses = [
        pose(
            int(s),
            list(p),
            yaw_quat(w * ti),
            linear_velocity=np.array([v, 0, 0]),
            angular_velocity=np.array([0, 0, w]),
        )
        for s, p, ti in zip(stamps, xyz, t, strict=True)
    ]
    hermite = Trajectory.from_poses(poses)
    linear = Trajectory.from_poses(poses, TrajectoryConfig(interpolation="linear"))
    query = np.arange(0, 2000, 7) * MS
    tq = query / 1e9
    truth = np.stack([v / w * np.sin(w * tq), v / w * (1 - np.cos(w * tq)), 0 * tq], axis=1)
    err_h = np.abs(hermite.poses_at(query)[:, :3, 3] - truth).max()
    err_l = np.abs(linear.poses_at(query)[:, :3, 3] - truth).max()
    assert err_h < 2e-4
    assert err_l > 0.03
    yaw_err = np.abs(
        so3_log(hermite.poses_at(query)[:, :3, :3])[:, 2] - np.angle(np.exp(1j * w * tq))
    )
    assert yaw_err.max() < 1e-9  # constant-rate yaw is reproduced exactly


def test_extrapolation_refused_then_bounded() -> None:
    poses = [pose(0, [0, 0, 0], yaw_quat(0.0)), pose(100 * MS, [1, 0, 0], yaw_quat(0.1))]
    strict = Trajectory.from_poses(poses)
    with pytest.raises(ExtrapolationError, match=r"10\.000 ms after the last odometry pose"):
        strict.pose_at(110 * MS)
    with pytest.raises(ExtrapolationError, match="before the first"):
        strict.poses_at([-1, 50 * MS])
    bounded = Trajectory.from_poses(poses, TrajectoryConfig(max_extrapolation_ns=20 * MS))
    ahead = bounded.pose_at(110 * MS)
    np.testing.assert_allclose(ahead[:3, 3], [1.1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ahead[:3, :3], quat_to_matrix(yaw_quat(0.11)), atol=1e-12)
    behind = bounded.pose_at(-10 * MS)
    np.testing.assert_allclose(behind[:3, 3], [-0.1, 0, 0], atol=1e-12)
    with pytest.raises(ExtrapolationError, match="max_extrapolation_ns"):
        bounded.pose_at(121 * MS)
    assert bounded.covers([-20 * MS, 120 * MS, 121 * MS]).tolist() == [True, True, False]


def test_extrapolation_uses_twist_and_single_pose() -> None:
    cfg = TrajectoryConfig(max_extrapolation_ns=50 * MS)
    moving = Trajectory.from_poses(
        [
            pose(
                0,
                [0, 0, 0],
                yaw_quat(math.pi / 2),
                linear_velocity=np.array([2.0, 0, 0]),
                angular_velocity=np.array([0, 0, 1.0]),
            )
        ],
        cfg,
    )
    later = moving.pose_at(50 * MS)
    # Body-frame velocity 2 m/s along x, with the base yawed 90 deg: world +y.
    np.testing.assert_allclose(later[:3, 3], [0, 0.1, 0], atol=1e-12)
    np.testing.assert_allclose(later[:3, :3], quat_to_matrix(yaw_quat(math.pi / 2 + 0.05)))
    still = Trajectory.from_poses([pose(0, [1, 2, 3], yaw_quat(0.2))], cfg)
    np.testing.assert_allclose(still.pose_at(-30 * MS), still.pose_at(0))


def test_gap_detection() -> None:
    cfg = TrajectoryConfig(max_gap_ns=150 * MS)
    poses = [pose(t * MS, [t / 100, 0, 0], yaw_quat(0)) for t in (0, 100, 500, 600)]
    traj = Trajectory.from_poses(poses, cfg)
    gaps = traj.gaps()
    assert [(g.start_ns, g.end_ns, g.duration_ns) for g in gaps] == [(100 * MS, 500 * MS, 400 * MS)]
    # The gap's end points are poses and stay valid; the inside does not.
    assert traj.covers([100 * MS, 300 * MS, 500 * MS]).tolist() == [True, False, True]
    with pytest.raises(TrajectoryGapError, match=r"inside a 400\.000 ms gap"):
        traj.pose_at(300 * MS)
    assert traj.covers_interval(0, 100 * MS)
    assert not traj.covers_interval(50 * MS, 550 * MS)
    assert not traj.covers_interval(-1, 10)


def test_from_poses_sorts_and_drops_exact_duplicates() -> None:
    a = pose(100 * MS, [1, 0, 0], yaw_quat(0))
    b = pose(0, [0, 0, 0], yaw_quat(0))
    traj = Trajectory.from_poses([a, b, a])
    assert traj.stamps_ns.tolist() == [0, 100 * MS]
    assert (traj.start_ns, traj.end_ns, len(traj)) == (0, 100 * MS, 2)


@pytest.mark.parametrize(
    ("poses", "match"),
    [
        ([], "no odometry poses"),
        (
            [pose(0, [0, 0, 0], yaw_quat(0)), PoseStamped(1, "odom", "base_link", np.eye(4))],
            "mix several frame pairs",
        ),
        ([pose(0, [0, 0, 0], yaw_quat(0)), pose(0, [1, 0, 0], yaw_quat(0))], "share the stamp"),
        ([PoseStamped(0, "map", "base_link", np.full((4, 4), np.nan))], "not a finite rigid"),
        (  # the one scaled pose among rigid ones is named
            [
                pose(0, [0, 0, 0], yaw_quat(0)),
                PoseStamped(7 * MS, "map", "base_link", np.diag([1.0, 1.0, 1.1, 1.0])),
                pose(20 * MS, [1, 0, 0], yaw_quat(0.1)),
            ],
            "pose at 7000000 ns .* not a finite rigid",
        ),
    ],
)
def test_from_poses_errors(poses: list[PoseStamped], match: str) -> None:
    with pytest.raises(TrajectoryError, match=match):
        Trajectory.from_poses(poses)


def test_constructor_errors() -> None:
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        Trajectory([0, 0], np.zeros((2, 3)), [[0, 0, 0, 1]] * 2)
    with pytest.raises(TrajectoryError, match="integer ns"):
        Trajectory(np.array([0.0, 1.0]), np.zeros((2, 3)), [[0, 0, 0, 1]] * 2)
    with pytest.raises(TrajectoryError, match="no twist"):
        Trajectory(
            [0, 1],
            np.zeros((2, 3)),
            [[0, 0, 0, 1]] * 2,
            config=TrajectoryConfig(interpolation="hermite"),
        )
    traj = Trajectory([0, 10], np.zeros((2, 3)), [[0, 0, 0, 1]] * 2)
    with pytest.raises(TrajectoryError, match="integer nanoseconds"):
        traj.poses_at(np.array([0.5]))


def test_sign_flipped_quaternions_take_the_short_arc() -> None:
    q1 = np.asarray(yaw_quat(0.2))
    traj = Trajectory([0, 100], np.zeros((2, 3)), [yaw_quat(0.0), list(-q1)])
    _, q = traj.interpolate([50])
    angle = 2 * math.acos(min(1.0, abs(float(q[0, 3]))))
    assert angle == pytest.approx(0.1, abs=1e-12)
    assert quat_exp(np.zeros(3)).tolist() == [0, 0, 0, 1]


def test_bad_shapes_are_errors() -> None:
    with pytest.raises(
        TrajectoryError, match=r"linear_velocity must be finite with shape \(2, 3\)"
    ):
        Trajectory([0, 1], np.zeros((2, 3)), [[0, 0, 0, 1]] * 2, linear_velocity=np.zeros(3))
    with pytest.raises(TrajectoryError, match="needs at least one pose"):
        Trajectory(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 4)))
    with pytest.raises(TrajectoryError, match="non-finite poses"):
        Trajectory([0], [[np.inf, 0, 0]], [[0, 0, 0, 1]])
    traj = Trajectory([0, 10], np.zeros((2, 3)), [[0, 0, 0, 1]] * 2)
    with pytest.raises(TrajectoryError, match="1-D array of int ns"):
        traj.poses_at(np.zeros((2, 2), np.int64))
    assert traj.poses_at(np.zeros(0, np.int64)).shape == (0, 4, 4)


def test_precomputed_segment_rotations_give_the_per_query_formula_bit_for_bit() -> None:
    """The per-segment terms (r1, d0, d1) are computed once; a query must give exactly what
    evaluating the Hermite formula from the knots at query time gives."""
    from semfuse_cli.geometry import quaternion as qm
    from semfuse_cli.geometry.se3 import so3_right_jacobian_inv

    rng = np.random.default_rng(11)
    k = 40
    stamps = np.cumsum(rng.integers(5 * MS, 15 * MS, k)).astype(np.int64)
    quats = qm.quat_normalize(rng.normal(size=(k, 4)) * [0.1, 0.1, 1.0, 1.0] + [0, 0, 0, 2])
    trans = np.cumsum(rng.normal(size=(k, 3)), axis=0)
    lin, ang = rng.normal(size=(k, 3)), rng.normal(size=(k, 3))
    traj = Trajectory(stamps, trans, quats, linear_velocity=lin, angular_velocity=ang)
    assert traj.interpolation == "hermite"
    t = rng.integers(stamps[0] + 1, stamps[-1], 500)
    t = t[~np.isin(t, stamps)]
    seg = np.searchsorted(stamps, t, side="right") - 1
    dt_ns = (stamps[seg + 1] - stamps[seg]).astype(np.float64)
    s = (t - stamps[seg]).astype(np.float64) / dt_ns
    dt = (dt_ns / 1e9)[:, None]
    q0 = traj._quats[seg]  # the hemisphere-aligned knots
    r1 = qm.quat_log(qm.quat_multiply(qm.quat_conjugate(q0), traj._quats[seg + 1]))
    d0 = dt * ang[seg]
    d1 = np.einsum("nij,nj->ni", so3_right_jacobian_inv(r1), dt * ang[seg + 1])
    s2, s3 = s * s, s * s * s  # the implementation's own expressions
    h10, h01, h11 = s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    r = h10[:, None] * d0 + h01[:, None] * r1 + h11[:, None] * d1
    expected_q = qm.quat_normalize(qm.quat_multiply(q0, qm.quat_exp(r)))
    got = traj.poses_at(t)
    np.testing.assert_array_equal(got[:, :3, :3], quat_to_matrix(expected_q))
