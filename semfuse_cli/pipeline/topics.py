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

import dataclasses
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, fields

from semfuse_cli.errors import ConfigError
from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.logs.roles import TF_TYPES, Role, topic_roles
from semfuse_cli.pipeline.camera_choice import Pool, choose_cameras, with_depths
from semfuse_cli.pipeline.cameras import (
    CameraTopics,
    check_shared_depth,
    filter_named,
    named,
    with_keys,
)
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.ranking import (
    CAMERAS,
    NONE,
    OFF_FLAGS,
    TOPIC_KEYS,
    off_reason,
    pick,
)

__all__ = ["NONE", "OFF_FLAGS", "TOPIC_KEYS", "TopicConfig", "TopicSelection", "select_topics"]

CAMERA_KEYS: tuple[str, ...] = ("rgb", "rgb_info", "depth", "thermal", "thermal_info")
TopicValue = str | tuple[str, ...] | None


@dataclass(frozen=True, slots=True)
class TopicConfig:
    """The ``topics`` config section: per role a topic name, ``none`` (the run does
    without it), or None to choose automatically.

    The camera keys (:data:`CAMERA_KEYS`) take a list too: ``rgb: [/a/image, /b/image]``
    uses those two cameras; ``rgb_info`` and ``depth`` lists pair with ``rgb`` by position
    (``none`` for a camera without depth). ``cameras``: the names of the cameras to use
    (null: every camera with a calibration; ``semfuse info`` lists the names).
    """

    lidar: str | None = None
    rgb: TopicValue = None
    rgb_info: TopicValue = None
    depth: TopicValue = None
    thermal: TopicValue = None
    thermal_info: TopicValue = None
    odometry: str | None = None
    cameras: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list):
                value = tuple(value)
                object.__setattr__(self, f.name, value)
            if f.name == "cameras":
                _check_names(value)
            elif isinstance(value, tuple) and f.name in CAMERA_KEYS:
                _check_list(f.name, value)
            elif value is not None and not (isinstance(value, str) and value.strip()):
                raise ConfigError(
                    f"topics.{f.name} must be a topic name, 'none' (run without it) or null "
                    f"(choose automatically), got {value!r}."
                )

    def is_off(self, key: str) -> bool:
        """True when the role is turned off (its camera's info goes with a camera)."""
        value = getattr(self, key)
        if value == NONE:
            return True
        camera = next((c for c, info in CAMERAS.items() if info == key), None)
        return camera is not None and getattr(self, camera) == NONE

    def named(self, key: str) -> tuple[str, ...] | None:
        """The topics named for ``key`` (None: chosen automatically, or off)."""
        value = getattr(self, key)
        if value is None or value == NONE:
            return None
        return value if isinstance(value, tuple) else (value,)


def _check_list(key: str, value: tuple[object, ...]) -> None:
    bad = [v for v in value if not (isinstance(v, str) and v.strip())]
    if not value or bad or (key in CAMERAS and NONE in value):
        what = "topic names" if key in CAMERAS else "topic names or 'none'"
        raise ConfigError(
            f"topics.{key} as a list must hold one or more {what}, one per camera, got "
            f"{list(value)!r}."
        )


def _check_names(value: object) -> None:
    if value is None:
        return
    if (
        not isinstance(value, tuple)
        or not value
        or not all(isinstance(v, str) and v.strip() for v in value)
    ):
        raise ConfigError(
            f"topics.cameras must be a list of camera names (`semfuse info` lists them) or "
            f"null (every camera), got {value!r}."
        )


@dataclass(frozen=True, slots=True)
class RoleChoice:
    """The topic of one role (None: none) and why."""

    key: str
    topic: str | None
    reason: str


@dataclass(frozen=True, slots=True)
class TopicSelection:
    """The chosen topic per role (None: the log has none, or it is turned off), what was
    left out and why, and the reason for every choice.

    ``cameras`` holds every camera of the run; ``rgb``, ``rgb_info``, ``depth``,
    ``thermal``, ``thermal_info`` are the first camera of each kind's topics.
    """

    lidar: str | None
    odometry: str | None
    tf: tuple[str, ...]
    skipped: tuple[str, ...]  # one line per unused candidate or missing modality
    choices: tuple[RoleChoice, ...] = ()
    cameras: tuple[CameraTopics, ...] = ()

    def _first(self, kind: str) -> CameraTopics | None:
        return next(iter(self.of_kind(kind)), None)

    @property
    def rgb(self) -> str | None:
        cam = self._first("rgb")
        return cam.image if cam else None

    @property
    def rgb_info(self) -> str | None:
        cam = self._first("rgb")
        return cam.info if cam else None

    @property
    def depth(self) -> str | None:
        cam = self._first("rgb")
        return cam.depth if cam else None

    @property
    def thermal(self) -> str | None:
        cam = self._first("thermal")
        return cam.image if cam else None

    @property
    def thermal_info(self) -> str | None:
        cam = self._first("thermal")
        return cam.info if cam else None

    def without(self, names: Collection[str]) -> TopicSelection:
        """The selection without the cameras ``names`` (their kind's next camera becomes
        the first)."""
        kept = with_keys([c for c in self.cameras if c.name not in names])
        return dataclasses.replace(self, cameras=kept)

    def as_dict(self) -> dict[str, object]:
        """``run.json``'s ``topics``: the topic per role, the cameras, tf, skipped and the
        reasons."""
        out: dict[str, object] = {key: getattr(self, key) for key in TOPIC_KEYS}
        out["cameras"] = [c.as_dict() for c in self.cameras]
        out["tf"] = list(self.tf)
        out["skipped"] = list(self.skipped)
        out["reasons"] = {c.key: c.reason for c in self.choices}
        return out

    def of_kind(self, kind: str) -> tuple[CameraTopics, ...]:
        """The cameras of one kind (``rgb``, ``thermal``), the first one first."""
        return tuple(c for c in self.cameras if c.kind == kind)

    def as_config(self) -> TopicConfig:
        """The topics this selection used, frozen: ``none`` where a role has no topic (so
        that a rerun from ``config.yaml`` chooses the same); lists for several cameras."""
        values: dict[str, TopicValue] = {key: getattr(self, key) or NONE for key in TOPIC_KEYS}
        for kind, info in CAMERAS.items():
            cams = self.of_kind(kind)
            if len(cams) > 1:
                values[kind] = tuple(c.image for c in cams)
                values[info] = tuple(c.info for c in cams)
                if kind == "rgb":
                    values["depth"] = tuple(c.depth or NONE for c in cams)
        return TopicConfig(**values)  # type: ignore[arg-type]


def parse_topic_flags(items: Iterable[str]) -> dict[str, str | tuple[str, ...]]:
    """``-t ROLE=TOPIC`` values (``ROLE=none`` turns it off) as ``{role: topic}``; a camera
    key given more than once names several cameras (a tuple); ``-t cameras=A,B`` names
    the cameras to use.

    Raises:
        ConfigError: no ``=``, an unknown role, or a single-stream role given twice.
    """
    out: dict[str, str | tuple[str, ...]] = {}
    for item in items:
        key, sep, topic = item.partition("=")
        key, topic = key.strip(), topic.strip()
        if not sep or not topic:
            raise ConfigError(
                f"--topic takes ROLE=TOPIC (e.g. --topic rgb=/camera/image_raw), got {item!r}."
            )
        if key == "cameras":
            out[key] = tuple(n.strip() for n in topic.split(",") if n.strip())
            continue
        if key not in TOPIC_KEYS:
            raise ConfigError(
                f"--topic {item}: {key!r} is no role; the roles are "
                f"{', '.join(TOPIC_KEYS)} and cameras."
            )
        if key in out and key not in CAMERA_KEYS:
            raise ConfigError(
                f"--topic {key}= is given twice ({out[key]} and {topic}); a run takes one "
                f"{key} topic."
            )
        if key in out:
            before = out[key]
            out[key] = (*(before if isinstance(before, tuple) else (before,)), topic)
        else:
            out[key] = topic
    return out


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
    """Choose the topic of every sensor role in a log, and its cameras.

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
        for value in config.named(key) or ():
            if value != NONE:
                _check_explicit(key, value, topics)
    pool = Pool(by_role, by_role.get(Role.CAMERA_INFO, []), skipped=skipped)
    lidar = _choose_single(config, "lidar", Role.LIDAR, pool)
    ambiguous = {t for t in by_role.get(Role.RGB, []) if t in by_role.get(Role.THERMAL, [])}
    rgb = with_depths(config, choose_cameras(config, "rgb", pool, ambiguous), pool)
    thermal = choose_cameras(config, "thermal", pool)
    odometry = _choose_single(config, "odometry", Role.ODOMETRY, pool)
    choices = [RoleChoice(*c) for c in pool.choices]
    found = named([*rgb, *thermal])
    cameras = with_keys(filter_named(found, config.cameras))
    check_shared_depth(cameras)
    kept = {c.name for c in cameras}
    skipped.extend(
        f"{c.kind}: {c.image} not used (camera {c.name} is not in topics.cameras)"
        for c in found
        if c.name not in kept
    )
    order = {key: i for i, key in enumerate(TOPIC_KEYS)}
    return TopicSelection(
        lidar=lidar,
        odometry=odometry,
        tf=tuple(sorted(by_role.get(Role.TF, []))),
        skipped=tuple(skipped),
        choices=tuple(sorted(choices, key=lambda c: order[c.key])),
        cameras=cameras,
    )


def _choose_single(config: TopicConfig, key: str, role: Role, pool: Pool) -> str | None:
    """The topic of a one-stream role (``lidar``, ``odometry``)."""
    explicit = getattr(config, key)
    candidates, skipped = pool.free(role), pool.skipped
    if config.is_off(key):
        chosen, rest, reason = None, [], off_reason(key)
        skipped.append(f"{key}: turned off")
    elif explicit is not None:
        chosen, rest, reason = explicit, [t for t in candidates if t != explicit], "named"
    else:
        chosen, rest, reason = pick(role, candidates, key)
        if chosen is None:
            skipped.append(f"{key}: no topic in the log")
    pool.choices.append((key, chosen, reason))
    skipped.extend(f"{key}: {t} not used (one {key} stream per run)" for t in rest)
    if chosen is not None:
        pool.taken.add(chosen)
    return chosen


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
