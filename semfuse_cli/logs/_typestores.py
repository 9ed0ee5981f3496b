"""The rosbags type stores semfuse builds and migrates messages with."""

from __future__ import annotations

from functools import cache
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from semfuse_cli.logs.records import normalize_msgtype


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


def register_definition(store: Typestore, msgtype: str, text: str) -> None:
    """Teach ``store`` the type ``msgtype`` from the definition a log carries (``ros1msg``
    or ``ros2msg`` text): the type's fields, then each dependency after a line of ``=``
    and a ``MSG: pkg/Type`` line. Types the store knows already are kept as they are."""
    parts = text.split("=" * 80 + "\n")
    types: dict[str, Any] = dict(get_types_from_msg(parts[0], msgtype))
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        if head.startswith("MSG: "):
            types.update(get_types_from_msg(body, normalize_msgtype(head[5:].strip())))
    store.register({k: v for k, v in types.items() if k not in store.fielddefs})
