"""Paths, the platform trajectory, the agents' motion and the odometry model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.sim.actors import ActorBuilder
from semfuse_cli.sim.config import OdometryConfig, SimConfig
from semfuse_cli.sim.mesh import MeshBuilder
from semfuse_cli.sim.odometry import OdometrySource
from semfuse_cli.sim.paths import PathLoop, rounded_rect
from semfuse_cli.sim.props import person
from semfuse_cli.sim.rng import stream
from semfuse_cli.sim.trajectory import build_trajectory, so3_log

LOOP = rounded_rect(0.0, 0.0, 40.0, 25.0, 4.0, clockwise=True)


def test_rounded_rect_has_the_length_of_its_straights_and_arcs() -> None:
    straight = 2 * (40 - 8) + 2 * (25 - 8)
    assert LOOP.length == pytest.approx(straight + 2 * np.pi * 4.0, rel=1e-3)
    assert rounded_rect(0, 0, 10, 10, 0.0).length == pytest.approx(40.0)


@settings(max_examples=40, deadline=None)
@given(s=st.floats(0.0, 500.0))
def test_projecting_a_loop_point_gives_back_its_arc_length(s: float) -> None:
    p = LOOP.position(np.array([s]))
    assert LOOP.project(p)[0] == pytest.approx(s % LOOP.length, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(s=st.floats(0.0, 500.0))
def test_heading_points_along_the_motion(s: float) -> None:
    eps = 1e-3
    a, b = LOOP.position(np.array([s - eps, s + eps]))
    motion = np.arctan2(*(b - a)[::-1])
    heading = float(LOOP.heading(np.array([s]))[0])
    # exact on straights, blended over a few centimetres around the arc joints
    assert abs(np.angle(np.exp(1j * (heading - motion)))) < np.radians(3.0)


def test_clockwise_loop_turns_right() -> None:
    s = np.linspace(0.0, LOOP.length, 2000, endpoint=False)
    assert LOOP.curvature(s).max() <= 1e-9
    assert LOOP.curvature(s).min() == pytest.approx(-1 / 4.0, rel=0.05)
    ccw = rounded_rect(0.0, 0.0, 40.0, 25.0, 4.0)
    assert ccw.curvature(s).max() == pytest.approx(1 / 4.0, rel=0.05)


def test_degenerate_points_are_dropped() -> None:
    loop = PathLoop.from_points([(0, 0), (0, 0), (10, 0), (10, 10)])
    assert loop.points.shape == (3, 2)


def test_uav_trajectory_is_rigid_banks_into_turns_and_its_twist_matches() -> None:
    config = SimConfig()
    traj = build_trajectory(config, LOOP, 0.0)
    t = config.start_time_ns + np.arange(0, 20_000_000_000, 50_000_000, dtype=np.int64)
    poses = traj.poses(t)
    rot = poses[:, :3, :3]
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(poses[:, 2, 3], 12.0, atol=0.8 + 1e-9)
    speed = np.linalg.norm(np.diff(poses[:, :2, 3], axis=0), axis=1) / 0.05
    assert np.median(speed) == pytest.approx(3.0, rel=0.02)
    lin, ang = traj.velocities(t)
    assert np.median(lin[:, 0]) == pytest.approx(3.0, rel=0.02)  # forward in base_link
    # the yaw rate of a right turn on a 4 m arc at 3 m/s is -0.75 rad/s
    assert ang[:, 2].min() == pytest.approx(-0.75, abs=0.1)
    # banking right (positive roll) where the turn is
    roll = np.arctan2(rot[:, 2, 1], rot[:, 2, 2])
    assert roll[np.argmin(ang[:, 2])] > np.radians(5.0)
    # angular velocity consistent with the change of orientation (the yaw rate jumps where
    # an arc meets a straight, so a few intervals across such joints differ)
    rel = np.einsum("nji,njk->nik", rot[:-1], rot[1:])
    err = np.abs(so3_log(rel) / 0.05 - (ang[:-1] + ang[1:]) / 2).max(axis=1)
    assert np.median(err) < 1e-3 and np.quantile(err, 0.9) < 0.01


def test_car_trajectory_stays_level_on_the_ground() -> None:
    config = replace(
        SimConfig(), platform=replace(SimConfig().platform, kind="car", height_m=0.0, speed_mps=8.0)
    )
    traj = build_trajectory(config, LOOP, 0.0)
    poses = traj.poses(config.start_time_ns + np.arange(0, 10**10, 10**8, dtype=np.int64))
    np.testing.assert_allclose(poses[:, 2, 3], 0.0)
    np.testing.assert_allclose(
        poses[:, 2, :3], np.broadcast_to([0.0, 0.0, 1.0], (100, 3)), atol=1e-12
    )


def test_agents_follow_their_loops_at_their_speed() -> None:
    b = ActorBuilder(MeshBuilder())
    b.add([person(stream(0, "p"))], LOOP, 5.0, 1.5, 0.15)
    b.add([person(stream(1, "p"))], LOOP, 30.0, -1.0, 0.15)
    actors = b.build()
    pos0, _ = actors.placement(0.0)
    pos2, yaw2 = actors.placement(2.0)
    np.testing.assert_allclose(pos0[:, :2], LOOP.position(np.array([5.0, 30.0])), atol=2e-3)
    np.testing.assert_allclose(pos2[:, :2], LOOP.position(np.array([8.0, 28.0])), atol=2e-3)
    np.testing.assert_allclose(pos2[:, 2], 0.15)
    assert yaw2[0] == pytest.approx(float(LOOP.heading(np.array([8.0]))[0]), abs=0.02)
    # the mesh moves rigidly with its agent
    v0, v2 = actors.vertices_at(0.0), actors.vertices_at(2.0)
    first = actors.vertex_actor == 0
    d0 = np.linalg.norm(v0[first] - v0[first][0], axis=1)
    d2 = np.linalg.norm(v2[first] - v2[first][0], axis=1)
    np.testing.assert_allclose(d0, d2, atol=1e-4)
    # bounding spheres hold the posed vertices
    centres, radii = actors.bounding_spheres(2.0)
    far = np.linalg.norm(v2 - centres[actors.vertex_actor], axis=1) - radii[actors.vertex_actor]
    assert far.max() <= 1e-5


def test_odometry_without_noise_is_the_truth_and_drift_starts_at_zero() -> None:
    config = SimConfig()
    traj = build_trajectory(config, LOOP, 0.0)
    stamps = config.start_time_ns + np.arange(100, dtype=np.int64) * 10_000_000
    quiet = OdometryConfig(
        position_noise_m=0.0,
        rotation_noise_deg=0.0,
        drift_position_m_per_sqrt_s=0.0,
        drift_yaw_deg_per_sqrt_s=0.0,
    )
    batch = OdometrySource(quiet, traj, 0).batch(stamps)
    np.testing.assert_allclose(batch.published, batch.true, atol=1e-12)
    drifting = replace(quiet, drift_position_m_per_sqrt_s=0.5, drift_yaw_deg_per_sqrt_s=2.0)
    source = OdometrySource(drifting, traj, 0)
    first, second = source.batch(stamps), source.batch(stamps + 1_000_000_000)
    np.testing.assert_allclose(first.published[0], first.true[0], atol=1e-12)
    err = np.linalg.norm(second.published[:, :3, 3] - second.true[:, :3, 3], axis=1)
    assert err.mean() > 0.05  # ~0.5 m/sqrt(s) after one to two seconds
    rec = second.record(3, "map", "base_link", published=True)
    assert rec.stamp_ns == int(stamps[3]) + 1_000_000_000 and rec.child_frame_id == "base_link"
    assert rec.linear_velocity is not None
    assert rec.linear_velocity[0] == pytest.approx(3.0, rel=0.05)
