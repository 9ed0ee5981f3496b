"""Records the log readers yield."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

RosVersion = Literal[1, 2]


@dataclass(frozen=True, slots=True)
class LogMessage:
    """One deserialized message.

    ``msgtype`` is normalized to ``pkg/msg/Name`` for both ROS versions; ``data`` is a rosbags
    message object of the log's own definitions (ROS 1 field names such as ``K`` stay as they
    are, which is why ``ros_version`` travels along); ``log_time_ns`` is the recording time.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    data: Any
    ros_version: RosVersion


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """A topic as the log's index states it (no message is read to make this)."""

    topic: str
    msgtype: str
    count: int


def normalize_msgtype(name: str) -> str:
    """``sensor_msgs/PointCloud2`` -> ``sensor_msgs/msg/PointCloud2``; others unchanged."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name
