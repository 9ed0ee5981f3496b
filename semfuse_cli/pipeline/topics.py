"""Which topic feeds which sensor: by message type and common names, overridable.

Every role is chosen independently: the topics whose type and name can serve it
(:func:`semfuse_cli.logs.roles.topic_roles`) are ranked by well-known driver names; a clear
winner is taken, a tie is an error that lists the candidates and says how to pick. Camera
infos are paired with their image topic by namespace (``/ns/image_raw`` ↔
``/ns/camera_info``); an image without one is no camera input (a driver's debug image, a
LiDAR image) and is left out automatically. A configured topic always wins and must
exist; ``none`` turns a role off (``--no-rgb``, ``topics.rgb: none``).

Every choice carries its reason (:class:`RoleChoice`), which ``semfuse info`` prints and
``run.json`` keeps.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields

from semfuse_cli.errors import ConfigError
from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.logs.roles import TF_TYPES, Role, topic_roles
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
_SENSORS: tuple[tuple[str, Role], ...] = (
    ("lidar", Role.LIDAR),
    ("rgb", Role.RGB),
    ("depth", Role.DEPTH),
    ("thermal", Role.THERMAL),
    ("odometry", Role.ODOMETRY),
)
_CAMERAS = {"rgb": "rgb_info", "thermal": "thermal_info"}
_TYPE_NAMES = {
    Role.LIDAR: "PointCloud2",
    Role.RGB: "image",
    Role.DEPTH: "depth image",
    Role.THERMAL: "thermal image",
    Role.ODOMETRY: "odometry",
}


@dataclass(frozen=True, slots=True)
class TopicConfig:
    """The ``topics`` config section: per role a topic name, ``none`` (the run does
    without it), or None to choose automatically."""

    lidar: str | None = None
    rgb: str | None = None
    rgb_info: str | None = None
    depth: str | None = None
    thermal: str | None = None
    thermal_info: str | None = None
    odometry: str | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None and not (isinstance(value, str) and value.strip()):
                raise ConfigError(
                    f"topics.{f.name} must be a topic name, 'none' (run without it) or null "
                    f"(choose automatically), got {value!r}."
                )

    def is_off(self, key: str) -> bool:
        """True when the role is turned off (its camera's info goes with a camera)."""
        value: str | None = getattr(self, key)
        if value == NONE:
            return True
        camera = next((c for c, info in _CAMERAS.items() if info == key), None)
        return camera is not None and getattr(self, camera) == NONE


@dataclass(frozen=True, slots=True)
class RoleChoice:
    """The topic of one role (None: none) and why."""

    key: str
    topic: str | None
    reason: str


@dataclass(frozen=True, slots=True)
class TopicSelection:
    """The chosen topic per role (None: the log has none, or it is turned off), what was
    left out and why, and the reason for every choice."""

    lidar: str | None
    rgb: str | None
    rgb_info: str | None
    depth: str | None
    thermal: str | None
    thermal_info: str | None
    odometry: str | None
    tf: tuple[str, ...]
    skipped: tuple[str, ...]  # one line per unused candidate or missing modality
    choices: tuple[RoleChoice, ...] = ()

    def as_dict(self) -> dict[str, object]:
        """``run.json``'s ``topics``: the topic per role, tf, skipped and the reasons."""
        out: dict[str, object] = {key: getattr(self, key) for key in TOPIC_KEYS}
        out["tf"] = list(self.tf)
        out["skipped"] = list(self.skipped)
        out["reasons"] = {c.key: c.reason for c in self.choices}
        return out

    def as_config(self) -> TopicConfig:
        """The topics this selection used, frozen: ``none`` where a role has no topic (so
        that a rerun from ``config.yaml`` chooses the same)."""
        return TopicConfig(**{key: getattr(self, key) or NONE for key in TOPIC_KEYS})


def parse_topic_flags(items: Iterable[str]) -> dict[str, str]:
    """``-t ROLE=TOPIC`` values (``ROLE=none`` turns it off) as ``{role: topic}``.

    Raises:
        ConfigError: no ``=``, an unknown role, or a role given twice.
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, topic = item.partition("=")
        key, topic = key.strip(), topic.strip()
        if not sep or not topic:
            raise ConfigError(
                f"--topic takes ROLE=TOPIC (e.g. --topic rgb=/camera/image_raw), got {item!r}."
            )
        if key not in TOPIC_KEYS:
            raise ConfigError(
                f"--topic {item}: {key!r} is no role; the roles are {', '.join(TOPIC_KEYS)}."
            )
        if key in out:
            raise ConfigError(
                f"--topic {key}= is given twice ({out[key]} and {topic}); a run takes one "
                f"{key} topic."
            )
        out[key] = topic
    return out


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


def _off_reason(key: str) -> str:
    flag = OFF_FLAGS.get(key)
    return f"turned off ({flag + ' or ' if flag else ''}topics.{key}: none)"


def _off_hint(key: str) -> str:
    flag = OFF_FLAGS.get(key)
    return f", or run without it with {flag}" if flag else ""


def _pick(role: Role, candidates: list[str], key: str) -> tuple[str | None, list[str], str]:
    """The best candidate, the others and the reason; a tie raises with the candidates
    and a hint."""
    what = _TYPE_NAMES.get(role, role.value)
    if not candidates:
        return None, [], f"no {what} topic in the log"
    ranked = sorted(candidates, key=lambda t: (-_rank(t, role), t))
    best = _rank(ranked[0], role)
    tied = [t for t in ranked if _rank(t, role) == best]
    if len(tied) > 1:
        raise TopicSelectionError(
            f"several topics can be the {key} input: {', '.join(tied)}; pick one with "
            f"--topic {key}=TOPIC (or 'topics: {{{key}: TOPIC}}' in the config)"
            f"{_off_hint(key)}"
        )
    if len(ranked) == 1:
        return ranked[0], [], f"the only {what} topic"
    return ranked[0], ranked[1:], f"the best-known name of {len(ranked)} {what} topics"


def _camera_info(image: str | None, infos: Sequence[str]) -> str | None:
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


def _candidates(
    topics: Mapping[str, TopicSummary], encodings: Mapping[str, str]
) -> tuple[dict[Role, list[str]], list[str]]:
    """Topics by role, and one line per LiDAR image (a driver's picture of its scan)."""
    by_role: dict[Role, list[str]] = {}
    lidar_images: list[str] = []
    for name, summary in topics.items():
        if summary.count == 0:
            continue
        for role in topic_roles(name, summary.msgtype, encodings.get(name)):
            by_role.setdefault(role, []).append(name)
            if role is Role.LIDAR_IMAGE:
                lidar_images.append(f"{name}: a LiDAR image (the driver's picture of its scan)")
    return by_role, lidar_images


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
        config: topics the user named (they must exist and have a fitting type) and roles
            turned off (``none``).
    """
    config = config or TopicConfig()
    encodings = encodings or {}
    by_role, skipped = _candidates(topics, encodings)
    for key in TOPIC_KEYS:
        value = getattr(config, key)
        if value is not None and value != NONE:
            _check_explicit(key, value, topics)
    infos = by_role.get(Role.CAMERA_INFO, [])
    chosen: dict[str, str | None] = {}
    choices: list[RoleChoice] = []
    for key, role in _SENSORS:
        explicit = getattr(config, key)
        candidates = [t for t in by_role.get(role, []) if t not in chosen.values()]
        if config.is_off(key):
            pick, rest, reason = None, [], _off_reason(key)
            skipped.append(f"{key}: turned off")
        elif explicit is not None:
            pick, rest, reason = explicit, [t for t in candidates if t != explicit], "named"
        else:
            if key in _CAMERAS and not getattr(config, _CAMERAS[key]):
                # An image without a CameraInfo beside it cannot be projected: no camera.
                lone = [t for t in candidates if _camera_info(t, infos) is None]
                skipped.extend(
                    f"{key}: {t} not used: no CameraInfo topic beside it (name one with "
                    f"--topic {_CAMERAS[key]}=TOPIC to use it)"
                    for t in lone
                )
                candidates = [t for t in candidates if t not in lone]
            pick, rest, reason = _pick(role, candidates, key)
            if pick is None:
                skipped.append(f"{key}: no topic in the log")
        chosen[key] = pick
        choices.append(RoleChoice(key, pick, reason))
        skipped.extend(
            f"{key}: {t} not used (one {key} stream per run)"
            for t in rest
            if t not in chosen.values()
        )
    for camera, info_key in _CAMERAS.items():
        info, reason = _info_choice(config, camera, info_key, chosen[camera], infos)
        chosen[info_key] = info
        choices.append(RoleChoice(info_key, info, reason))
    order = {key: i for i, key in enumerate(TOPIC_KEYS)}
    return TopicSelection(
        lidar=chosen["lidar"],
        rgb=chosen["rgb"],
        rgb_info=chosen["rgb_info"],
        depth=chosen["depth"],
        thermal=chosen["thermal"],
        thermal_info=chosen["thermal_info"],
        odometry=chosen["odometry"],
        tf=tuple(sorted(by_role.get(Role.TF, []))),
        skipped=tuple(skipped),
        choices=tuple(sorted(choices, key=lambda c: order[c.key])),
    )


def _info_choice(
    config: TopicConfig, camera: str, key: str, image: str | None, infos: Sequence[str]
) -> tuple[str | None, str]:
    """The CameraInfo topic of a chosen camera and why; an error for a named image
    without one."""
    if image is None:
        return None, f"no {camera} camera"
    named = getattr(config, key)
    if named is not None and named != NONE:
        return named, "named"
    info = _camera_info(image, infos)
    if info is None:
        raise TopicSelectionError(
            f"the {camera} topic {image} has no CameraInfo topic beside it "
            f"(found: {', '.join(infos) or 'none'}); name it with --topic {key}=TOPIC, "
            f"or run without that camera with {OFF_FLAGS[camera]}"
        )
    return info, f"beside {image}"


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
    Role.TF: TF_TYPES,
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
