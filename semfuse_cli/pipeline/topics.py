"""Which topic feeds which sensor: by message type and common names, overridable.

Every role is chosen independently: the topics whose type and name can serve it
(:func:`semfuse_cli.logs.roles.topic_roles`) are ranked by well-known driver names; a clear
winner is taken, a tie is an error that lists the candidates and says how to pick. Camera
infos are paired with their image topic by namespace (``/ns/image_raw`` ↔
``/ns/camera_info``). A configured topic always wins and must exist.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.logs.roles import Role, topic_roles
from semfuse_cli.pipeline.errors import TopicSelectionError

# Higher is better; the first matching pattern of a role gives a topic its rank.
_PREFERENCES: Mapping[Role, Sequence[str]] = {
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


@dataclass(frozen=True, slots=True)
class TopicConfig:
    """The ``topics`` config section: a topic name per role, or None to choose automatically."""

    lidar: str | None = None
    rgb: str | None = None
    rgb_info: str | None = None
    depth: str | None = None
    thermal: str | None = None
    thermal_info: str | None = None
    odometry: str | None = None


@dataclass(frozen=True, slots=True)
class TopicSelection:
    """The chosen topic per role (None: the log has none) and what was left out and why."""

    lidar: str | None
    rgb: str | None
    rgb_info: str | None
    depth: str | None
    thermal: str | None
    thermal_info: str | None
    odometry: str | None
    tf: tuple[str, ...]
    skipped: tuple[str, ...]  # one line per unused candidate or missing modality

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _rank(topic: str, role: Role) -> int:
    patterns = _PREFERENCES.get(role, ())
    for i, pattern in enumerate(patterns):
        if re.search(pattern, topic, re.IGNORECASE):
            return len(patterns) - i
    return 0


def _namespace(topic: str) -> str:
    """``/cam/color/image_raw/compressed`` -> ``/cam/color``."""
    parts = topic.rstrip("/").split("/")
    while parts and parts[-1] in (
        "compressed",
        "compressedDepth",
        "image_raw",
        "image_rect",
        "image_rect_color",
        "image_rect_raw",
        "image_color",
        "image_rect_compressed",
        "image",
        "theora",
    ):
        parts.pop()
    return "/".join(parts)


def _pick(role: Role, candidates: list[str], key: str) -> tuple[str | None, list[str]]:
    """The best candidate and the others; a tie raises with the candidates and a hint."""
    if not candidates:
        return None, []
    ranked = sorted(candidates, key=lambda t: (-_rank(t, role), t))
    best = _rank(ranked[0], role)
    tied = [t for t in ranked if _rank(t, role) == best]
    if len(tied) > 1:
        raise TopicSelectionError(
            f"several topics can be the {role.value} input: {', '.join(tied)}; pick one with "
            f"--topic {key}=TOPIC or 'topics: {{{key}: TOPIC}}' in the config"
        )
    return ranked[0], ranked[1:]


def _camera_info(image: str | None, infos: list[str], key: str) -> str | None:
    if image is None:
        return None
    namespace = _namespace(image)
    # Walk up the namespace: /a/b/color -> /a/b/color/camera_info, /a/b/camera_info, ...
    parts = namespace.split("/")
    while parts:
        candidate = "/".join([*parts, "camera_info"])
        if candidate in infos:
            return candidate
        parts.pop()
    return None


def select_topics(
    topics: Mapping[str, TopicSummary],
    encodings: Mapping[str, str] | None = None,
    config: TopicConfig | None = None,
) -> TopicSelection:
    """Choose the topic of every sensor role in a log.

    Args:
        topics: the log's topics (``log.topics``).
        encodings: the first message's image encoding per image topic, if known; it tells a
            16-bit thermal stream from a depth stream when the names do not.
        config: topics the user named; they must exist and have a fitting type.
    """
    config = config or TopicConfig()
    encodings = encodings or {}
    by_role: dict[Role, list[str]] = {}
    for name, summary in topics.items():
        if summary.count == 0:
            continue
        for role in topic_roles(name, summary.msgtype, encodings.get(name)):
            by_role.setdefault(role, []).append(name)
    for key, value in _explicit(config).items():
        _check_explicit(key, value, topics)

    skipped: list[str] = []
    chosen: dict[str, str | None] = {}
    for key, role in (
        ("lidar", Role.LIDAR),
        ("rgb", Role.RGB),
        ("depth", Role.DEPTH),
        ("thermal", Role.THERMAL),
        ("odometry", Role.ODOMETRY),
    ):
        explicit = getattr(config, key)
        candidates = [t for t in by_role.get(role, []) if t not in chosen.values()]
        if explicit is not None:
            pick, rest = explicit, [t for t in candidates if t != explicit]
        else:
            pick, rest = _pick(role, candidates, key)
        chosen[key] = pick
        if pick is None:
            skipped.append(f"{key}: no topic in the log")
        skipped.extend(
            f"{key}: {t} not used (one {key} stream per run)"
            for t in rest
            if t not in chosen.values()
        )
    infos = by_role.get(Role.CAMERA_INFO, [])
    rgb_info = config.rgb_info or _camera_info(chosen["rgb"], infos, "rgb_info")
    thermal_info = config.thermal_info or _camera_info(chosen["thermal"], infos, "thermal_info")
    for key, image, info in (
        ("rgb", chosen["rgb"], rgb_info),
        ("thermal", chosen["thermal"], thermal_info),
    ):
        if image is not None and info is None:
            raise TopicSelectionError(
                f"the {key} topic {image} has no CameraInfo topic beside it "
                f"(found: {', '.join(infos) or 'none'}); name it with --topic {key}_info=TOPIC"
            )
    return TopicSelection(
        lidar=chosen["lidar"],
        rgb=chosen["rgb"],
        rgb_info=rgb_info,
        depth=chosen["depth"],
        thermal=chosen["thermal"],
        thermal_info=thermal_info,
        odometry=chosen["odometry"],
        tf=tuple(sorted(by_role.get(Role.TF, []))),
        skipped=tuple(skipped),
    )


def _explicit(config: TopicConfig) -> dict[str, str]:
    return {
        f.name: getattr(config, f.name)
        for f in fields(config)
        if getattr(config, f.name) is not None
    }


_KEY_ROLES: Mapping[str, Role] = {
    "lidar": Role.LIDAR,
    "rgb": Role.RGB,
    "depth": Role.DEPTH,
    "thermal": Role.THERMAL,
    "odometry": Role.ODOMETRY,
    "rgb_info": Role.CAMERA_INFO,
    "thermal_info": Role.CAMERA_INFO,
}
_KEY_TYPES: Mapping[Role, tuple[str, ...]] = {
    Role.LIDAR: ("sensor_msgs/msg/PointCloud2",),
    Role.RGB: ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"),
    Role.DEPTH: ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"),
    Role.THERMAL: ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"),
    Role.ODOMETRY: (
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
    ),
    Role.CAMERA_INFO: ("sensor_msgs/msg/CameraInfo",),
}


def _check_explicit(key: str, topic: str, topics: Mapping[str, TopicSummary]) -> None:
    if topic not in topics:
        raise TopicSelectionError(
            f"topics.{key}: the log has no topic {topic}; it has {', '.join(sorted(topics))}"
        )
    allowed = _KEY_TYPES[_KEY_ROLES[key]]
    if topics[topic].msgtype not in allowed:
        raise TopicSelectionError(
            f"topics.{key}: {topic} carries {topics[topic].msgtype}, not {' or '.join(allowed)}"
        )
