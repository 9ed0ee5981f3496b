"""TF tree lookups by frame name, dynamic edges, config overrides and errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from semfuse_cli.frames import Transform
from semfuse_cli.geometry import (
    ExtrapolationError,
    ExtrinsicOverride,
    FrameLookupError,
    GeometryError,
    TfConfig,
    TfTree,
    Trajectory,
    transform_from_quat,
)

SQ = math.sqrt(0.5)
YAW90 = [0.0, 0.0, SQ, SQ]


def edge(
    parent: str, child: str, xyz: list[float], q: list[float], *, static: bool = True, t: int = 0
) -> Transform:
    return Transform(t, parent, child, transform_from_quat(xyz, q), static)


def robot() -> list[Transform]:
    return [
        edge("base_link", "lidar", [0.0, 0.0, 1.0], YAW90),
        edge("base_link", "cam", [0.5, 0.0, 0.0], [0, 0, 0, 1]),
        edge("cam", "cam_optical", [0.0, 0.0, 0.0], [-0.5, 0.5, -0.5, 0.5]),
    ]


def test_lookup_chain_and_inverse() -> None:
    tf = TfTree(robot())
    assert tf.frames == ("base_link", "cam", "cam_optical", "lidar")
    # The lidar point (1, 0, 0) is base (0, 1, 1); in the optical frame (x right, y down,
    # z forward) of a camera at base x = 0.5 that is x = -1, y = -1, z = -0.5.
    t = tf.lookup("cam_optical", "lidar")
    np.testing.assert_allclose(t @ [1, 0, 0, 1], [-1, -1, -0.5, 1], atol=1e-15)
    back = tf.lookup("lidar", "cam_optical")
    np.testing.assert_allclose(back @ t, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(tf.lookup("lidar", "lidar"), np.eye(4))
    assert tf.is_static("cam_optical", "lidar")
    assert tf.can_transform("lidar", "cam") and not tf.can_transform("lidar", "nowhere")


def test_dynamic_edges_and_trajectories() -> None:
    tf_dyn = [
        edge("odom", "base_link", [0.0, 0.0, 0.0], [0, 0, 0, 1], static=False, t=0),
        edge("odom", "base_link", [2.0, 0.0, 0.0], [0, 0, 0, 1], static=False, t=100),
    ]
    traj = Trajectory(
        [0, 1000],
        [[0, 0, 0], [10, 0, 0]],
        [[0, 0, 0, 1]] * 2,
        frame_id="map",
        child_frame_id="odom",
    )
    tf = TfTree([*robot(), *tf_dyn], trajectories=[traj])
    assert not tf.is_static("map", "lidar")
    many = tf.lookup_many("map", "base_link", [0, 50, 100])
    np.testing.assert_allclose(many[:, 0, 3], [0.0, 1.5, 3.0])
    np.testing.assert_allclose(tf.lookup("base_link", "map", 50)[0, 3], -1.5)
    with pytest.raises(FrameLookupError, match="pass stamp_ns"):
        tf.lookup("map", "lidar")
    with pytest.raises(ExtrapolationError, match="odom->base_link"):
        tf.lookup("odom", "base_link", 200)


def test_config_override_replaces_edge_in_either_direction() -> None:
    override = ExtrinsicOverride("lidar", "base_link", (0.0, 0.0, -2.0), (0.0, 0.0, 0.0, 1.0))
    tf = TfTree(robot(), config=TfConfig(extrinsics=(override,)))
    np.testing.assert_allclose(tf.lookup("base_link", "lidar")[:3, 3], [0, 0, 2.0])
    added = ExtrinsicOverride("base_link", "thermal", (0.1, 0.0, 0.0))
    tf2 = TfTree(robot(), config=TfConfig(extrinsics=(added,)))
    np.testing.assert_allclose(tf2.lookup("cam", "thermal")[:3, 3], [-0.4, 0, 0])


def test_override_reparents_a_child() -> None:
    over = ExtrinsicOverride("lidar", "cam", (1.0, 0.0, 0.0))
    tf = TfTree(robot(), config=TfConfig(extrinsics=(over,)))
    np.testing.assert_allclose(tf.lookup("lidar", "cam")[:3, 3], [1, 0, 0])


def test_unknown_and_disconnected_frames() -> None:
    tf = TfTree([*robot(), edge("map", "world", [0, 0, 0], [0, 0, 0, 1])])
    with pytest.raises(FrameLookupError, match=r"'velodyne' is not in the TF tree \(known"):
        tf.lookup("base_link", "velodyne")
    with pytest.raises(FrameLookupError, match="no TF path from 'lidar' to 'map'"):
        tf.lookup("map", "lidar")


def test_construction_errors() -> None:
    with pytest.raises(GeometryError, match="two parents"):
        TfTree([*robot(), edge("world", "lidar", [0, 0, 0], [0, 0, 0, 1])])
    with pytest.raises(GeometryError, match="both /tf_static and /tf"):
        TfTree(
            [
                edge("a", "b", [0, 0, 0], [0, 0, 0, 1]),
                edge("a", "b", [0, 0, 0], [0, 0, 0, 1], static=False),
            ]
        )
    bad = Transform(0, "a", "b", np.diag([2.0, 1.0, 1.0, 1.0]), True)
    with pytest.raises(GeometryError, match="not a finite rigid"):
        TfTree([bad])


def test_republished_static_edge_replaces_old() -> None:
    tf = TfTree([edge("a", "b", [1, 0, 0], [0, 0, 0, 1]), edge("a", "b", [2, 0, 0], [0, 0, 0, 1])])
    np.testing.assert_allclose(tf.lookup("a", "b")[:3, 3], [2, 0, 0])
