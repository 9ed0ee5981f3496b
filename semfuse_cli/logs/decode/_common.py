"""Helpers shared by the decoders."""

from __future__ import annotations

from typing import Any


def stamp_ns(stamp: Any) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time`` (rosbags uses sec/nanosec for ROS 1 too)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
