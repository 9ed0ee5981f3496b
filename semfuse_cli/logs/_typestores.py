"""The rosbags type stores semfuse builds and migrates messages with."""

from __future__ import annotations

from functools import cache

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore


@cache
def ros2_store() -> Typestore:
    """ROS 2 Humble definitions: every message semfuse builds is one of these."""
    return get_typestore(Stores.ROS2_HUMBLE)


@cache
def ros1_store() -> Typestore:
    """ROS 1 Noetic definitions, for writing ``.bag`` files.

    rosbags' Noetic store lacks a few packages (``tf2_msgs``); their ROS 2 definitions are
    wire-identical in ROS 1 apart from the header, which they take from the Noetic store.
    """
    store = get_typestore(Stores.ROS1_NOETIC)
    missing = {
        name: fields
        for name, fields in ros2_store().fielddefs.items()
        if name.startswith("tf2_msgs/msg/") and name not in store.fielddefs
    }
    store.register(missing)
    return store
