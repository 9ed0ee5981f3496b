"""Odometry, pose and TF messages to :class:`PoseStamped` / :class:`Transform`."""

from __future__ import annotations

from typing import Any

import numpy as np

from semfuse_cli._arrays import F64
from semfuse_cli.frames import PoseStamped, Transform
from semfuse_cli.geometry.quaternion import quat_to_matrix
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.errors import DecodeError
from semfuse_cli.logs.records import LogMessage


def _matrix(translation: Any, rotation: Any, where: str) -> F64:
    try:
        rot = quat_to_matrix((rotation.x, rotation.y, rotation.z, rotation.w))
    except ValueError as err:
        raise DecodeError(f"{where}: {err}") from err
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = (translation.x, translation.y, translation.z)
    return out


def _vector(v: Any) -> F64:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def decode_odometry(msg: LogMessage) -> PoseStamped:
    """``nav_msgs/Odometry``; a twist of all zeros counts as 'no twist'."""
    odom = msg.data
    where = f"topic {msg.topic} at {msg.log_time_ns} ns"
    pose = odom.pose.pose
    linear, angular = _vector(odom.twist.twist.linear), _vector(odom.twist.twist.angular)
    has_twist = bool(np.any(linear) or np.any(angular))
    return PoseStamped(
        stamp_ns=stamp_ns(odom.header.stamp),
        frame_id=odom.header.frame_id,
        child_frame_id=odom.child_frame_id,
        transform=_matrix(pose.position, pose.orientation, where),
        linear_velocity=linear if has_twist else None,
        angular_velocity=angular if has_twist else None,
    )


def decode_pose_stamped(msg: LogMessage) -> PoseStamped:
    """``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``."""
    data = msg.data
    pose = data.pose.pose if msg.msgtype.endswith("WithCovarianceStamped") else data.pose
    return PoseStamped(
        stamp_ns=stamp_ns(data.header.stamp),
        frame_id=data.header.frame_id,
        child_frame_id="",
        transform=_matrix(pose.position, pose.orientation, f"topic {msg.topic}"),
    )


def decode_tf(msg: LogMessage) -> tuple[Transform, ...]:
    """``tf2_msgs/TFMessage``; edges on a topic named ``*tf_static`` are static."""
    static = msg.topic.rstrip("/").endswith("tf_static")
    return tuple(
        Transform(
            stamp_ns=stamp_ns(t.header.stamp),
            parent_frame_id=t.header.frame_id.lstrip("/"),
            child_frame_id=t.child_frame_id.lstrip("/"),
            transform=_matrix(t.transform.translation, t.transform.rotation, f"topic {msg.topic}"),
            static=static,
        )
        for t in msg.data.transforms
    )
