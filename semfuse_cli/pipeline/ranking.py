"""How topics are ranked for a role: the drivers' well-known names, and where a camera's
CameraInfo is (the namespace beside its image)."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

from semfuse_cli.logs.roles import Role
from semfuse_cli.pipeline.cameras import IMAGE_PARTS
from semfuse_cli.pipeline.errors import TopicSelectionError

#: ``topics.ROLE: none`` (or ``--no-ROLE``, ``-t ROLE=none``): the run does without it.
NONE = "none"
#: The ``topics`` keys, in the order they are chosen.
TOPIC_KEYS: tuple[str, ...] = (
    "lidar",
    "rgb",
    "rgb_info",
    "depth",
    "thermal",
    "thermal_info",
    "odometry",
)
#: Roles a run can do without, and the flag that says so.
OFF_FLAGS: Mapping[str, str] = {
    "rgb": "--no-rgb",
    "depth": "--no-depth",
    "thermal": "--no-thermal",
    "odometry": "--no-odometry",
}

# Higher is better; the first matching pattern of a role gives a topic its rank.
PREFERENCES: Mapping[Role, Sequence[str]] = {
    Role.LIDAR: (
        r"^/ouster/points$",
        r"^/os_cloud_node/points$",
        r"velodyne_points",
        r"^/points$",
        r"lidar.*points|points.*lidar",
        r"points",
        r"lidar",
    ),
    Role.RGB: (
        r"color/image_raw$",
        r"color/image_raw/compressed$",
        r"color",
        r"rgb",
        r"front(/|$)",
        r"front",
        r"image_rect_color",
        r"image",
    ),
    Role.DEPTH: (r"aligned_depth_to_color", r"depth/image_rect_raw", r"depth"),
    Role.THERMAL: (r"thermal/image_raw$", r"thermal", r"lwir", r"flir", r"image"),
    Role.ODOMETRY: (r"^/odom$", r"odometry", r"odom", r"pose"),
}
CAMERAS = {"rgb": "rgb_info", "thermal": "thermal_info"}
TYPE_NAMES = {
    Role.LIDAR: "PointCloud2",
    Role.RGB: "image",
    Role.DEPTH: "depth image",
    Role.THERMAL: "thermal image",
    Role.ODOMETRY: "odometry",
}


def rank(topic: str, role: Role) -> int:
    patterns = PREFERENCES.get(role, ())
    for i, pattern in enumerate(patterns):
        if re.search(pattern, topic, re.IGNORECASE):
            return len(patterns) - i
    return 0


def namespace(topic: str) -> str:
    """``/cam/color/image_raw/compressed`` -> ``/cam/color``."""
    parts = topic.rstrip("/").split("/")
    while parts and parts[-1] in IMAGE_PARTS:
        parts.pop()
    return "/".join(parts)


def off_reason(key: str) -> str:
    flag = OFF_FLAGS.get(key)
    return f"turned off ({flag + ' or ' if flag else ''}topics.{key}: none)"


def off_hint(key: str) -> str:
    flag = OFF_FLAGS.get(key)
    return f", or run without it with {flag}" if flag else ""


def pick(role: Role, candidates: list[str], key: str) -> tuple[str | None, list[str], str]:
    """The best candidate, the others and the reason; a tie raises with the candidates
    and a hint."""
    what = TYPE_NAMES.get(role, role.value)
    if not candidates:
        return None, [], f"no {what} topic in the log"
    ranked = sorted(candidates, key=lambda t: (-rank(t, role), t))
    best = rank(ranked[0], role)
    tied = [t for t in ranked if rank(t, role) == best]
    if len(tied) > 1:
        raise TopicSelectionError(
            f"several topics can be the {key} input: {', '.join(tied)}; pick one with "
            f"--topic {key}=TOPIC (or 'topics: {{{key}: TOPIC}}' in the config)"
            f"{off_hint(key)}"
        )
    if len(ranked) == 1:
        return ranked[0], [], f"the only {what} topic"
    return ranked[0], ranked[1:], f"the best-known name of {len(ranked)} {what} topics"


def camera_info(image: str | None, infos: Sequence[str]) -> str | None:
    if image is None:
        return None
    # Walk up the namespace: /a/b/color -> /a/b/color/camera_info, /a/b/camera_info, ...
    parts = namespace(image).split("/")
    while parts:
        candidate = "/".join([*parts, "camera_info"])
        if candidate in infos:
            return candidate
        parts.pop()
    return None
